"""Who is on a MAVLink link: the HEARTBEATs in each datagram, and a second autopilot.

A flight link must talk to one aircraft. Two sources claiming the autopilot's system and
component id (a second SITL left running, a misconfigured radio, two vehicles with the
same id) mix their telemetry, and setpoints reach whichever answered last. The link's own
UDP transport (:mod:`follow.flight_link.udp_transport`) knows the address of every
datagram; :class:`SourceWatch` is told of every autopilot HEARTBEAT with its address and
says when there is a conflict:

- a second address sends HEARTBEATs as the same system and component, and the first
  sends again after that: two at once (an address silent for ``stale_s`` is gone, and a
  rebooted autopilot comes back from a new port with no word from the old one: no
  conflict; the newcomer's bytes wait until that is clear); or
- the HEARTBEAT of that system and component changes its autopilot or vehicle type.

A conflict stays until the link closes. The second source's datagrams are kept from MAVSDK
from then on, so that what telemetry still comes is the first autopilot's.
Only HEARTBEATs whose checksum is right count, so line noise never makes one.
"""

from __future__ import annotations

import struct
import threading
from collections.abc import Callable
from dataclasses import dataclass

from pymavlink.generator.mavcrc import x25crc

__all__ = ["Heartbeat", "SourceWatch", "heartbeats_in"]

_V1, _V2 = 0xFE, 0xFD
_HEARTBEAT_ID = 0
_HEARTBEAT_CRC_EXTRA = 50
_HEARTBEAT_LEN = 9
_SIGNED = 0x01  # MAVLink 2 incompat flag: a 13-byte signature follows the checksum
_AUTOPILOT_INVALID = 8  # MAV_AUTOPILOT_INVALID: ground stations, cameras, gimbals

Address = tuple[str, int]


@dataclass(frozen=True)
class Heartbeat:
    """One HEARTBEAT's sender and what it says it is."""

    system_id: int
    component_id: int
    mav_type: int
    autopilot: int

    @property
    def is_autopilot(self) -> bool:
        """Sent by an autopilot (not a ground station, camera or gimbal)."""
        return self.autopilot != _AUTOPILOT_INVALID


def _checksum_ok(frame: bytes, header_len: int, payload_len: int) -> bool:
    crc = x25crc(frame[1 : header_len + payload_len])
    crc.accumulate(bytes([_HEARTBEAT_CRC_EXTRA]))
    (sent,) = struct.unpack_from("<H", frame, header_len + payload_len)
    return bool(crc.crc == sent)


def heartbeats_in(datagram: bytes) -> list[Heartbeat]:
    """The HEARTBEATs (checksum verified) among the MAVLink 1 and 2 frames of a datagram.

    Frames are walked by their lengths; anything that does not parse ends the walk.
    """
    found: list[Heartbeat] = []
    i, n = 0, len(datagram)
    while i + 8 <= n:
        magic = datagram[i]
        if magic == _V2:
            if i + 12 > n:
                break
            length, incompat = datagram[i + 1], datagram[i + 2]
            sysid, compid = datagram[i + 5], datagram[i + 6]
            msgid = datagram[i + 7] | datagram[i + 8] << 8 | datagram[i + 9] << 16
            header, size = 10, 10 + length + 2 + (13 if incompat & _SIGNED else 0)
        elif magic == _V1:
            length, sysid, compid = datagram[i + 1], datagram[i + 3], datagram[i + 4]
            msgid = datagram[i + 5]
            header, size = 6, 6 + length + 2
        else:
            break
        if i + size > n:
            break
        if msgid == _HEARTBEAT_ID and 0 < length <= _HEARTBEAT_LEN:
            frame = datagram[i : i + size]
            if _checksum_ok(frame, header, length):
                # MAVLink 2 drops trailing zero bytes of the payload: put them back.
                payload = frame[header : header + length].ljust(_HEARTBEAT_LEN, b"\0")
                found.append(Heartbeat(sysid, compid, payload[4], payload[5]))
        i += size
    return found


@dataclass
class _Claim:
    address: Address
    last_s: float


