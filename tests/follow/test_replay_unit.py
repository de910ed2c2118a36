"""Replay building blocks without the sim: recorded values back into value objects,
operator actions in time order, the pipeline's determinism, log modes, the progress bar."""

from __future__ import annotations

import dataclasses
import io
import json
import math
from collections.abc import Iterator
from typing import Any

import pytest

from follow.config import SiamAPNTrackerConfig, load_config
from follow.core.types import FlightMode, FollowState, Telemetry, VelocityCommand
from follow.pipeline.operator import recorded_events
from follow.pipeline.step import FollowStep, TickInput, TickOutput
from follow.recording.jsonable import to_jsonable
from follow.replay.log_telemetry import flight_mode_of
from follow.replay.operator import OperatorTimeline
from follow.replay.progress import ProgressBar
from follow.replay.records import RecordError, telemetry_from, track_from
from follow.replay.setup import camera_for
from follow.tracking.backends import lost_score_of


def _track_dict(box: tuple[float, ...], t_s: float, frame_index: int) -> dict[str, object]:
    return {"generation": 1, "frame_index": frame_index, "t_capture_s": t_s, "t_result_s": t_s,
            "box_xywh": list(box), "score": 0.9, "lost": False, "infer_ms": 1.0}  # fmt: skip


def _roundtrip(value: object) -> object:
    return json.loads(json.dumps(to_jsonable(value), allow_nan=False))


def test_recorded_values_come_back_bit_for_bit_with_nan_restored() -> None:
    tel = Telemetry(
        t_s=12.345678901234567, north_m=1.0 / 3.0, yaw_deg=math.nan, down_m=-10.000000000000002,
        flight_mode=FlightMode.OFFBOARD, armed=True, in_air=True, connected=True,
    )  # fmt: skip
    back = telemetry_from(_roundtrip(tel))  # type: ignore[arg-type]
    assert back.north_m == tel.north_m and back.down_m == tel.down_m and back.t_s == tel.t_s
    assert math.isnan(back.yaw_deg)
    assert back.flight_mode == FlightMode.OFFBOARD and back.armed and back.connected
    track = track_from(_track_dict((1.5, 2, 3, 4), 3.0, 7) | {"generation": 2})
    assert track is not None and track.box_xywh == (1.5, 2.0, 3.0, 4.0) and track.generation == 2
    with pytest.raises(RecordError):
        track_from({"box_xywh": [1, 2, 3, 4]})


def test_operator_actions_sorted_by_time_and_malformed_counted() -> None:
    events: list[dict[str, Any]] = [
        {"kind": "operator", "t_s": 2.0, "action": "engage", "accepted": True},
        {"kind": "state", "t_s": 1.0},
        {"kind": "operator", "t_s": 1.0, "action": "select", "frame_index": 3},
        {"kind": "operator", "action": "cancel"},
    ]
    actions, bad = recorded_events(events)
    assert [a.action for a in actions] == ["select", "engage"] and bad == 1
    assert actions[0].fields == {"frame_index": 3}


def _flying(t_s: float) -> Telemetry:
    return Telemetry(t_s=t_s, down_m=-9.5, flight_mode=FlightMode.HOLD, armed=True, in_air=True,
                     health_ok=True, connected=True)  # fmt: skip


def _drive(
    ticks: int, overrides: tuple[str, ...] = (), lost_from: int | None = None
) -> Iterator[tuple[FollowStep, TickOutput]]:
    """Select at 0.05 s, engage at 0.5 s, and track a box moving right 1 px a tick (lost
    from tick ``lost_from`` on); each tick's step and output, at 30 Hz."""
    config = load_config(None, ["camera.from_scenario=false", *overrides])
    step = FollowStep(config, camera_for(config), lost_score_of(config.tracker))
    can_search = isinstance(config.tracker, SiamAPNTrackerConfig)  # the replay's rule
    actions, _ = recorded_events([
        {"kind": "operator", "t_s": 0.05, "action": "select"},
        {"kind": "operator", "t_s": 0.5, "action": "engage"},
    ])  # fmt: skip
    timeline = OperatorTimeline(actions, step)
    for i in range(ticks):
        t = i / 30.0
        timeline.apply_until(t, 0.0)
        box = (300.0 + i, 200.0, 20.0, 50.0)
        track = _track_dict(box, t, i)
        if lost_from is not None and i >= lost_from:
            track |= {"lost": True, "score": -0.1}
        update = track_from(track)
        inputs = TickInput(t, 1 / 30.0, _flying(t), t, (640, 480), update if i else None)
        tick = step.tick(dataclasses.replace(inputs, can_search=can_search))
        yield step, tick


def _run_pipeline() -> list[tuple[FollowState, VelocityCommand, bool]]:
    return [(tick.state, tick.safe_command, tick.sending) for _, tick in _drive(60)]


def test_the_pipeline_follows_the_operator_and_is_deterministic() -> None:
    first = _run_pipeline()
    assert first == _run_pipeline()
    states = [s for s, _, _ in first]
    assert states[0] == FollowState.IDLE and states[2] == FollowState.TRACKING
    assert states[-1] == FollowState.FOLLOWING
    assert first[-1][2] is True  # sending after the engage
    assert any(not c.is_zero for _, c, _ in first[20:])


def _search_pixels(overrides: tuple[str, ...]) -> list[tuple[float, float] | None]:
    """Follow the box for 2 s, then lose it: the search pixel of each lost tick."""
    return [
        tick.search_pixel
        for _, tick in _drive(90, overrides, lost_from=60)
        if tick.state == FollowState.LOST
    ]


def test_a_replay_searches_for_a_lost_target_as_the_app_does() -> None:
    # The box moved right 1 px a tick; lost, the search goes on to the right of its last
    # place (x 360-380), and only for a tracker the app can send (SiamAPN, not the oracle).
    pixels = _search_pixels(())
    assert pixels and all(p is not None for p in pixels)
    xs = [p[0] for p in pixels if p is not None]
    assert 360.0 < xs[0] < xs[-1] < 640.0
    assert all(0.0 < p[1] < 480.0 for p in pixels if p is not None)
    oracle = _search_pixels(("tracker.type=oracle",))
    assert oracle and all(p is None for p in oracle)


def test_log_mode_names_map_to_app_modes() -> None:
    assert flight_mode_of("GUIDED") == FlightMode.OFFBOARD
    assert flight_mode_of("POSCTL") == FlightMode.POSCTL
    assert flight_mode_of("QLAND") == FlightMode.LAND
    assert flight_mode_of("something") == FlightMode.UNKNOWN


def test_progress_bar_prints_plain_lines_off_a_terminal() -> None:
    stream = io.StringIO()
    bar = ProgressBar(20, "replay", stream=stream)
    for i in range(1, 21):
        bar.update(i)
    bar.close()
    lines = stream.getvalue().splitlines()
    assert lines[-1].startswith("replay [") and "100% 20/20" in lines[-1]
    assert 5 <= len(lines) <= 12
