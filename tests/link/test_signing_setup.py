"""gcs.link.signing_setup's address check (the flight with ArduCopter SITL is
tests/sitl/test_ardupilot_signing.py)."""

from __future__ import annotations

from gcs.link.signing_setup import on_serial0


def test_ardupilot_serial0_is_recognised_from_its_address() -> None:
    assert on_serial0("tcp:127.0.0.1:5760") and on_serial0("tcp:127.0.0.1:5790")
    assert not on_serial0("tcp:127.0.0.1:5762") and not on_serial0("tcp:127.0.0.1:5793")
    assert on_serial0("/dev/ttyACM0") and not on_serial0("udpin:127.0.0.1:14540")
