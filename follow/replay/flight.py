"""Replay of a recorded flight: the recorded ticks through the estimator, the supervisor,
the controller and the safety filter again (and the tracker, when asked), with the
recorded times, telemetry and operator actions. See docs/replay.md."""

from __future__ import annotations

import bisect
import dataclasses
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from follow.config import AppConfig, SiamAPNTrackerConfig, config_digest
from follow.core.types import TrackUpdate
from follow.pipeline.operator import OperatorEvent, recorded_events
from follow.pipeline.step import FollowStep, TickInput
from follow.recording import Recording, read_recording
from follow.replay.compare import command_diff, gimbal_command_diff, state_diff, transitions
from follow.replay.frames import AnnotatedOutput, FrameCursor
from follow.replay.operator import OperatorTimeline
from follow.replay.plots import write_flight_plots
from follow.replay.progress import ProgressBar
from follow.replay.records import (
    RecordError,
    command_from,
    estimate_from,
    gimbal_command_from,
    state_from,
    telemetry_from,
    track_from,
)
from follow.replay.rows import RecordedTick, ReplayRow, ReplayRowWriter
from follow.replay.setup import ReplaySettings, camera_for
from follow.replay.trackers import build_image_tracker, can_recentre, recentre
from follow.tracking.backends import lost_score_of

__all__ = ["replay_recording"]

_TICK_GAP_FACTOR = 2.5  # a tick later than this many periods: a tick is missing


@dataclasses.dataclass(frozen=True)
class _Tick:
    t_s: float
    dt_s: float
    frame_index: int
    telemetry: Any
    track: TrackUpdate | None
    camera_frame_index: int | None
    camera_t_capture_s: float | None
    camera_size_px: tuple[int, int] | None
    can_search: bool | None  # as the live tick had it (None: a recording from before)
    recorded: RecordedTick


def _parse_tick(line: dict[str, Any]) -> _Tick:
    for key in ("t_s", "dt_s", "telemetry", "state"):
        if line.get(key) is None:
            raise RecordError(f"results line without {key}")
    track = track_from(line.get("track"))
    size = line.get("camera_size_px")
    cam_t = line.get("camera_t_capture_s")
    cam_i = line.get("camera_frame_index")
    return _Tick(
        t_s=float(line["t_s"]),
        dt_s=float(line["dt_s"]),
        frame_index=int(line.get("frame_index", -1)),
        telemetry=telemetry_from(line["telemetry"]),
        track=track,
        camera_frame_index=int(cam_i) if cam_i is not None else None,
        camera_t_capture_s=float(cam_t) if cam_t is not None else None,
        camera_size_px=(int(size[0]), int(size[1])) if size else None,
        can_search=bool(line["can_search"]) if "can_search" in line else None,
        recorded=RecordedTick(
            command=command_from(line.get("command")),
            safe_command=command_from(line.get("safe_command")),
            state=state_from(line["state"]),
            sending=bool(line.get("sending", False)),
            score=track.score if track is not None else None,
            estimate=estimate_from(line.get("estimate")),
            gimbal_command=gimbal_command_from(line.get("gimbal_command")),
        ),
    )


class _CameraClock:
    """The newest frame at a time, from ``frames.csv`` (recordings without ``camera_*``)."""

    def __init__(self, rec: Recording) -> None:
        entries = sorted(rec.frame_index, key=lambda e: e.t_receive_s)
        self._t = [e.t_receive_s for e in entries]
        self._entries = entries

    def at(self, t_s: float) -> tuple[int | None, float | None]:
        i = bisect.bisect_right(self._t, t_s) - 1
        if i < 0:
            return None, None
        return self._entries[i].frame_index, self._entries[i].t_capture_s


