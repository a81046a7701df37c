"""Request and response on the station's links: COMMAND_LONG matched to its COMMAND_ACK by
command id, PARAM_REQUEST_READ / PARAM_SET to the PARAM_VALUE naming the parameter, each
with a timeout and resends (as MAVSDK), and PX4's bytewise integer parameters.

`Exchanges` is the half of `gcs.link.network.Network` that asks and waits; it needs the
network's links, its retry count and its pumping wait (``wait_for``), nothing else.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Iterable

from pymavlink.dialects.v20 import common as mavlink

from gcs.link.receive import VEHICLE_COMPID
from gcs.link.vehicle_link import LinkError, VehicleLink

INT_PARAM_TYPES = {
    mavlink.MAV_PARAM_TYPE_UINT8,
    mavlink.MAV_PARAM_TYPE_INT8,
    mavlink.MAV_PARAM_TYPE_UINT16,
    mavlink.MAV_PARAM_TYPE_INT16,
    mavlink.MAV_PARAM_TYPE_UINT32,
    mavlink.MAV_PARAM_TYPE_INT32,
}


class Exchanges:
    """Commands and parameters, over the links of the network that mixes this in."""

    links: dict[int, VehicleLink]
    retries: int

    def wait_for(self, done: Callable[[], bool], timeout: float,
                 poll_interval: float = 0.002) -> bool:
        raise NotImplementedError  # the network's pumping wait

    def command_long(
        self,
        sysids: Iterable[int],
        command: int,
        params: Iterable[float] = (),
        timeout: float = 0.5,
        retries: int | None = None,
    ) -> dict[int, int]:
        """Send a COMMAND_LONG to each vehicle and collect its COMMAND_ACK result.

        Resends (with the confirmation field counting up) every ``timeout`` s, at most
        ``retries`` times, like MAVSDK. Returns {sysid: MAV_RESULT}; raises LinkError naming
        the vehicles that never acknowledged.
        """
        p = [float(x) for x in params] + [0.0] * 7
        retries = self.retries if retries is None else retries
        targets = list(sysids)
        results: dict[int, int] = {}
        for attempt in range(retries + 1):
            pending = [s for s in targets if s not in results]
            if not pending:
                break
            for sysid in pending:
                link = self.links[sysid]
                link.latest.pop("COMMAND_ACK", None)
                if attempt:
                    link.stats.command_retries += 1
                link.mav.command_long_send(sysid, VEHICLE_COMPID, command, attempt, *p[:7])

            def acked(pending: list[int] = pending) -> bool:
                for sysid in pending:
                    ack = self.links[sysid].latest.get("COMMAND_ACK")
                    if ack is not None and ack.command == command:
                        results[sysid] = ack.result
                return all(s in results for s in pending)

            self.wait_for(acked, timeout)
        missing = [s for s in targets if s not in results]
        if missing:
            names = ", ".join(f"vehicle {s} at {self.links[s].url}"
                              f"{self.links[s].signing_mismatch()}" for s in missing)
            raise LinkError(f"no COMMAND_ACK for command {command} from: {names}")
        return results

    def require_accepted(self, results: dict[int, int], what: str) -> None:
        """Raise LinkError naming each vehicle that did not accept ``what``."""
        refused = {s: r for s, r in results.items() if r != mavlink.MAV_RESULT_ACCEPTED}
        if refused:
            enum = mavlink.enums["MAV_RESULT"]
            names = ", ".join(f"vehicle {s}: {enum[r].name}" for s, r in refused.items())
            raise LinkError(f"{what} refused by {names}")

    def param_read(
        self, sysid: int, name: str, bytewise: bool, timeout: float = 0.5,
        retries: int | None = None,
    ) -> float:
        """PARAM_REQUEST_READ by name, decoding PX4's bytewise integer encoding if asked."""

        def send(link: VehicleLink) -> None:
            link.mav.param_request_read_send(sysid, VEHICLE_COMPID, name.encode(), -1)

        return self._param_exchange(sysid, name, send, bytewise, timeout, retries)

    def param_set(
        self,
        sysid: int,
        name: str,
        value: float,
        param_type: int,
        bytewise: bool,
        timeout: float = 0.5,
        retries: int | None = None,
    ) -> float:
        """PARAM_SET and wait for the PARAM_VALUE echo; returns the echoed value."""
        wire = encode_param(value, param_type, bytewise)

        def send(link: VehicleLink) -> None:
            link.mav.param_set_send(sysid, VEHICLE_COMPID, name.encode(), wire, param_type)

        return self._param_exchange(sysid, name, send, bytewise, timeout, retries)

    def _param_exchange(
        self,
        sysid: int,
        name: str,
        send: Callable[[VehicleLink], None],
        bytewise: bool,
        timeout: float,
        retries: int | None,
    ) -> float:
        """Send, then wait for the PARAM_VALUE naming ``name``; resend on timeout."""
        link = self.links[sysid]
        retries = self.retries if retries is None else retries
        got: list[float] = []

        def answered() -> bool:
            msg = link.latest.get("PARAM_VALUE")
            if msg is not None and msg.param_id == name and not got:
                got.append(decode_param(msg.param_value, msg.param_type, bytewise))
            return bool(got)

        for attempt in range(retries + 1):
            if attempt:
                link.stats.command_retries += 1
            link.latest.pop("PARAM_VALUE", None)
            send(link)
            if self.wait_for(answered, timeout):
                return got[0]
        raise LinkError(f"vehicle {sysid} at {link.url}: no PARAM_VALUE for {name}"
                        f"{link.signing_mismatch()}")

    def request_message(self, sysids: Iterable[int], message_id: int) -> dict[int, int]:
        """MAV_CMD_REQUEST_MESSAGE (512) for one message id."""
        return self.command_long(sysids, mavlink.MAV_CMD_REQUEST_MESSAGE, [message_id])


def decode_param(value: float, param_type: int, bytewise: bool) -> float:
    """PARAM_VALUE's float field to a number: PX4 puts integers' bytes in the float."""
    if bytewise and param_type in INT_PARAM_TYPES:
        return float(struct.unpack("<i", struct.pack("<f", value))[0])
    return float(value)


def encode_param(value: float, param_type: int, bytewise: bool) -> float:
    """The inverse of `decode_param`."""
    if bytewise and param_type in INT_PARAM_TYPES:
        return struct.unpack("<f", struct.pack("<i", int(value)))[0]
    return float(value)
