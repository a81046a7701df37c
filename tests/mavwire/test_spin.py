"""The lockstep waits' spin: it returns the answer as soon as it is there, blocks instead on a
machine that is busy or a partner that is slow (a backoff that doubles), never on one core;
the simulator's sockets read a datagram that arrives during a spin without blocking."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable

import pytest

from mavwire import spin
from mavwire.spin import Spinner
from vehicle_sim.fleet_sockets import FleetSockets


def _needs_two_cores() -> None:
    if Spinner().budget_s == 0.0:
        pytest.skip("one core: nothing spins")


def test_a_spin_returns_the_answer_at_the_check_that_finds_it() -> None:
    _needs_two_cores()
    calls: list[int] = []

    def check() -> list[int]:
        calls.append(1)
        return [7] if len(calls) == 3 else []

    spinner = Spinner(budget_s=1.0)
    assert spinner.spin(check) == [7]
    assert len(calls) == 3
    # answered (or, on a machine busy enough to take its core meanwhile, judged preempted)
    assert spinner.answered + spinner.backoffs == 1


def test_an_unanswered_spin_blocks_the_next_waits_for_a_doubling_backoff(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """The answers' side alone: no spin is judged preempted here (on a loaded machine every
    one may be), and the backoff is long enough that no descheduling outlasts it."""
    _needs_two_cores()
    monkeypatch.setattr(spin, "FAIR_SHARE", 0.0)
    monkeypatch.setattr(spin, "BACKOFF_S", 0.2)
    calls: list[int] = []

    def never() -> list[int]:
        calls.append(1)
        return []

    spinner = Spinner(budget_s=0.002)
    t0 = time.perf_counter()
    assert spinner.spin(never) is None
    assert time.perf_counter() - t0 >= 0.002
    assert spinner.backoffs == 1
    n = len(calls)
    assert spinner.spin(never) is None  # within the backoff: not even one check
    assert len(calls) == n
    _past_the_backoff(spinner)
    assert spinner.spin(never) is None  # spins again, and fails again: twice the backoff
    assert len(calls) > n and spinner.backoffs == 2
    assert spinner._backoff == 4 * spin.BACKOFF_S  # the one after it: twice again
    _past_the_backoff(spinner)
    assert spinner.spin(lambda: [1]) == [1]  # answered: the backoff is back to its start
    assert spinner._backoff == spin.BACKOFF_S


def _past_the_backoff(spinner: Spinner) -> None:
    while time.perf_counter() <= spinner._resume:
        time.sleep(0.005)


def test_a_spin_that_does_not_get_its_core_backs_off_though_answered() -> None:
    """Off the core for most of the spin (here asleep in the check, as a thread is when other
    work runs on its core): the spin counts as preempted."""
    _needs_two_cores()
    calls: list[int] = []

    def off_core() -> list[int]:
        calls.append(1)
        time.sleep(0.001)
        return [1] if len(calls) == 3 else []

    spinner = Spinner(budget_s=1.0)
    assert spinner.spin(off_core) == [1]
    assert (spinner.answered, spinner.backoffs) == (0, 1)
    assert spinner.spin(lambda: [2]) is None  # backing off


def test_a_process_on_one_core_never_spins() -> None:
    if not hasattr(os, "sched_setaffinity"):
        pytest.skip("no CPU affinity on this system")
    code = ("import os; os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]}); "
            "from mavwire.spin import Spinner; print(Spinner().budget_s)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert float(out) == 0.0


def test_the_simulators_poll_reads_a_datagram_that_arrives_while_it_spins(
        monkeypatch: pytest.MonkeyPatch) -> None:
    _needs_two_cores()
    sockets = FleetSockets()
    got: list[bytes] = []

    class Inbox:
        def receive(self, data: bytes) -> None:
            got.append(data)

    sock = sockets.bind("127.0.0.1", 0)
    sockets.watch(sock, Inbox())
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    spinner = Spinner(budget_s=0.5)
    spinning = threading.Event()
    spin = spinner.spin

    def spin_and_say(check: Callable[[], object]) -> object:
        spinning.set()
        return spin(check)

    monkeypatch.setattr(spinner, "spin", spin_and_say)

    def send_once_spinning() -> None:
        # the datagram comes while the poll spins, however late a loaded machine runs it
        spinning.wait(5.0)
        time.sleep(0.002)
        sender.sendto(b"grant", sock.getsockname())

    late = threading.Thread(target=send_once_spinning)
    try:
        late.start()
        t0 = time.perf_counter()
        sockets.poll(5.0, until=lambda: bool(got), spinner=spinner)
        waited = time.perf_counter() - t0
    finally:
        late.join()
        sender.close()
        sockets.close()
    assert got == [b"grant"]
    assert waited < 0.5
    assert spinner.answered + spinner.backoffs == 1  # found by the spin, not the blocking poll
