"""Scenario schema, loading errors, and the world's motion models."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from follow.core.geometry import CameraModel
from sim.scenario import (
    SCENARIO_DIR,
    Scenario,
    ScenarioError,
    load_scenario,
    resolve_scenario_path,
    scenario_from_dict,
)
from sim.world import World

SHIPPED = sorted(SCENARIO_DIR.glob("*.yaml"))
REQUIRED = {"walking_person", "runner_occlusion", "car_road", "crossing_lookalikes", "fast_lowres"}


def _minimal(**extra: object) -> dict:
    data: dict = {
        "name": "t",
        "targets": [
            {"kind": "person", "motion": {"type": "waypoints", "points_ne_m": [[0, 0], [10, 0]]}}
        ],
    }
    data.update(extra)
    return data


def test_required_scenarios_are_shipped() -> None:
    assert {p.stem for p in SHIPPED} >= REQUIRED


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_shipped_scenarios_load_and_build(path: Path) -> None:
    s = load_scenario(path)
    assert s.name == path.stem
    assert isinstance(s.camera_model(), CameraModel)
    world = World(s)
    for t in np.linspace(0.0, s.duration_s, 50):
        assert world.target_state(float(t)).speed_m_s <= 15.0 + 1e-6


def test_camera_model_follows_the_camera_section() -> None:
    s = scenario_from_dict(
        _minimal(
            camera={
                "width_px": 320,
                "height_px": 240,
                "hfov_deg": 90,
                "pitch_down_deg": 45,
                "fps": 10,
            }
        )
    )
    cam = s.camera_model()
    assert (cam.intrinsics.width_px, cam.intrinsics.height_px) == (320, 240)
    assert cam.intrinsics.fx_px == pytest.approx(160.0)
    assert cam.mount.pitch_down_deg == 45
    assert s.camera.fps == 10


def test_wind_and_vehicle_sections_have_the_documented_defaults() -> None:
    s = scenario_from_dict(_minimal())
    assert (
        s.wind.mean_north_m_s,
        s.wind.mean_east_m_s,
        s.wind.gust_std_m_s,
        s.wind.gust_tau_s,
    ) == (0, 0, 0, 2)
    assert (
        s.vehicle.start_north_m,
        s.vehicle.start_east_m,
        s.vehicle.start_yaw_deg,
        s.vehicle.takeoff_alt_m,
    ) == (0, 0, 0, 10)


def test_models_are_frozen() -> None:
    s = scenario_from_dict(_minimal())
    with pytest.raises(Exception):  # noqa: B017 - pydantic raises ValidationError
        s.seed = 3  # type: ignore[misc]


def test_unknown_key_names_file_and_field(tmp_path: Path) -> None:
    p = tmp_path / "bad.yaml"
    p.write_text(
        "name: x\ntargets:\n  - kind: person\n    colour: red\n"
        "    motion: {type: waypoints, points_ne_m: [[0, 0], [1, 0]]}\n"
    )
    with pytest.raises(ScenarioError) as err:
        load_scenario(p)
    msg = str(err.value)
    assert str(p) in msg and "targets[0].colour" in msg


def test_out_of_range_speed_names_the_field(tmp_path: Path) -> None:
    p = tmp_path / "fast.yaml"
    p.write_text(
        "name: x\ntargets:\n  - kind: car\n    motion: {type: random_walk, speed_m_s: 40}\n"
    )
    with pytest.raises(ScenarioError) as err:
        load_scenario(p)
    assert "targets[0].motion.speed_m_s" in str(err.value)
    assert "fast.yaml" in str(err.value)


def test_wind_field_error_is_named(tmp_path: Path) -> None:
    p = tmp_path / "wind.yaml"
    p.write_text(
        "name: x\nwind: {gust_tau_s: 0}\ntargets:\n  - kind: person\n"
        "    motion: {type: waypoints, points_ne_m: [[0, 0], [1, 0]]}\n"
    )
    with pytest.raises(ScenarioError, match=r"wind\.gust_tau_s"):
        load_scenario(p)


def test_missing_file_and_bad_yaml_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match=r"nope\.yaml"):
        load_scenario(tmp_path / "nope.yaml")
    p = tmp_path / "broken.yaml"
    p.write_text("name: [unclosed\n")
    with pytest.raises(ScenarioError, match=r"broken\.yaml"):
        load_scenario(p)
    p.write_text("- just\n- a list\n")
    with pytest.raises(ScenarioError, match="mapping"):
        load_scenario(p)


def test_look_like_must_name_an_existing_target() -> None:
    d = {
        "kind": "person",
        "look_like": 3,
        "motion": {"type": "waypoints", "points_ne_m": [[0, 0], [1, 0]]},
    }
    with pytest.raises(ScenarioError, match="look_like"):
        scenario_from_dict(_minimal(distractors=[d]))


def test_resolve_by_name() -> None:
    assert resolve_scenario_path("walking_person") == SCENARIO_DIR / "walking_person.yaml"
    with pytest.raises(ScenarioError):
        resolve_scenario_path("no_such_scenario")


def _world(motion: dict, duration_s: float = 60.0, seed: int = 1) -> World:
    return World(
        scenario_from_dict(
            _minimal(
                seed=seed, duration_s=duration_s, targets=[{"kind": "person", "motion": motion}]
            )
        )
    )


def test_target_state_is_pure_in_any_call_order() -> None:
    motion = {"type": "random_walk", "speed_m_s": 2.0, "turn_every_s": 2.0}
    a, b = _world(motion), _world(motion)
    times = [13.37, 0.0, 42.1, 5.0, 13.37]
    forward = [a.target_state(t).position_ned_m for t in times]
    backward = [b.target_state(t).position_ned_m for t in reversed(times)][::-1]
    np.testing.assert_array_equal(np.array(forward), np.array(backward))
    np.testing.assert_array_equal(forward[0], forward[-1])
    c = _world(motion, seed=2)
    assert not np.allclose(c.target_state(30.0).position_ned_m, a.target_state(30.0).position_ned_m)


def test_waypoints_walk_at_the_configured_speed_and_turn() -> None:
    w = _world({"type": "waypoints", "points_ne_m": [[0, 0], [20, 0], [20, 20]], "speed_m_s": 2.0})
    s = w.target_state(3.0)
    assert s.speed_m_s == pytest.approx(2.0, rel=1e-3)
    assert s.position_ned_m[0] == pytest.approx(6.0, abs=1e-6)
    assert s.heading_rad == pytest.approx(0.0, abs=1e-6)
    late = w.target_state(17.0)
    assert late.heading_rad == pytest.approx(math.pi / 2, abs=1e-3)
    end = w.target_state(59.0)
    np.testing.assert_allclose(end.position_ned_m, [20.0, 20.0, 0.0], atol=1e-6)
    assert end.speed_m_s == 0.0


def test_stop_and_go_stops_and_goes() -> None:
    w = _world(
        {
            "type": "stop_and_go",
            "points_ne_m": [[0, 0], [500, 0]],
            "speed_m_s": 5.0,
            "go_s": 4.0,
            "stop_s": 3.0,
            "jitter": 0.2,
            "accel_m_s2": 10.0,
        }
    )
    speeds = np.array([w.target_state(t).speed_m_s for t in np.arange(0, 40, 0.1)])
    assert speeds.max() == pytest.approx(5.0, rel=1e-2)
    assert (speeds < 0.01).mean() > 0.2
    assert (speeds > 4.9).mean() > 0.3


def test_random_walk_turns_and_stays_near_home() -> None:
    w = _world(
        {"type": "random_walk", "speed_m_s": 3.0, "turn_every_s": 3.0, "bounds_radius_m": 30.0},
        duration_s=200.0,
    )
    headings = np.unwrap([w.target_state(t).heading_rad for t in np.arange(0, 200, 0.5)])
    assert np.ptp(headings) > math.pi / 2
    radii = [np.hypot(*w.target_state(t).position_ned_m[:2]) for t in np.arange(0, 200, 1.0)]
    assert max(radii) < 30.0 + 3.0 * 12  # steers home within a few turns
    assert all(0.0 <= w.target_state(t).speed_m_s <= 15.0 for t in np.arange(0, 200, 1.0))


def test_scenario_is_hashable_and_reproducible() -> None:
    a = scenario_from_dict(_minimal(seed=5))
    b = Scenario.model_validate(a.model_dump())
    assert a == b


def test_a_scenario_extends_another_key_by_key(tmp_path: Path) -> None:
    base = tmp_path / "base.yaml"
    base.write_text(yaml.safe_dump(_minimal(camera={"pitch_down_deg": 35, "fps": 25})))
    child = tmp_path / "child.yaml"
    child.write_text(
        "extends: base.yaml\nname: child\ncamera: {pitch_down_deg: 30}\ngimbal: {}\n"
        "operator: {changes: [{after_engage_s: 5, set: {follow_distance_m: 20}}]}\n"
    )
    s = load_scenario(child)
    assert s.name == "child" and s.camera.pitch_down_deg == 30 and s.camera.fps == 25
    assert s.gimbal is not None and s.gimbal.pitch_min_deg == -90.0
    assert s.operator.changes[0].set == {"follow_distance_m": 20.0}
    assert load_scenario(base).gimbal is None and load_scenario(base).operator.changes == ()


def test_a_bad_extends_names_the_file(tmp_path: Path) -> None:
    loop = tmp_path / "loop.yaml"
    loop.write_text("extends: loop.yaml\nname: loop\n")
    with pytest.raises(ScenarioError, match="extends this file again"):
        load_scenario(loop)
    missing = tmp_path / "missing.yaml"
    missing.write_text("extends: nowhere.yaml\nname: missing\n")
    with pytest.raises(ScenarioError, match=r"missing\.yaml: extends: cannot read"):
        load_scenario(missing)
