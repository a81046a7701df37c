"""The mission's `link:` block flies through the simulated radio (a relay process)."""

from __future__ import annotations

import json
from pathlib import Path

from gcs.record.log_csv import load_log
from tests.helpers.flight import fly, formation, with_changes


def test_a_delayed_lossless_link_flies_the_lockstep_mission_through_the_relay(
    tmp_path: Path,
) -> None:
    """5 ms each way in lockstep: every datagram goes through the relay (its counters see the
    whole flight) and, since lockstep waits for each grant's acknowledgement, the flight is
    the one without the radio to well under a millimetre."""
    plain = fly(
        with_changes(tmp_path, "paper_lemniscate.yaml"), tmp_path / "plain", "--duration", "3"
    )
    (tmp_path / "r").mkdir()
    mission = with_changes(tmp_path / "r", "paper_lemniscate.yaml", link={"delay_ms": 5})
    radio = fly(mission, tmp_path / "radio", "--duration", "3")
    assert plain["status"] == radio["status"] == "finished"
    stats = json.loads((tmp_path / "radio" / "radio_stats.json").read_text())["relay"]
    assert len(stats) == 3
    for pair in stats:
        for direction in ("forward", "back"):
            d = pair[direction]
            assert d["received"] > 150  # 3 s of 50 Hz grants and telemetry
            assert d["delivered"] == d["received"] and d["lost"] == 0
    a, b = load_log(tmp_path / "plain"), load_log(tmp_path / "radio")
    for i in (1, 2, 3):
        gap = abs(a[f"a{i}_position"] - b[f"a{i}_position"]).max()
        assert gap < 1e-6, (i, gap)


def test_lockstep_refuses_a_radio_that_drops_or_reorders(tmp_path: Path) -> None:
    """Lockstep waits for every grant's acknowledgement and sends none again: a lossy link
    ended every run vehicle_lost (a reordering jitter had OFFBOARD refused) while ``check``
    accepted it. Now ``check`` and ``run`` refuse it with one line (exit 2, no run folder),
    and take it in real time; a delay, a duplication and a jitter that keeps the order fly."""
    refused = {
        "loss": ({"loss": 0.01}, "the loss on vehicle 1's uplink"),
        "burst": ({"downlink": {"burst_rate": 0.01}}, "the loss on vehicle 1's downlink"),
        "outage": ({"outages": [{"vehicle": 2, "at_s": 5, "duration_s": 1,
                                 "direction": "uplink"}]}, "the outage of vehicle 2's uplink"),
        "jitter": ({"vehicles": {3: {"jitter_ms": 5}}},
                   "the reordering jitter on vehicle 3's uplink (reorder: true)"),
    }
    for name, (link, what) in refused.items():
        (tmp_path / name).mkdir()
        mission = with_changes(tmp_path / name, "paper_lemniscate.yaml", link=link)
        for command in ("check", "run"):
            out = tmp_path / name / "out"
            extra = ["--out", str(out), "--quiet"] if command == "run" else []
            proc = formation(command, str(mission), *extra, timeout=60)
            lines = [line for line in proc.stderr.splitlines() if line.strip()]
            assert proc.returncode == 2, (name, command, proc.stderr)
            assert lines == [f"formation: {mission}: link: {what} needs clock: {{mode: "
                             "realtime} (or --clock realtime): lockstep flies a link that "
                             "delays or duplicates, never one that drops or reorders"], lines
            assert not out.exists()
        realtime = formation("check", str(mission), "--clock", "realtime", timeout=60)
        assert realtime.returncode == 0, (name, realtime.stderr)
    (tmp_path / "kept").mkdir()
    kept = {"delay_ms": 5, "duplicate": 0.1, "jitter_ms": 3, "reorder": False}
    proc = formation("check", str(with_changes(tmp_path / "kept", "paper_lemniscate.yaml",
                                               link=kept)), timeout=60)
    assert proc.returncode == 0, proc.stderr


def test_command_retries_follow_the_radios_loss() -> None:
    """A command and its answer pass one attempt with probability (1 - p)^2 at loss p each way:
    30 % gives 0.49, and 14 attempts all fail with probability 0.51^14 = 8e-5 < 1e-4 (13 fail
    with 1.6e-4): 13 resends. A perfect link keeps MAVSDK's 3; the worst vehicle decides."""
    from gcs.mission.link import LinkConfig
    from gcs.run.radio import COMMAND_FAILURE, command_retries

    assert command_retries(LinkConfig(), [1, 2]) == 3
    lossy = LinkConfig.model_validate({"loss": 0.3})
    assert command_retries(lossy, [1]) == 13
    assert 0.51**14 < COMMAND_FAILURE < 0.51**13
    one = LinkConfig.model_validate({"vehicles": {2: {"downlink": {"loss": 0.3}}}})
    assert command_retries(one, [1]) == 3 and command_retries(one, [1, 2]) == 7  # 0.7/attempt
