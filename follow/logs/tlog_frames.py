"""Split a ``.tlog`` byte stream into timestamped MAVLink messages, reading past damage.

A ``.tlog`` is a sequence of records: an 8-byte big-endian timestamp (microseconds since
the Unix epoch) followed by one MAVLink v1 or v2 frame. Frames are decoded with
pymavlink's ardupilotmega dialect (a superset of common). When a record does not decode,
the scanner skips to the next plausible record (timestamp + magic byte + valid checksum)
and counts what it skipped. It never raises on bad data.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink_dialect

__all__ = ["TlogRecord", "TlogScan", "scan_tlog_bytes"]

MAGIC_V1 = 0xFE
MAGIC_V2 = 0xFD
_TIMESTAMP = struct.Struct(">Q")
_SIGNATURE_LEN = 13
_IFLAG_SIGNED = 0x01

# A record whose timestamp moves back more than this, or forward more than this, relative
# to the previous accepted one counts as a timestamp jump.
JUMP_BACK_S = 1.0
JUMP_FORWARD_S = 10.0
# How far the next record's timestamp may be from the last good one for a bad frame's
# declared length to be trusted (so the whole frame is skipped at once).
_NEXT_RECORD_WINDOW_S = 60.0
# Before the first good record: a tlog timestamp lies between 2000 and 2100.
_PLAUSIBLE_UNIX_S = (946_684_800.0, 4_102_444_800.0)

_OK, _SHORT, _BAD_CRC, _UNDECODABLE, _UNKNOWN_ID, _NOT_A_FRAME = range(6)


@dataclass(frozen=True)
class TlogRecord:
    """One decoded message and its (jump-corrected) timestamp in Unix seconds."""

    t_unix_s: float
    message: Any


@dataclass(frozen=True)
class TlogScan:
    """The result of scanning a tlog: messages in file order plus damage counters."""

    records: tuple[TlogRecord, ...]
    bad_bytes: int
    bad_crc: int
    undecodable: int
    truncated_tail_bytes: int
    timestamp_jumps: int
    time_gaps: int


def _frame_length(data: bytes, magic_at: int) -> int | None:
    """Total frame length for the frame starting at ``magic_at``; None if not a frame."""
    n = len(data)
    magic = data[magic_at]
    if magic == MAGIC_V1:
        if magic_at + 1 >= n:
            return -1
        return 6 + data[magic_at + 1] + 2
    if magic == MAGIC_V2:
        if magic_at + 2 >= n:
            return -1
        incompat = data[magic_at + 2]
        if incompat & ~_IFLAG_SIGNED:
            return None
        signed = _SIGNATURE_LEN if incompat & _IFLAG_SIGNED else 0
        return 10 + data[magic_at + 1] + 2 + signed
    return None


class _Scanner:
    def __init__(self, data: bytes) -> None:
        self.data = data
        self.mav = mavlink_dialect.MAVLink(None)
        self.raw: list[tuple[float, Any]] = []
        self.bad_bytes = 0
        self.bad_crc = 0
        self.undecodable = 0
        self.truncated_tail_bytes = 0
        self.last_good_s: float | None = None

    def try_record(self, pos: int) -> tuple[int, int, Any]:
        """Decode the record at ``pos``: (status, end offset, message or None)."""
        data = self.data
        n = len(data)
        if pos + 9 > n:
            return _SHORT, n, None
        magic_at = pos + 8
        length = _frame_length(data, magic_at)
        if length is None:
            return _NOT_A_FRAME, pos, None
        if length < 0 or magic_at + length > n:
            return _SHORT, n, None
        end = magic_at + length
        try:
            message = self.mav.decode(bytearray(data[magic_at:end]))
        except mavlink_dialect.MAVError as exc:
            status = _BAD_CRC if "CRC" in str(exc) else _UNDECODABLE
            return status, end, None
        if isinstance(message, mavlink_dialect.MAVLink_unknown):
            return _UNKNOWN_ID, end, None
        return _OK, end, message

    def next_record_plausible(self, pos: int) -> bool:
        """True when a record seems to start at ``pos`` (or the file ends exactly there)."""
        data = self.data
        if pos == len(data):
            return True
        if pos + 9 > len(data) or data[pos + 8] not in (MAGIC_V1, MAGIC_V2):
            return False
        (t_us,) = _TIMESTAMP.unpack_from(data, pos)
        if self.last_good_s is None:
            return _PLAUSIBLE_UNIX_S[0] <= t_us * 1e-6 <= _PLAUSIBLE_UNIX_S[1]
        return abs(t_us * 1e-6 - self.last_good_s) <= _NEXT_RECORD_WINDOW_S

    def next_candidate(self, pos: int) -> int:
        """Start of the next record candidate after ``pos`` (a magic byte 8 bytes on)."""
        data = self.data
        hits = [i for i in (data.find(b"\xfd", pos + 9), data.find(b"\xfe", pos + 9)) if i >= 0]
        return min(hits) - 8 if hits else len(data)

    def run(self) -> None:
        data = self.data
        n = len(data)
        pos = 0
        skip_start: int | None = None
        skip_began_short = False
        while pos < n:
            status, end, message = self.try_record(pos)
            if status == _OK:
                if skip_start is not None:
                    self.bad_bytes += pos - skip_start
                    skip_start = None
                (t_us,) = _TIMESTAMP.unpack_from(data, pos)
                self.raw.append((t_us * 1e-6, message))
                self.last_good_s = t_us * 1e-6
                pos = end
                continue
            if status in (_BAD_CRC, _UNDECODABLE, _UNKNOWN_ID) and self.next_record_plausible(end):
                if skip_start is not None:
                    self.bad_bytes += pos - skip_start
                    skip_start = None
                if status == _BAD_CRC:
                    self.bad_crc += 1
                else:
                    self.undecodable += 1
                pos = end
                continue
            if skip_start is None:
                skip_start = pos
                skip_began_short = status == _SHORT
            pos = self.next_candidate(pos)
        if skip_start is not None:
            if skip_began_short:
                self.truncated_tail_bytes += n - skip_start
            else:
                self.bad_bytes += n - skip_start


def _within(dt_s: float) -> bool:
    return -JUMP_BACK_S <= dt_s <= JUMP_FORWARD_S


def _correct_times(raw: list[tuple[float, Any]]) -> tuple[list[float], int, int]:
    """Times with isolated outliers replaced by their neighbour; jumps and gaps counted.

    A jump confirmed by the following record keeps its times: forwards it is a gap in the
    recording (counted in ``gaps``, not damage), backwards it is a clock jump (damage).
    """
    times = [t for t, _ in raw]
    out: list[float] = []
    jumps = 0
    gaps = 0
    for i, t in enumerate(times):
        nxt = times[i + 1] if i + 1 < len(times) else None
        if not out:
            after = times[i + 2] if i + 2 < len(times) else None
            if (
                nxt is not None
                and not _within(nxt - t)
                and after is not None
                and _within(after - nxt)
            ):
                jumps += 1
                out.append(nxt)
            else:
                out.append(t)
            continue
        prev = out[-1]
        if _within(t - prev):
            out.append(t)
            continue
        if nxt is not None and _within(nxt - t):
            if t > prev:
                gaps += 1
            else:
                jumps += 1
            out.append(t)
        else:
            jumps += 1
            out.append(prev)
    return out, jumps, gaps


def scan_tlog_bytes(data: bytes) -> TlogScan:
    """Decode every record of a tlog held in memory, counting the damage read past."""
    scanner = _Scanner(data)
    scanner.run()
    times, jumps, gaps = _correct_times(scanner.raw)
    records = []
    for t, (_, message) in zip(times, scanner.raw, strict=True):
        message._timestamp = t
        records.append(TlogRecord(t, message))
    return TlogScan(
        records=tuple(records),
        bad_bytes=scanner.bad_bytes,
        bad_crc=scanner.bad_crc,
        undecodable=scanner.undecodable,
        truncated_tail_bytes=scanner.truncated_tail_bytes,
        timestamp_jumps=jumps,
        time_gaps=gaps,
    )
