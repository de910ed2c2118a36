"""One MAVLink-over-UDP link that behaves like a PX4 SITL link.

It sends from its own socket to a default remote (``127.0.0.1:14540`` for the API link)
and, like PX4, switches its remote to whoever last sent it a datagram.
"""

from __future__ import annotations

import ipaddress
import logging
import socket
import struct
import sys
import threading
import time
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

__all__ = ["MavlinkUdpLink"]

_LOG = logging.getLogger(__name__)


def _bind_host(remote_host: str) -> str:
    try:
        return "127.0.0.1" if ipaddress.ip_address(remote_host).is_loopback else "0.0.0.0"
    except ValueError:
        return "0.0.0.0"


# Linux's SO_TIMESTAMPNS (also the control message type); Python names no constant for it.
_SO_TIMESTAMPNS = getattr(
    socket, "SO_TIMESTAMPNS", 35 if sys.platform.startswith("linux") else None
)
_CMSG_SPACE = socket.CMSG_SPACE(16)  # struct timespec


def _enable_kernel_timestamps(sock: socket.socket) -> bool:
    """Ask the kernel to stamp each datagram's arrival (Linux); False where unsupported."""
    if _SO_TIMESTAMPNS is None:
        return False
    try:
        sock.setsockopt(socket.SOL_SOCKET, _SO_TIMESTAMPNS, 1)
    except OSError:
        return False
    return True


def _arrival_monotonic_s(ancillary: list[tuple[int, int, bytes]]) -> float | None:
    """The kernel's arrival time of a datagram on the monotonic clock, if it gave one.

    The kernel stamps on the wall clock; the offset to the monotonic clock is taken now,
    which is exact to well under a millisecond between clock adjustments. So a vehicle
    that was itself descheduled still logs when each setpoint really arrived.
    """
    for level, kind, data in ancillary:
        if level == socket.SOL_SOCKET and kind == _SO_TIMESTAMPNS and len(data) >= 16:
            sec, nsec = struct.unpack("qq", data[:16])
            return sec + nsec * 1e-9 - (time.time() - time.monotonic())
    return None


class MavlinkUdpLink:
    """A UDP socket with a MAVLink encoder (system 1, component 1) and a decoder."""

    def __init__(self, name: str, remote_host: str, remote_port: int) -> None:
        self.name = name
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind((_bind_host(remote_host), 0))
        self._sock.setblocking(False)
        self._kernel_stamps = _enable_kernel_timestamps(self._sock)
        self._remote: tuple[str, int] = (remote_host, remote_port)
        self._default_remote = self._remote
        self._send_lock = threading.Lock()
        self._encoder = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.sent_count = 0
        self.send_errors = 0
        self.received_count = 0
        self.bad_datagrams = 0

    @property
    def local_port(self) -> int:
        """The UDP port this link sends from (and receives on)."""
        return int(self._sock.getsockname()[1])

    @property
    def remote(self) -> tuple[str, int]:
        """Where the link currently sends."""
        return self._remote

    @property
    def default_remote(self) -> tuple[str, int]:
        """Where the link sends until someone talks to it."""
        return self._default_remote

    def fileno(self) -> int:
        """The socket's file descriptor (for ``select``)."""
        return self._sock.fileno()

    def send(self, message: Any) -> None:
        """Encode and send one message to the current remote; socket errors are counted."""
        with self._send_lock:
            buf = message.pack(self._encoder)
            try:
                self._sock.sendto(buf, self._remote)
                self.sent_count += 1
            except OSError:
                # Nobody listening yet (ICMP port unreachable) or the network is down.
                self.send_errors += 1

    def receive(self) -> list[Any]:
        """Read every pending datagram and return the decoded messages."""
        messages: list[Any] = []
        while True:
            try:
                data, ancillary, _flags, addr = self._sock.recvmsg(65535, _CMSG_SPACE)
            except (BlockingIOError, InterruptedError):
                return messages
            except OSError:
                # ECONNREFUSED from an earlier send to a closed port: nothing to read.
                return messages
            self._remote = (addr[0], int(addr[1]))
            # Each datagram is parsed on its own (a fresh parser costs ~5 us), so a
            # truncated or corrupt datagram cannot swallow the messages of the next one.
            parser = mavlink.MAVLink(None)
            parser.robust_parsing = True
            try:
                decoded = parser.parse_buffer(data) or []
            except mavlink.MAVError:
                self.bad_datagrams += 1
                continue
            arrival_s = _arrival_monotonic_s(ancillary) if self._kernel_stamps else None
            for msg in decoded:
                if msg.get_type() == "BAD_DATA":
                    self.bad_datagrams += 1
                    continue
                self.received_count += 1
                msg.arrival_monotonic_s = arrival_s if arrival_s is not None else time.monotonic()
                messages.append(msg)

    def close(self) -> None:
        """Close the socket."""
        self._sock.close()