class SourceWatch:
    """The address of each autopilot on the link, and the first conflict seen (thread-safe:
    the transport's receive thread writes, the event loop reads)."""

    def __init__(self, stale_s: float, on_conflict: Callable[[str], None] | None = None) -> None:
        self.stale_s = stale_s
        self._on_conflict = on_conflict
        self._claims: dict[tuple[int, int], _Claim] = {}
        self._kinds: dict[tuple[int, int], tuple[int, int]] = {}
        self._conflict = ""
        self._first_s = 0.0
        self._intruders: set[Address] = set()
        self._heard: dict[Address, float] = {}
        # a second address that claimed an autopilot's ids while the first still sent
        self._newcomers: dict[tuple[int, int], tuple[Address, float]] = {}
        self._lock = threading.Lock()

    @property
    def conflict(self) -> str:
        """What the conflict is, naming both sources; empty while there is none."""
        with self._lock:
            return self._conflict

    def is_intruder(self, address: Address) -> bool:
        """``address`` claimed an autopilot's ids while that autopilot was on the link, or
        claims them now and the autopilot may still be there (its bytes wait meanwhile)."""
        with self._lock:
            return address in self._intruders or any(
                address == newcomer for newcomer, _ in self._newcomers.values()
            )

    def autopilot_address(self) -> Address | None:
        """Where the (first) autopilot sends from: the address setpoints go to."""
        with self._lock:
            claims = list(self._claims.values())
        return claims[0].address if claims else None

    def last_heartbeat_s(self) -> float:
        """When the autopilot's last HEARTBEAT came (0 before the first)."""
        with self._lock:
            return max((c.last_s for c in self._claims.values()), default=0.0)

    def on_datagram(self, address: Address, now_s: float) -> None:
        """Anything at all from ``address``: a source is alive while it sends. The
        autopilot sending again after a newcomer claimed its ids makes two at once."""
        with self._lock:
            self._heard[address] = now_s
            for key, (newcomer, since_s) in list(self._newcomers.items()):
                claim = self._claims[key]
                if address == claim.address and now_s > since_s:
                    del self._newcomers[key]
                    self._intruders.add(newcomer)
                    self._set_conflict(
                        f"two autopilots claim system {key[0]} component {key[1]}: "
                        f"{_fmt(claim.address)} and {_fmt(newcomer)}"
                    )

    def on_heartbeat(self, beat: Heartbeat, address: Address, now_s: float) -> None:
        """One HEARTBEAT from ``address``; ground stations and other components are ignored."""
        if not beat.is_autopilot:
            return
        key = (beat.system_id, beat.component_id)
        kind = (beat.autopilot, beat.mav_type)
        with self._lock:
            claim = self._claims.get(key)
            if claim is None:
                self._claims[key] = _Claim(address, now_s)
                self._kinds[key] = kind
                self._first_s = self._first_s or now_s
                return
            who = f"system {key[0]} component {key[1]}"
            if claim.address != address:
                if address in self._intruders:
                    return
                last_heard = max(claim.last_s, self._heard.get(claim.address, 0.0))
                if now_s - last_heard <= self.stale_s:
                    # Two at once, or a quick restart: the autopilot sending again says which.
                    self._newcomers.setdefault(key, (address, now_s))
                    return
                claim.address = address  # the first went silent: a restart, not a second
                self._newcomers.pop(key, None)
            if self._kinds[key] != kind:
                old = self._kinds[key]
                self._set_conflict(
                    f"the HEARTBEAT of {who} changed from autopilot {old[0]} type {old[1]} to "
                    f"autopilot {kind[0]} type {kind[1]} (from {_fmt(address)})"
                )
                return
            claim.last_s = now_s

    def _set_conflict(self, text: str) -> None:
        if self._conflict:  # the first one is the one that matters
            return
        self._conflict = text
        if self._on_conflict is not None:
            self._on_conflict(text)

    def first_heartbeat_s(self) -> float:
        """When the first autopilot HEARTBEAT came (0 before it)."""
        with self._lock:
            return self._first_s


def _fmt(address: Address) -> str:
    return f"{address[0]}:{address[1]}"
