"""The files of one flight folder, written from the recorder's writer thread."""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
from pathlib import Path
from typing import IO, Any

import yaml

from follow.core.types import FlightMode, Frame, GimbalCommand, Telemetry, VelocityCommand
from follow.recording import mavlink_messages as mm
from follow.recording.config import RecorderConfig, VideoFormat
from follow.recording.items import ItemKind, RecordItem
from follow.recording.jsonable import to_jsonable
from follow.recording.tlog_writer import TlogWriter
from follow.recording.video import FrameStore, Mp4SegmentStore, PngChunkStore

__all__ = ["FRAME_INDEX_COLUMNS", "FlightFolder", "sha256_of"]

FRAMES_CSV = "frames.csv"
RESULTS_JSONL = "results.jsonl"
EVENTS_JSONL = "events.jsonl"
FLIGHT_TLOG = "flight.tlog"
CONFIG_YAML = "config.yaml"
WEIGHTS_JSON = "weights.json"
VIDEO_DIR = "video"
_GIMBAL_DEVICE_COMPONENT_ID = 154  # MAV_COMP_ID_GIMBAL: the gimbal's attitude comes from it
FRAME_INDEX_COLUMNS = (
    "frame_index",
    "t_capture_s",
    "t_receive_s",
    "t_capture_unix_s",
    "segment",
    "position",
)


