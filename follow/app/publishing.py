"""What the app shows the operator: the published state, the preview JPEG and the live
status line.

Each function takes the narrow inputs it needs (the supervisor's snapshot, the pipeline's
newest values as a :class:`PipelineView`, an :class:`OperatorView`), never the app itself.
"""

from __future__ import annotations

import asyncio
import logging
import sys
from collections.abc import Sequence
from typing import Any, Protocol, TextIO

import cv2

from follow.app.tracking import TrackingStats
from follow.config import MqttConfig
from follow.core.cancellation import raise_if_cancel_requested
from follow.core.types import (
    FollowState,
    Frame,
    GimbalCommand,
    TargetEstimate,
    Telemetry,
    TrackUpdate,
    VelocityCommand,
)
from follow.outputs.report import annotate_frame

__all__ = [
    "OperatorView",
    "PipelineView",
    "annotated_jpeg",
    "fmt",
    "preview_jpeg",
    "preview_loop",
    "state_dict",
    "status_loop",
    "status_text",
]

_log = logging.getLogger(__name__)


class PipelineView(Protocol):
    """The pipeline's newest values (``follow.pipeline.step.FollowStep`` has them)."""

    @property
    def telemetry(self) -> Telemetry: ...

    @property
    def track(self) -> TrackUpdate | None: ...

    @property
    def estimate(self) -> TargetEstimate | None: ...

    @property
    def command(self) -> VelocityCommand: ...  # the newest safe command

    @property
    def sending(self) -> bool: ...

    @property
    def gimbal_pointing(self) -> bool: ...  # the app holds the gimbal and points it

    @property
    def gimbal_command(self) -> GimbalCommand: ...  # the gimbal's rates in force


class OperatorView(Protocol):
    """What the preview and status loops read (``follow.app.adapters.AppView``)."""

    @property
    def step(self) -> PipelineView: ...

    @property
    def state(self) -> FollowState: ...

    def world_time_s(self) -> float: ...

    def state_dict(self) -> dict[str, Any]: ...

    def latest_frame(self) -> Frame | None: ...


def fmt(value: float | None, spec: str) -> str:
    """A number formatted, or a dash when unknown."""
    return "-" if value is None else format(value, spec)


def state_dict(
    snapshot: dict[str, object],
    live: PipelineView,
    stats: TrackingStats | None,
    faults: Sequence[str],
    fault_count: int,
) -> dict[str, Any]:
    """The published state: follow state, box, score, fps, latency, command, telemetry,
    and the newest faults."""
    tel = live.telemetry
    track = live.track
    cmd = live.command
    return {
        **snapshot,
        "box_xywh_px": list(track.box_xywh) if track else None,
        "score": track.score if track else None,
        "lost": track.lost if track else None,
        "tracker_fps": round(stats.fps, 2) if stats else None,
        "tracker_latency_ms_p50": round(stats.infer_ms_p50, 1) if stats else None,
        "command": {
            "forward_m_s": cmd.forward_m_s,
            "right_m_s": cmd.right_m_s,
            "down_m_s": cmd.down_m_s,
            "yaw_rate_deg_s": cmd.yaw_rate_deg_s,
        },
        "sending_setpoints": live.sending,
        "faults": list(faults)[-5:],
        "fault_count": fault_count,
        "range_m": live.estimate.range_m if live.estimate else None,
        "telemetry": {
            "connected": tel.connected,
            "armed": tel.armed,
            "in_air": tel.in_air,
            "flight_mode": tel.flight_mode.value,
            "height_m": round(tel.height_m, 2),
            "north_m": round(tel.north_m, 2),
            "east_m": round(tel.east_m, 2),
            "yaw_deg": round(tel.yaw_deg, 1),
            "battery_pct": tel.battery_remaining_pct,
        },
        "gimbal": _gimbal(live),
    }


def _gimbal(live: PipelineView) -> dict[str, Any] | None:
    """The gimbal's angles, who controls it and the app's rates; None without reports."""
    tel = live.telemetry
    if tel.t_gimbal_s <= 0.0:
        return None
    cmd = live.gimbal_command if live.gimbal_pointing else None
    return {
        "pitch_deg": round(tel.gimbal_pitch_deg, 1),
        "yaw_deg": round(tel.gimbal_yaw_deg, 1),
        "age_s": round(max(tel.t_s - tel.t_gimbal_s, 0.0), 2),
        "controller": tel.gimbal_controller or None,
        "pointing": live.gimbal_pointing,
        "pitch_rate_deg_s": round(cmd.pitch_rate_deg_s, 2) if cmd else None,
        "yaw_rate_deg_s": round(cmd.yaw_rate_deg_s, 2) if cmd else None,
    }


