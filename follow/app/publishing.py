"""What the app shows the operator: the published state, the preview JPEG and the live
status line."""

from __future__ import annotations

import asyncio
import sys
from typing import TYPE_CHECKING, Any

import cv2

from follow.app.report import annotate_frame
from follow.types import Frame

if TYPE_CHECKING:
    from follow.app.runtime import FollowApp

__all__ = ["fmt", "preview_jpeg", "preview_loop", "state_dict", "status_loop"]


def fmt(value: float | None, spec: str) -> str:
    """A number formatted, or a dash when unknown."""
    return "-" if value is None else format(value, spec)


def state_dict(app: FollowApp) -> dict[str, Any]:
    """The published state: follow state, box, score, fps, latency, command, telemetry."""
    tel, live = app.live.telemetry, app.live
    stats = app.worker.stats() if app.worker else None
    track = live.track
    cmd = live.command
    return {
        **app.supervisor.snapshot(app.clock()),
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
        "faults": list(app.faults)[-5:],
        "fault_count": app.fault_count,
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
    }


async def preview_loop(app: FollowApp) -> None:
    while True:
        await asyncio.sleep(1.0 / max(0.1, app.config.mqtt.preview_hz))
        frame = app.pump.latest if app.pump else None
        if frame is None or not app.mqtt.connected:
            continue
        jpeg = await asyncio.to_thread(preview_jpeg, app, frame)
        if jpeg is not None:
            await app.mqtt.publish_preview(
                jpeg, app.mqtt.frame_ts_of(frame.t_capture_s), frame.width_px, frame.height_px
            )


def preview_jpeg(app: FollowApp, frame: Frame) -> bytes | None:
    track = app.live.track
    img = annotate_frame(
        frame.image_bgr, app.state, track.box_xywh if track else None,
        track.score if track else None, app.live.command, app.world_time_s(),
    )  # fmt: skip
    mqtt = app.config.mqtt
    width = min(mqtt.preview_width_px, frame.width_px)
    img = cv2.resize(img, (width, max(1, round(width * frame.height_px / frame.width_px))))
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, mqtt.preview_jpeg_quality])
    return buf.tobytes() if ok else None


async def status_loop(app: FollowApp) -> None:
    while True:
        await asyncio.sleep(0.5)
        s = state_dict(app)
        tel = s["telemetry"]
        line = (
            f"\r[{app.world_time_s():6.1f}s] {s['state']:<9} "
            f"mode {tel['flight_mode']:<9} h {tel['height_m']:5.1f} m  "
            f"range {fmt(s['range_m'], '5.1f')} m  score {fmt(s['score'], '4.2f')}  "
            f"trk {fmt(s['tracker_fps'], '4.1f')} fps  "
            f"cmd fwd {s['command']['forward_m_s']:+4.1f} "
            f"yaw {s['command']['yaw_rate_deg_s']:+5.1f}"
        )
        sys.stderr.write(line.ljust(110))
        sys.stderr.flush()
