"""Replay of a flight from another ground station: a ``.tlog`` (telemetry) plus a video.

Frame ``i`` of the video is at ``i / fps`` seconds; ``--time-offset`` is the tlog time
(seconds since its first record) of the first frame. The tracker starts on ``--init``
in the first frame, and one control tick runs per frame with the log's telemetry at
that frame's time. The operator is modelled as the demo's: engage as soon as the
supervisor allows. While we would be commanding, a log mode of HOLD or OFFBOARD/GUIDED
is taken as OFFBOARD (the vehicle would have accepted our offboard mode); a pilot's mode
in the log still counts as a takeover. Setpoints found in the log
(SET_POSITION_TARGET_LOCAL_NED with velocities) are the reference of the command diff.
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from follow.config import AppConfig, config_digest
from follow.core.types import FlightMode, FollowState, Telemetry, TrackUpdate
from follow.logs import LogError, Setpoint, read_tlog
from follow.pipeline.operator import OperatorEvent
from follow.pipeline.step import FollowStep, TickInput
from follow.replay.compare import AXES, transitions
from follow.replay.errors import ReplayError
from follow.replay.frames import AnnotatedOutput
from follow.replay.log_telemetry import LogTelemetry
from follow.replay.plots import write_flight_plots
from follow.replay.progress import ProgressBar
from follow.replay.rows import ReplayRow, ReplayRowWriter
from follow.replay.setup import ReplaySettings, camera_for
from follow.replay.trackers import build_image_tracker, can_recentre, recentre
from follow.tracking.backends import lost_score_of

__all__ = ["replay_external"]

_MATCH_WINDOW_S = 0.5  # a log setpoint is compared with the tick nearest it, if this close


def _as_offboard(tel: Telemetry, commanding: bool) -> Telemetry:
    if commanding and tel.flight_mode in (FlightMode.HOLD, FlightMode.OFFBOARD):
        return dataclasses.replace(tel, flight_mode=FlightMode.OFFBOARD)
    return tel


def _setpoint_body(sp: Setpoint, yaw_deg: float) -> dict[str, float]:
    vx, vy, vz = sp.velocity_m_s
    if "BODY" not in sp.frame.upper():
        c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
        vx, vy = vx * c + vy * s, -vx * s + vy * c
    return {
        "forward_m_s": vx, "right_m_s": vy, "down_m_s": vz,
        "yaw_rate_deg_s": math.degrees(sp.yaw_rate_rad_s),
    }  # fmt: skip


def _compare_setpoints(
    rows: list[ReplayRow], setpoints: list[Setpoint], offset_s: float
) -> tuple[dict[str, Any], dict[str, np.ndarray] | None]:
    """Log setpoints in the replayed span against the nearest replayed safe command."""
    if not rows:
        return {"in_span": 0, "with_velocity": 0}, None
    t = np.array([r.t_s for r in rows])
    inside = [s for s in setpoints if t[0] - _MATCH_WINDOW_S <= s.t_s - offset_s <= t[-1]]
    matched: list[tuple[float, dict[str, float], ReplayRow]] = []
    for sp in inside:
        if not any(math.isfinite(v) for v in sp.velocity_m_s):
            continue
        i = int(np.argmin(np.abs(t - (sp.t_s - offset_s))))
        if abs(t[i] - (sp.t_s - offset_s)) <= _MATCH_WINDOW_S:
            matched.append(
                (sp.t_s - offset_s, _setpoint_body(sp, rows[i].telemetry.yaw_deg), rows[i])
            )
    out: dict[str, Any] = {"in_span": len(inside), "with_velocity": len(matched)}
    for axis in AXES:
        d = [m[1][axis] - getattr(m[2].replayed.safe_command, axis) for m in matched]
        d = [v for v in d if math.isfinite(v)]
        out[axis] = {"rms": math.sqrt(sum(v * v for v in d) / len(d)) if d else None, "n": len(d)}
    if not matched:
        return out, None
    ref = {"t_rel_s": np.array([m[0] - rows[0].t_s for m in matched])}
    for axis in AXES:
        ref[axis] = np.array([m[1][axis] for m in matched])
    return out, ref


def replay_external(
    video: Path, tlog: Path, out_dir: Path, config: AppConfig, settings: ReplaySettings
) -> dict[str, Any]:
    """Replay ``video`` with ``tlog``'s telemetry into ``out_dir``; the summary."""
    wall0 = time.perf_counter()
    if settings.init_box_xywh_px is None:
        raise ReplayError("--video/--tlog needs --init x,y,w,h (the target in the first frame)")
    try:
        log = read_tlog(tlog)
    except LogError as exc:
        raise ReplayError(str(exc)) from exc
    telemetry = LogTelemetry(log)
    if not telemetry.has_position:
        raise ReplayError(f"{tlog}: no position messages (LOCAL_POSITION_NED/GLOBAL_POSITION_INT)")
    capture = cv2.VideoCapture(str(video))
    if not capture.isOpened():
        raise ReplayError(f"{video}: cannot open the video")
    fps = float(capture.get(cv2.CAP_PROP_FPS) or 0.0) or 30.0
    total = int(capture.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
    if settings.max_frames is not None:
        total = min(total, settings.max_frames) if total else settings.max_frames
    name = "mil" if settings.tracker == "recorded" else settings.tracker
    tracker = build_image_tracker(name, settings.weights, settings.device)
    step = FollowStep(config, camera_for(config), lost_score_of(config.tracker))
    searchable = can_recentre(tracker)
    out_dir.mkdir(parents=True, exist_ok=True)
    annotated = AnnotatedOutput(out_dir / "replay.mp4", fps) if settings.write_video else None
    writer = ReplayRowWriter(out_dir / "replay.jsonl")
    bar = ProgressBar(total, "replay", enabled=settings.progress)
    rows: list[ReplayRow] = []
    outside_log = unreadable = 0
    engage_blockers: dict[str, int] = {}
    period_s = 1.0 / fps
    try:
        i = 0
        while settings.max_frames is None or i < settings.max_frames:
            ok, image = capture.read()
            if not ok:
                if total and i < total:
                    unreadable += total - i  # a truncated or damaged video ends early
                break
            t_s = i * period_s
            t_log = t_s + settings.time_offset_s
            outside_log += not telemetry.covers(t_log)
            tel = _as_offboard(telemetry.at(t_log, t_s), step.supervisor.commanding)
            size = (int(image.shape[1]), int(image.shape[0]))
            if i == 0:
                tracker.init(image, settings.init_box_xywh_px)
                step.operate(OperatorEvent(t_s, "select"))
                update = None
            else:
                t0 = time.perf_counter()
                result = tracker.update(image)
                x, y, w, h = (float(v) for v in result.box_xywh)
                infer_ms = (time.perf_counter() - t0) * 1000.0
                box = (x, y, w, h)
                update = TrackUpdate(
                    1, i, t_s, t_s, box, float(result.score), bool(result.lost), infer_ms
                )
            out = step.tick(TickInput(t_s, period_s, tel, t_s, size, update, searchable))
            if out.search_pixel is not None:
                recentre(tracker, out.search_pixel)
            if step.state == FollowState.TRACKING:
                blocker = step.engage_blocker(t_s)
                if blocker is None:
                    step.operate(OperatorEvent(t_s, "engage"))
                else:
                    engage_blockers[blocker] = engage_blockers.get(blocker, 0) + 1
            row = ReplayRow(i, t_s, t_s, period_s, i, i, tel, out, None)
            writer.write(row)
            rows.append(row)
            if annotated is not None:
                track = step.track
                box_px = track.box_xywh if track else None
                score = track.score if track else None
                annotated.annotation = (out.state, box_px, score, out.safe_command, t_s)
                annotated.write(i, image)
            i += 1
            bar.update(i)
    finally:
        capture.release()
        bar.close()
        writer.close()
        if annotated is not None:
            annotated.close()
    diff, reference = _compare_setpoints(rows, list(log.setpoints), settings.time_offset_s)
    plots = write_flight_plots(out_dir, rows, config.controller.follow_distance_m,
                               "tlog setpoint", reference)  # fmt: skip
    wall_s = time.perf_counter() - wall0
    span_s = rows[-1].t_s if rows else 0.0
    following = sum(1 for r in rows if r.replayed.state == FollowState.FOLLOWING)
    return {
        "source_kind": "external",
        "video": str(video),
        "tlog": str(tlog),
        "tracker": name,
        "config_digest": config_digest(config),
        "time_offset_s": settings.time_offset_s,
        "fps": fps,
        "frames": len(rows),
        "span_s": span_s,
        "wall_s": wall_s,
        "speed_x_real_time": span_s / wall_s if wall_s > 0 else None,
        "ticks_following": following,
        "states_replayed": transitions(rows, recorded=False),
        "engage_blockers": engage_blockers,
        "tlog_modes": [m.mode for m in log.modes],
        "tlog_span_s": log.duration_s,
        "setpoint_diff": diff,
        "input_damage": {
            "tlog": dataclasses.asdict(log.damage),
            "frames_outside_tlog": outside_log,
            "unreadable_frames": unreadable,
        },
        "outputs": [
            "replay.jsonl",
            *(p.name for p in plots),
            *(["replay.mp4"] if annotated else []),
        ],
    }
