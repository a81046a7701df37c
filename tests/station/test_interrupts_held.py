"""`gcs.station.lockstep.interrupts_held`: SIGINT and SIGTERM sent inside arrive on leaving,
not inside (a grant and its row are not split by an interrupt)."""

from __future__ import annotations

import os
import signal
from types import FrameType

import pytest

from gcs.station.lockstep import interrupts_held


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupt_inside_arrives_on_leaving(signum: int) -> None:
    def interrupt(_signum: int, _frame: FrameType | None) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signum, interrupt)
    done: list[str] = []
    try:
        with pytest.raises(KeyboardInterrupt), interrupts_held():
            os.kill(os.getpid(), signum)
            done.append("the step went on")  # not cut short by the signal
            done.append("to its end")
        assert done == ["the step went on", "to its end"]
        # and outside it an interrupt arrives at once, as before
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signum)
            for _ in range(1000):
                pass
    finally:
        signal.signal(signum, previous)