def sha256_of(path: Path, chunk_bytes: int = 1 << 20) -> str:
    """Hex SHA-256 of a file."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(chunk_bytes):
            digest.update(chunk)
    return digest.hexdigest()


class _TextFile:
    """A line-oriented text file that counts its bytes."""

    def __init__(self, path: Path) -> None:
        self._file: IO[str] = open(path, "w", encoding="utf-8", newline="")  # noqa: SIM115
        self.bytes = 0

    def write(self, text: str) -> None:
        self._file.write(text)
        self.bytes += len(text.encode("utf-8"))

    def flush(self, fsync: bool) -> None:
        self._file.flush()
        if fsync:
            os.fsync(self._file.fileno())

    def close(self) -> None:
        if not self._file.closed:
            self.flush(fsync=True)
            self._file.close()


class FlightFolder:
    """Writes frames, the frame index, results, events, the tlog and the snapshots."""

    def __init__(
        self, flight_dir: Path, config: RecorderConfig, clock_offset_s: float, t0_s: float
    ):
        self.flight_dir = flight_dir
        self.config = config
        self.clock_offset_s = clock_offset_s
        self.t0_s = t0_s
        self._frames: FrameStore | None = None
        self._index: _TextFile | None = None
        self._results: _TextFile | None = None
        self._events: _TextFile | None = None
        self._tlog: TlogWriter | None = None
        self._extra_bytes = 0
        self._last_heartbeat_s: float | None = None
        self._last_mode: tuple[FlightMode, bool] | None = None
        self._last_gimbal_s = 0.0  # the newest gimbal report written

    def open(self) -> None:
        """Create the folder's files."""
        self.flight_dir.mkdir(parents=True, exist_ok=True)
        video_dir = self.flight_dir / VIDEO_DIR
        if self.config.video_format is VideoFormat.PNG:
            self._frames = PngChunkStore(video_dir, self.config.segment_duration_s)
        else:
            self._frames = Mp4SegmentStore(
                video_dir, self.config.segment_duration_s, self.config.video_fps,
                self.config.mp4_fourcc,
            )  # fmt: skip
        self._index = _TextFile(self.flight_dir / FRAMES_CSV)
        self._index.write(",".join(FRAME_INDEX_COLUMNS) + "\n")
        self._results = _TextFile(self.flight_dir / RESULTS_JSONL)
        self._events = _TextFile(self.flight_dir / EVENTS_JSONL)
        self._tlog = TlogWriter(
            self.flight_dir / FLIGHT_TLOG,
            flush_interval_s=self.config.flush_interval_s,
            fsync_interval_s=0.0,
        )

    def _unix(self, t_s: float) -> float:
        return t_s + self.clock_offset_s

    def _boot_ms(self, t_s: float) -> int:
        return max(0, int((t_s - self.t0_s) * 1000.0)) & 0xFFFFFFFF

    def write(self, item: RecordItem) -> None:
        """Write one item to its file."""
        kind = item.kind
        if kind == ItemKind.FRAME:
            self._write_frame(item)
        elif kind == ItemKind.RESULT:
            self._write_jsonl(self._results, item)
        elif kind == ItemKind.EVENT:
            self._write_jsonl(self._events, item)
        elif kind == ItemKind.TELEMETRY:
            self._write_telemetry(item)
        elif kind == ItemKind.SETPOINT:
            self._write_setpoint(item)
        elif kind == ItemKind.START:
            self._write_snapshots(item)

    def _write_frame(self, item: RecordItem) -> None:
        assert self._frames is not None and self._index is not None
        frame, t_receive_s = item.payload
        assert isinstance(frame, Frame)
        segment, position = self._frames.write(frame.image_bgr, frame.index, frame.t_capture_s)
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow(
            [frame.index, repr(float(frame.t_capture_s)), repr(float(t_receive_s)),
             f"{self._unix(frame.t_capture_s):.6f}", segment, position]
        )  # fmt: skip
        self._index.write(buf.getvalue())

    def _write_jsonl(self, target: _TextFile | None, item: RecordItem) -> None:
        assert target is not None
        record = {"t_s": item.t_s, "t_unix_s": round(self._unix(item.t_s), 6)}
        record.update(to_jsonable(item.payload))
        target.write(json.dumps(record, allow_nan=False, separators=(",", ":")) + "\n")

    def _write_telemetry(self, item: RecordItem) -> None:
        assert self._tlog is not None
        telemetry, lat_deg, lon_deg, alt_msl_m = item.payload
        assert isinstance(telemetry, Telemetry)
        cfg = self.config
        src = {"system_id": cfg.vehicle_system_id, "component_id": cfg.vehicle_component_id}
        t_unix, boot_ms = self._unix(item.t_s), self._boot_ms(item.t_s)
        mode_key = (telemetry.flight_mode, telemetry.armed)
        if (
            self._last_heartbeat_s is None
            or mode_key != self._last_mode
            or item.t_s - self._last_heartbeat_s >= cfg.heartbeat_interval_s
        ):
            hb = mm.heartbeat(telemetry.flight_mode, telemetry.armed, telemetry.in_air)
            self._tlog.write(hb, t_unix, **src)
            self._last_heartbeat_s, self._last_mode = item.t_s, mode_key
        self._tlog.write(mm.attitude(telemetry, boot_ms), t_unix, **src)
        self._tlog.write(mm.local_position_ned(telemetry, boot_ms), t_unix, **src)
        if telemetry.t_gimbal_s > self._last_gimbal_s and math.isfinite(telemetry.gimbal_pitch_deg):
            self._last_gimbal_s = telemetry.t_gimbal_s  # each gimbal report once
            gimbal_boot_ms = self._boot_ms(telemetry.t_gimbal_s)
            self._tlog.write(
                mm.gimbal_device_attitude_status(telemetry, gimbal_boot_ms), t_unix,
                system_id=cfg.vehicle_system_id, component_id=_GIMBAL_DEVICE_COMPONENT_ID,
            )  # fmt: skip
        if lat_deg is None and cfg.origin_lat_deg is not None and cfg.origin_lon_deg is not None:
            lat_deg, lon_deg = mm.offset_to_lat_lon(
                cfg.origin_lat_deg, cfg.origin_lon_deg, telemetry.north_m, telemetry.east_m
            )
            alt_msl_m = cfg.origin_alt_msl_m - telemetry.down_m
        if lat_deg is not None and lon_deg is not None:
            alt = alt_msl_m if alt_msl_m is not None else telemetry.relative_altitude_m
            msg = mm.global_position_int(telemetry, boot_ms, lat_deg, lon_deg, alt)
            self._tlog.write(msg, t_unix, **src)

    def _write_setpoint(self, item: RecordItem) -> None:
        assert self._tlog is not None
        command = item.payload
        cfg = self.config
        if isinstance(command, GimbalCommand):
            msg: Any = mm.gimbal_manager_set_pitchyaw(
                command, cfg.vehicle_system_id, cfg.vehicle_component_id
            )
        else:
            assert isinstance(command, VelocityCommand)
            msg = mm.velocity_setpoint(
                command, self._boot_ms(item.t_s), cfg.vehicle_system_id, cfg.vehicle_component_id
            )
        self._tlog.write(
            msg, self._unix(item.t_s),
            system_id=cfg.companion_system_id, component_id=cfg.companion_component_id,
        )  # fmt: skip

    def _write_snapshots(self, item: RecordItem) -> None:
        config_snapshot, weights_path = item.payload
        if config_snapshot is not None:
            text = yaml.safe_dump(to_jsonable(config_snapshot), sort_keys=False)
            (self.flight_dir / CONFIG_YAML).write_text(text, encoding="utf-8")
            self._extra_bytes += len(text)
        if weights_path is not None:
            path = Path(weights_path)
            identity: dict[str, Any] = {"path": str(path)}
            try:
                identity["size_bytes"] = path.stat().st_size
                identity["sha256"] = sha256_of(path)
            except OSError as exc:
                identity["error"] = f"cannot read weights: {exc.strerror or exc}"
            text = json.dumps(identity, indent=2) + "\n"
            (self.flight_dir / WEIGHTS_JSON).write_text(text, encoding="utf-8")
            self._extra_bytes += len(text)

    def flush(self, fsync: bool) -> None:
        """Flush all text files and the tlog."""
        for f in (self._index, self._results, self._events):
            if f is not None:
                f.flush(fsync)
        if self._tlog is not None:
            self._tlog.flush(fsync)

    def bytes_on_disk(self) -> int:
        """Bytes written to the folder so far (video as far as flushed)."""
        total = self._extra_bytes
        total += sum(f.bytes for f in (self._index, self._results, self._events) if f is not None)
        if self._tlog is not None:
            total += self._tlog.bytes_written
        if self._frames is not None:
            total += self._frames.bytes_on_disk()
        return total

    def close(self) -> None:
        """Close the video segment and every file."""
        if self._frames is not None:
            self._frames.close()
        for f in (self._index, self._results, self._events):
            if f is not None:
                f.close()
        if self._tlog is not None:
            self._tlog.close()
