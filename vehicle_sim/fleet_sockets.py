"""The fleet's UDP sockets and the one poll that watches them all.

Every vehicle has a socket it listens on (and sends from), and optionally a ground-control
one; a datagram that arrives on either is handed to what the socket was registered with
(:meth:`~vehicle_sim.link.OnboardLink.receive` or :meth:`~vehicle_sim.link.GcsOutput.receive`).
A socket pair wakes the poll when a signal arrives, so that a signal ends a wait at once.

The sockets are watched with ``select.poll`` itself rather than through ``selectors``: in
lockstep the loop asks a few times per tick which of a handful of sockets are ready, and the
``selectors`` layer (a key object per ready socket) cost about as much again as the system
call.
"""

from __future__ import annotations

import contextlib
import errno
import math
import select
import socket
from collections.abc import Callable
from typing import Protocol

from mavwire.spin import Spinner
from vehicle_sim.errors import UsageError

RECV_BYTES = 4096
MAX_POLL_ROUNDS = 32
"""Datagrams read from one socket before the loop runs the clock again (bounds the latency a
flood of input can add)."""


class Receiver(Protocol):
    """What a socket's datagrams go to."""

    def receive(self, data: bytes) -> None: ...


class FleetSockets:
    """Non-blocking UDP sockets, each handing its datagrams to a :class:`Receiver`."""

    def __init__(self) -> None:
        self._poll = select.poll()
        self._socks: list[socket.socket] = []
        self._watched: dict[int, tuple[socket.socket, Receiver | None]] = {}
        """By file descriptor: the socket and what its datagrams go to (None: the wake-up)."""
        self._wake_r, self._wake_w = socket.socketpair()
        self._wake_r.setblocking(False)
        self._wake_w.setblocking(False)
        self._add(self._wake_r, None)

    def bind(self, host: str, port: int) -> socket.socket:
        """A non-blocking UDP socket bound to host:port (0: a free port); a port in use raises
        UsageError naming host:port (after closing every socket opened so far)."""
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind((host, port))
        except OSError as e:
            sock.close()
            self.close()
            what = "address already in use" if e.errno == errno.EADDRINUSE else e.strerror
            raise UsageError(f"cannot bind UDP {host}:{port}: {what}") from None
        sock.setblocking(False)
        self._socks.append(sock)
        return sock

    def watch(self, sock: socket.socket, receiver: Receiver) -> None:
        """Hand what arrives on ``sock`` (one of :meth:`bind`'s) to ``receiver``."""
        self._add(sock, receiver)

    def _add(self, sock: socket.socket, receiver: Receiver | None) -> None:
        fd = sock.fileno()
        if fd in self._watched:
            raise KeyError(f"socket {fd} is already watched")
        self._poll.register(fd, select.POLLIN)
        self._watched[fd] = (sock, receiver)

    def wake_fd(self) -> int:
        """The descriptor whose write wakes a wait (for ``signal.set_wakeup_fd``)."""
        return self._wake_w.fileno()

    def wait(self, timeout: float) -> bool:
        """Wait up to ``timeout`` s for a datagram (or a wake-up); True if one is ready (it is
        left to :meth:`poll`)."""
        return bool(self._poll.poll(_millis(timeout)))

    def poll(self, timeout: float, until: Callable[[], bool] | None = None,
             spinner: Spinner | None = None) -> None:
        """Handle what arrives within ``timeout`` s: in rounds of one datagram from each ready
        socket (a round's readiness is one system call for all of them, where draining each
        socket costs a failing read), until none is left, ``MAX_POLL_ROUNDS``, or ``until``
        holds after a round (lockstep: every vehicle's grant is in, and the physics can run
        without the system call that would only find the sockets empty). With a ``spinner``
        (lockstep) a wait spins before it blocks (`mavwire.spin`)."""
        poll = self._poll.poll
        watched = self._watched
        # Any event counts as ready (an error too: the read then fails and is skipped).
        if spinner is None or timeout <= 0.0:
            ready = poll(_millis(timeout))
        else:
            ready = spinner.wait(lambda: poll(0), lambda: poll(_millis(timeout)))
        rounds = 0
        while ready:
            for fd, _ in ready:
                sock, receiver = watched[fd]
                if receiver is None:
                    with contextlib.suppress(OSError):
                        sock.recv(512)
                    continue
                try:
                    data = sock.recv(RECV_BYTES)
                except OSError:
                    # Nothing after all, or an ICMP port unreachable from an earlier send
                    # (not input): the next round reads on.
                    continue
                receiver.receive(data)
            rounds += 1
            if rounds == MAX_POLL_ROUNDS or (until is not None and until()):
                return
            ready = poll(0)

    def close(self) -> None:
        """Close every socket :meth:`bind` opened (the wake-up pair stays for signals)."""
        for sock in self._socks:
            if self._watched.pop(sock.fileno(), None) is not None:  # else bound, not watched
                self._poll.unregister(sock.fileno())
            sock.close()
        self._socks = []


def _millis(timeout: float) -> int:
    """``timeout`` s as the whole ms ``poll`` takes, rounded up (so a wait never ends before
    it is due; ``selectors`` rounds the same way); 0 and less: do not wait."""
    return max(0, math.ceil(timeout * 1000.0))