async def preview_loop(view: OperatorView, mqtt: Any, config: MqttConfig) -> None:
    """Publish the annotated newest frame at ``config.preview_hz`` while the broker is up."""
    while True:
        await asyncio.sleep(1.0 / max(0.1, config.preview_hz))
        frame = view.latest_frame()
        if frame is None or not mqtt.connected:
            continue
        try:
            jpeg = await asyncio.to_thread(preview_jpeg, view, frame, config)
        except Exception:  # a bad frame or box must never end the run
            _log.exception("preview of frame %d failed; skipped", frame.index)
            continue
        if jpeg is not None:
            await mqtt.publish_preview(
                jpeg, mqtt.frame_ts_of(frame.t_capture_s), frame.width_px, frame.height_px
            )
            raise_if_cancel_requested()  # a cancel lost in aiomqtt's wait_for


def preview_jpeg(view: OperatorView, frame: Frame, config: MqttConfig) -> bytes | None:
    """The MQTT preview: the annotated frame at the ``mqtt`` section's size and quality."""
    return annotated_jpeg(view, frame, config.preview_width_px, config.preview_jpeg_quality)


def annotated_jpeg(
    view: OperatorView, frame: Frame, width_px: int, jpeg_quality: int
) -> bytes | None:
    """The frame annotated (box, score, state, command), resized and JPEG-encoded."""
    track = view.step.track
    img = annotate_frame(
        frame.image_bgr, view.state, track.box_xywh if track else None,
        track.score if track else None, view.step.command, view.world_time_s(),
    )  # fmt: skip
    width = min(width_px, frame.width_px)
    img = cv2.resize(img, (width, max(1, round(width * frame.height_px / frame.width_px))))
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)])
    return buf.tobytes() if ok else None


def status_text(view: OperatorView) -> str:
    """One line: time, state, mode, height, range, score, tracker fps, command (and the
    gimbal's pitch/yaw where it reports)."""
    s = view.state_dict()
    tel = s["telemetry"]
    gimbal = s.get("gimbal")
    return (
        f"[{view.world_time_s():6.1f}s] {s['state']:<9} "
        f"mode {tel['flight_mode']:<9} h {tel['height_m']:5.1f} m  "
        f"range {fmt(s['range_m'], '5.1f')} m  score {fmt(s['score'], '4.2f')}  "
        f"trk {fmt(s['tracker_fps'], '4.1f')} fps  "
        f"cmd fwd {s['command']['forward_m_s']:+4.1f} "
        f"yaw {s['command']['yaw_rate_deg_s']:+5.1f}"
        + (
            f"  gimbal {gimbal['pitch_deg']:+5.1f}/{gimbal['yaw_deg']:+5.1f}"
            if gimbal is not None
            else ""
        )
    )


class _ClearStatusLine(logging.Filter):
    """Clears the terminal's status line before a log line is written over it."""

    def __init__(self, terminal: TextIO) -> None:
        super().__init__()
        self.terminal = terminal

    def filter(self, record: logging.LogRecord) -> bool:
        self.terminal.write("\r\x1b[K")
        return True


async def status_loop(view: OperatorView, stream: TextIO | None = None) -> None:
    """The live status: on a terminal, one line redrawn twice a second (log lines clear it
    first, so they never break into it); to a file or a pipe, a log line once a second,
    with no carriage returns."""
    out = stream or sys.stderr
    if not out.isatty():
        while True:
            await asyncio.sleep(1.0)
            _log.info("status %s", status_text(view))
    clearer = _ClearStatusLine(out)
    handlers = logging.getLogger().handlers
    for handler in handlers:
        handler.addFilter(clearer)
    try:
        while True:
            await asyncio.sleep(0.5)
            out.write("\r" + status_text(view).ljust(110))
            out.flush()
    finally:
        for handler in handlers:
            handler.removeFilter(clearer)
        out.write("\n")