class _Retracker:
    """An image tracker re-run on the frames the live tracker processed."""

    def __init__(
        self, settings: ReplaySettings, cursor: FrameCursor, flight_tracker: object
    ) -> None:
        from follow.config import SiamAPNTrackerConfig
        from follow.tracking.backends import siamapn_overrides

        # A SiamAPN flight re-runs with its own inference and lost settings.
        flight_settings = (
            siamapn_overrides(flight_tracker)
            if isinstance(flight_tracker, SiamAPNTrackerConfig)
            else None
        )
        self.tracker = build_image_tracker(
            settings.tracker, settings.weights, settings.device, overrides=flight_settings
        )
        self.cursor = cursor
        self.active = False
        self.generation = 0
        self.missing_frames = 0

    def select(self, action: OperatorEvent) -> None:
        index = int(action.fields.get("frame_index", -1))
        box = action.fields.get("box_xywh_px")
        image = self.cursor.get(index)
        if image is None or not box:
            self.missing_frames += 1
            self.active = False
            return
        self.tracker.init(image, tuple(float(v) for v in box))
        self.generation += 1
        self.active = True

    def cancel(self) -> None:
        self.active = False

    @property
    def can_recentre(self) -> bool:
        """Whether this tracker can be sent to search elsewhere (SiamAPN can)."""
        return can_recentre(self.tracker)

    def recentre(self, centre_xy_px: tuple[float, float]) -> None:
        """Search around ``centre_xy_px`` from the next frame on (as the live app does)."""
        if self.active:
            recentre(self.tracker, centre_xy_px)

    def update(self, recorded: TrackUpdate) -> TrackUpdate | None:
        if not self.active:
            return None
        image = self.cursor.get(recorded.frame_index)
        if image is None:
            self.missing_frames += 1
            return None
        t0 = time.perf_counter()
        result = self.tracker.update(image)
        infer_ms = (time.perf_counter() - t0) * 1000.0
        x, y, w, h = (float(v) for v in result.box_xywh)
        return dataclasses.replace(
            recorded, generation=self.generation, box_xywh=(x, y, w, h),
            score=float(result.score), lost=bool(result.lost), infer_ms=infer_ms,
        )  # fmt: skip


def _frames_of(rec: Recording) -> Iterator[tuple[int, np.ndarray]]:
    for frame in rec.frames():
        yield frame.frame_index, frame.image_bgr


