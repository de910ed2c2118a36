"""A raw MAVLink peer for the sim vehicle's protocol tests: a UDP socket bound where a
ground station or MAVSDK would listen, pymavlink to parse and encode."""

from __future__ import annotations

import math
import socket
import time
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

NAN = math.nan


class MavlinkPeer:
    """A raw MAVLink peer listening on a vehicle link's port (``sysid``/``compid`` its own;
    the defaults are MAVSDK's ground-station ids)."""

    def __init__(self, port: int, sysid: int = 245, compid: int = 190) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", port))
        self.parser = mavlink.MAVLink(None)
        self.encoder = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.vehicle_addr: tuple[str, int] | None = None

    def recv(self, kind: str, timeout_s: float = 3.0, where: Any = None) -> Any:
        """The next ``kind`` message (matching ``where``), or AssertionError after
        ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.sock.settimeout(max(0.01, deadline - time.monotonic()))
            try:
                data, addr = self.sock.recvfrom(65535)
            except TimeoutError:
                break
            self.vehicle_addr = addr
            for msg in self.parser.parse_buffer(data) or []:
                if msg.get_type() == kind and (where is None or where(msg)):
                    return msg
        raise AssertionError(f"no {kind} within {timeout_s} s")

    def send(self, msg: Any) -> None:
        """Send ``msg`` to the vehicle (waiting for its first HEARTBEAT to learn where)."""
        if self.vehicle_addr is None:
            self.recv("HEARTBEAT")
        assert self.vehicle_addr is not None
        self.sock.sendto(msg.pack(self.encoder), self.vehicle_addr)

    def command(self, command: int, *params: float, target_component: int = 1) -> Any:
        """A COMMAND_LONG to system 1, and its COMMAND_ACK."""
        p = (list(params) + [NAN] * 7)[:7]
        self.send(mavlink.MAVLink_command_long_message(1, target_component, command, 0, *p))
        return self.recv("COMMAND_ACK", where=lambda a: a.command == command)

    def close(self) -> None:
        """Close the socket."""
        self.sock.close()
