"""Config loading: defaults, shipped files, overrides, paths and error messages."""

from __future__ import annotations

import types
import typing
from pathlib import Path

import pytest
from pydantic import BaseModel

from follow.config import (
    AppConfig,
    ConfigError,
    ControllerConfig,
    OpenCVSourceConfig,
    SiamAPNTrackerConfig,
    load_config,
    load_config_or_exit,
    with_value,
)
from follow.core.geometry import CameraModel

REPO_ROOT = Path(__file__).resolve().parents[2]
SHIPPED = sorted((REPO_ROOT / "configs").glob("*.yaml"))


def _write(tmp_path: Path, text: str, name: str = "c.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_shipped_configs_are_found() -> None:
    names = {p.name for p in SHIPPED}
    assert {
        "sim.yaml",
        "px4-sitl.yaml",
        "px4-sitl-video.yaml",
        "real-vehicle-example.yaml",
    } <= names


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_shipped_configs_load(path: Path) -> None:
    config = load_config(path)
    assert isinstance(config, AppConfig)


def test_default_is_the_sim_config() -> None:
    config = load_config()
    assert config.source.type == "sim"
    assert config.tracker.type == "siamapn"
    assert config.flight.url == "udpin://127.0.0.1:14540"
    assert config.flight.allow_arm and config.flight.allow_takeoff
    assert config.sim.run_vehicle


def test_sitl_and_real_vehicle_permissions() -> None:
    sitl = load_config(REPO_ROOT / "configs" / "px4-sitl.yaml")
    assert sitl.flight.url == "udpin://127.0.0.1:14540"
    assert sitl.flight.allow_takeoff and not sitl.sim.run_vehicle
    real = load_config(REPO_ROOT / "configs" / "real-vehicle-example.yaml")
    assert not real.flight.allow_arm and not real.flight.allow_takeoff
    sim = load_config(REPO_ROOT / "configs" / "sim.yaml")
    assert real.safety.max_horizontal_speed_m_s < sim.safety.max_horizontal_speed_m_s


@pytest.mark.parametrize("axis", ["forward", "vertical", "yaw"])
def test_an_axis_given_in_part_keeps_its_other_defaults(axis: str, tmp_path: Path) -> None:
    # `--set controller.forward.max_speed_m_s=6` gave the forward loop kp 0.5, ki 0, kd 0
    # and no integral band: the class's defaults, not the shipped loop's.
    default = getattr(ControllerConfig(), axis).model_dump()
    field = "max_rate_deg_s" if axis == "yaw" else "max_speed_m_s"
    via_set = getattr(load_config(None, [f"controller.{axis}.{field}=3"]).controller, axis)
    via_file = getattr(
        load_config(_write(tmp_path, f"controller:\n  {axis}:\n    {field}: 3\n")).controller,
        axis,
    )
    for given in (via_set, via_file):
        assert given.model_dump() == {**default, field: 3.0}
    explicit = load_config(None, ["controller.forward.integral_band=null"]).controller.forward
    assert explicit.integral_band is None  # a field given stays given, None included


def test_overrides_parse_yaml_scalars() -> None:
    config = load_config(
        None,
        [
            "controller.follow_distance_m=6",
            "flight.allow_arm=false",
            "flight.allow_takeoff=no",
            "mqtt.username=null",
            "vehicle_id=abc",
        ],
    )
    assert config.controller.follow_distance_m == 6.0
    assert config.flight.allow_arm is False
    assert config.mqtt.username is None
    assert config.vehicle_id == "abc"


def test_union_selected_by_type(tmp_path: Path) -> None:
    path = _write(tmp_path, "source:\n  type: sim\ntracker:\n  type: oracle\n")
    config = load_config(
        path,
        ["source.type=opencv", "source.uri=0", "tracker.type=siamapn", "tracker.weights=w.pt"],
    )
    assert isinstance(config.source, OpenCVSourceConfig)
    assert config.source.uri == 0
    assert isinstance(config.tracker, SiamAPNTrackerConfig)


def test_file_paths_resolve_against_the_file_folder(tmp_path: Path) -> None:
    path = _write(tmp_path, "sim:\n  scenario: scen/a.yaml\n")
    config = load_config(path)
    assert config.sim.scenario == tmp_path / "scen" / "a.yaml"


def test_override_paths_resolve_against_the_cwd(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    path = _write(tmp_path, "recorder:\n  out_dir: out\n")
    config = load_config(path, ["sim.scenario=s.yaml"])
    assert config.sim.scenario == work / "s.yaml"
    assert config.recorder.out_dir == tmp_path / "out"


def test_error_names_file_line_field_and_reason(tmp_path: Path) -> None:
    path = _write(tmp_path, "vehicle_id: x\ncontroller:\n  follow_distance_m: -3\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    message = str(info.value)
    assert f"{path}:3" in message
    assert "controller.follow_distance_m" in message
    assert "greater than or equal to 1" in message


def test_unknown_key_is_rejected_with_its_line(tmp_path: Path) -> None:
    path = _write(tmp_path, "safety:\n  max_horizontal_speed_m_s: 3\n  max_speeed: 4\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert f"{path}:3: safety.max_speeed: unknown key" in str(info.value)


def test_union_field_error_drops_the_tag(tmp_path: Path) -> None:
    path = _write(tmp_path, "source:\n  type: opencv\n  uri: 0\n  fps: -1\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert f"{path}:4: source.fps:" in str(info.value)


def test_bad_union_tag(tmp_path: Path) -> None:
    path = _write(tmp_path, "tracker:\n  type: csrt\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert "tracker" in str(info.value) and "csrt" in str(info.value)


def test_override_error_names_set() -> None:
    with pytest.raises(ConfigError) as info:
        load_config(None, ["controller.yaw.kp_per_s=50"])
    assert "--set: controller.yaw.kp_per_s:" in str(info.value)


@pytest.mark.parametrize("text", ["novalue", "=3", "a..b=1", "controller.follow_distance_m=[1"])
def test_malformed_override(text: str) -> None:
    with pytest.raises(ConfigError) as info:
        load_config(None, [text])
    assert "--set" in str(info.value)


def test_override_into_a_value_is_rejected() -> None:
    with pytest.raises(ConfigError, match="vehicle_id is not a section"):
        load_config(None, ["vehicle_id.x=1"])


@pytest.mark.parametrize(
    ("text", "expect"),
    [
        ("a: [1\n", "not valid YAML"),
        ("- 1\n- 2\n", "mapping"),
        ("mqtt:\n  port: 1\nmqtt:\n  port: 2\n", "duplicate key"),
    ],
)
def test_malformed_files(tmp_path: Path, text: str, expect: str) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError, match=expect):
        load_config(path)


def test_missing_file() -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        load_config("no/such/file.yaml")


def test_cross_section_rules() -> None:
    with pytest.raises(ConfigError, match="oracle tracker needs the sim source"):
        load_config(
            None,
            [
                "tracker.type=oracle",
                "source.type=folder",
                "source.path=x",
                "camera.from_scenario=false",
            ],
        )
    with pytest.raises(ConfigError, match="follow_height_m"):
        load_config(None, ["controller.follow_height_m=100"])
    with pytest.raises(ConfigError, match="lost_abort_s"):
        load_config(None, ["safety.lost_abort_s=1", "safety.lost_hold_s=3"])
    with pytest.raises(ConfigError, match="regain_observe_s: must be shorter than lost_hold_s"):
        load_config(None, ["safety.lost_hold_s=0.5"])


def test_load_config_or_exit_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        load_config_or_exit(None, ["safety.geofence_radius_m=oops"])
    assert info.value.code == 2
    assert "safety.geofence_radius_m" in capsys.readouterr().err


def test_config_is_frozen() -> None:
    config = load_config()
    with pytest.raises(Exception, match="frozen"):
        config.controller.follow_distance_m = 3.0  # type: ignore[misc]


def test_with_value_validates_bounds() -> None:
    base = ControllerConfig()
    changed = with_value(base, "yaw.kp_per_s", 2.5)
    assert changed.yaw.kp_per_s == 2.5 and base.yaw.kp_per_s != 2.5
    with pytest.raises(ConfigError, match=r"yaw\.kp_per_s"):
        with_value(base, "yaw.kp_per_s", -1)
    with pytest.raises(ConfigError, match="unknown field"):
        with_value(base, "yaw.nope", 1)
    with pytest.raises(ConfigError, match="section"):
        with_value(base, "yaw", 1)


def test_camera_section_builds_the_camera_model() -> None:
    config = load_config(REPO_ROOT / "configs" / "px4-sitl-video.yaml")
    model = config.camera.model()
    assert isinstance(model, CameraModel)
    assert model.intrinsics.width_px == 1280
    assert model.mount.pitch_down_deg == 30.0


def _models(model: type[BaseModel], seen: set[type[BaseModel]]) -> None:
    if model in seen:
        return
    seen.add(model)
    for info in model.model_fields.values():
        stack = [info.annotation]
        while stack:
            ann = stack.pop()
            if isinstance(ann, type) and issubclass(ann, BaseModel):
                _models(ann, seen)
            stack.extend(typing.get_args(ann))
            if isinstance(ann, types.UnionType):
                stack.extend(ann.__args__)


def test_every_field_is_documented_and_numbers_are_bounded() -> None:
    seen: set[type[BaseModel]] = set()
    _models(AppConfig, seen)
    assert len(seen) >= 14
    for model in seen:
        assert model.model_config.get("extra") == "forbid", model
        assert model.model_config.get("frozen") is True, model
        for name, info in model.model_fields.items():
            assert info.description, f"{model.__name__}.{name} has no description"
            args = set(typing.get_args(info.annotation)) | {info.annotation}
            mapping = typing.get_origin(info.annotation) is dict  # checked by a validator
            numeric = bool(args & {int, float}) and name not in ("version", "seed")
            numeric = numeric and not mapping
            if numeric and name != "uri":
                bounded = [m for m in info.metadata if hasattr(m, "le") or hasattr(m, "lt")]
                assert bounded, f"{model.__name__}.{name} has no upper bound"


def test_cli_config_prints_the_resolved_config(capsys: pytest.CaptureFixture[str]) -> None:
    from follow.cli import main

    assert main(["config", "--set", "controller.follow_distance_m=9", "--json"]) == 0
    out = capsys.readouterr().out
    assert '"follow_distance_m": 9.0' in out


def test_cli_config_error_exits_2_and_names_the_field(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from follow.cli import main

    path = _write(tmp_path, "flight:\n  setpoint_hz: 5\n")
    with pytest.raises(SystemExit) as info:
        main(["config", "--config", str(path)])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert f"{path}:2: flight.setpoint_hz" in err


def test_cross_field_errors_name_the_field_and_line(tmp_path: Path) -> None:
    path = _write(tmp_path, "safety:\n  min_height_m: 50\n  max_height_m: 40\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert f"{path}:3: safety.max_height_m: must be above min_height_m" in str(info.value)


def test_low_siamapn_frames_never_steer(tmp_path: Path) -> None:
    from follow.tracking.backends import lost_score_of

    path = _write(tmp_path, "tracker:\n  type: siamapn\n  weights: w.pt\n  lost_score: 0.45\n")
    config = load_config(path, ["estimator.min_score=0.2"])
    lost = lost_score_of(config.tracker)
    assert lost == pytest.approx(0.45)
    assert config.effective_estimator(lost).min_score == pytest.approx(0.45)
    stricter = load_config(path, ["estimator.min_score=0.6"])
    assert stricter.effective_estimator(lost).min_score == pytest.approx(0.6)
    assert config.effective_safety(lost).confirm_min_score == pytest.approx(0.5)  # already above
    strict_tracker = load_config(path, ["tracker.lost_score=0.8"])
    strict = lost_score_of(strict_tracker.tracker)
    assert strict_tracker.effective_safety(strict).confirm_min_score == pytest.approx(0.8)
    oracle = load_config(_write(tmp_path, "tracker:\n  type: oracle\n", "o.yaml"))
    assert lost_score_of(oracle.tracker) is None
    assert oracle.effective_estimator(None) == oracle.estimator


def test_override_of_a_section_type_drops_the_other_kinds_keys(tmp_path: Path) -> None:
    path = _write(tmp_path, "tracker:\n  type: siamapn\n  weights: w.pt\n  precision: bf16\n")
    config = load_config(path, ["tracker.type=oracle", "tracker.noise_px_std=2.5"])
    assert config.tracker.type == "oracle"
    assert config.tracker.noise_px_std == pytest.approx(2.5)
    same = load_config(path, ["tracker.type=siamapn", "tracker.lost_score=0.4"])
    assert isinstance(same.tracker, SiamAPNTrackerConfig) and same.tracker.precision == "bf16"