def replay_recording(
    source: Path, out_dir: Path, config: AppConfig, settings: ReplaySettings
) -> dict[str, Any]:
    """Replay one recording folder into ``out_dir``; the summary (also ``summary.json``)."""
    wall0 = time.perf_counter()
    rec = read_recording(source)
    ticks: list[_Tick] = []
    bad_ticks = 0
    for line in rec.results:
        try:
            ticks.append(_parse_tick(line))
        except (RecordError, KeyError, TypeError, ValueError):
            bad_ticks += 1
    events, bad_events = recorded_events(rec.events)
    step = FollowStep(config, camera_for(config), lost_score_of(config.tracker))
    assert step.estimator is not None
    k = step.estimator.camera.intrinsics
    default_size = (int(k.width_px), int(k.height_px))
    out_dir.mkdir(parents=True, exist_ok=True)
    fps = float(rec.manifest.get("video", {}).get("fps", 30.0) or 30.0)
    video = AnnotatedOutput(out_dir / "replay.mp4", fps) if settings.write_video else None
    retrack = settings.tracker != "recorded"
    cursor = FrameCursor(_frames_of(rec), on_frame=video.write if video else None)
    if video is not None:
        video.enabled = False  # frames before the first tick (take-off) are not drawn
    tracker = _Retracker(settings, cursor, config.tracker) if retrack else None
    # Whether the tracker can be sent to search: the recorded tracker's as its config says
    # (SiamAPN can), a re-run tracker's its own.
    can_recentre = (
        tracker.can_recentre if tracker is not None
        else isinstance(config.tracker, SiamAPNTrackerConfig)
    )  # fmt: skip
    timeline = OperatorTimeline(
        events, step,
        on_select=tracker.select if tracker else None,
        on_cancel=tracker.cancel if tracker else None,
    )  # fmt: skip
    clock = _CameraClock(rec)
    writer = ReplayRowWriter(out_dir / "replay.jsonl")
    rows: list[ReplayRow] = []
    bar = ProgressBar(len(ticks), "replay", enabled=settings.progress)
    t0 = ticks[0].t_s if ticks else 0.0
    period_s = 1.0 / config.flight.setpoint_hz
    gaps = 0
    try:
        for i, tick in enumerate(ticks):
            if i and tick.t_s - ticks[i - 1].t_s > _TICK_GAP_FACTOR * period_s:
                gaps += 1
            cam_index, cam_t = tick.camera_frame_index, tick.camera_t_capture_s
            if cam_t is None:
                cam_index, cam_t = clock.at(tick.t_s)
            if video is not None and not video.enabled and cam_index is not None:
                cursor.advance_to(cam_index - 1)  # take-off frames: decoded, not drawn
                video.enabled = True
            if video is not None or tracker is not None:
                cursor.advance_to(cam_index if cam_index is not None else -1)
            timeline.apply_until(tick.t_s, t0)
            update = tick.track
            if tracker is not None and update is not None:
                update = tracker.update(update)
            size = tick.camera_size_px or cursor.size_px or default_size
            can_search = cam_t is not None and can_recentre
            if tick.can_search is not None and not retrack:
                can_search = tick.can_search  # what the flight's tick had
            out = step.tick(
                TickInput(tick.t_s, tick.dt_s, tick.telemetry, cam_t, size, update, can_search)
            )
            if tracker is not None and out.search_pixel is not None:
                tracker.recentre(out.search_pixel)
            row = ReplayRow(
                index=i, t_s=tick.t_s, t_rel_s=tick.t_s - t0, dt_s=tick.dt_s,
                frame_index=tick.frame_index, camera_frame_index=cam_index,
                telemetry=tick.telemetry, replayed=out, recorded=tick.recorded,
            )  # fmt: skip
            writer.write(row)
            rows.append(row)
            if video is not None:
                track = step.track
                video.annotation = (
                    out.state, track.box_xywh if track else None,
                    track.score if track else None, out.safe_command, tick.t_s - t0,
                )  # fmt: skip
            bar.update(i + 1)
        timeline.apply_rest(t0)
        if video is not None:
            cursor.finish()
    finally:
        bar.close()
        writer.close()
        if video is not None:
            video.close()
    outputs = _outputs(out_dir, rows, config, video is not None)
    wall_s = time.perf_counter() - wall0  # reading, replaying and writing everything
    span_s = ticks[-1].t_s - t0 if ticks else 0.0
    summary: dict[str, Any] = {
        "source_kind": "recording",
        "source": str(source),
        "tracker": settings.tracker,
        "config_digest": config_digest(config),
        "recording_complete": rec.complete,
        "ticks": len(rows),
        "span_s": span_s,
        "replayed_until_t_s": ticks[-1].t_s if ticks else None,
        "wall_s": wall_s,
        "speed_x_real_time": span_s / wall_s if wall_s > 0 else None,
        "command_diff": command_diff(rows, "command"),
        "safe_command_diff": command_diff(rows, "safe_command"),
        "state_diff": state_diff(rows),
        "gimbal_command_diff": gimbal_command_diff(rows),
        "differs_from_recording": any(
            r.recorded is not None
            and (
                r.recorded.safe_command != r.replayed.safe_command
                or r.state_differs
                or r.recorded.gimbal_command != r.replayed.gimbal_command
            )
            for r in rows
        ),
        "states_replayed": transitions(rows, recorded=False),
        "states_recorded": transitions(rows, recorded=True),
        "final_state": step.state.value,
        "operator_actions": timeline.applied,
        "runtime_set_params": [
            {"t_rel_s": round(t - t0, 4), "name": n, "value": v} for t, n, v in step.set_params
        ],
        "input_damage": {
            "damaged_lines": rec.damaged_lines,
            "bad_tick_records": bad_ticks,
            "bad_operator_events": bad_events,
            "tick_gaps": gaps,
            "recorder_dropped": dict(rec.manifest.get("dropped", {}) or {}),
            "frames_indexed": len(rec.frame_index),
            "frames_decoded": cursor.decoded if (video or tracker) else None,
            "tracker_frames_missing": tracker.missing_frames if tracker else 0,
            "tlog": dataclasses.asdict(rec.tlog.damage) if rec.tlog is not None else None,
        },
        "outputs": outputs,
    }
    return summary


def _outputs(out_dir: Path, rows: list[ReplayRow], config: AppConfig, video: bool) -> list[str]:
    paths = write_flight_plots(out_dir, rows, config.controller.follow_distance_m)
    names = ["replay.jsonl", *(p.name for p in paths)]
    if video:
        names.append("replay.mp4")
    return names
