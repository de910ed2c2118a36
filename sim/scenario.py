"""Scenario files: the typed, validated description of one synthetic world.

A scenario is YAML with the top-level keys ``name``, ``seed``, ``duration_s``, ``camera``,
``world``, ``lighting``, ``targets`` (``targets[0]`` is the one to follow), ``occluders``,
``distractors``, ``wind``, ``vehicle``, and optionally ``gimbal`` (the vehicle carries a
camera gimbal) and ``operator`` (what the demo operator changes in flight). A file may
start from another (``extends: walking_person.yaml``, relative to it): its mappings are
merged key by key into the other's, anything else replaces. Every model is frozen and
rejects unknown keys. ``load_scenario`` turns every problem into a
:class:`ScenarioError` that names the file and the field.

Coordinates are local NED metres with the origin at home; ``*_ne_m`` pairs are
``(north, east)``. Heights are metres above the ``down = 0`` ground plane.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from follow.core import CameraIntrinsics, CameraModel, CameraMount, data_root

__all__ = [
    "SCENARIO_DIR",
    "CameraConfig",
    "DistractorConfig",
    "GimbalSpec",
    "LightingConfig",
    "Motion",
    "OccluderConfig",
    "OperatorChange",
    "OperatorScript",
    "RandomWalkMotion",
    "RoadConfig",
    "Scenario",
    "ScenarioError",
    "StopAndGoMotion",
    "TargetConfig",
    "VehicleConfig",
    "WaterConfig",
    "WaypointMotion",
    "WindConfig",
    "WorldConfig",
    "load_scenario",
    "resolve_scenario_path",
]

SCENARIO_DIR = data_root() / "configs" / "scenarios"
"""Where the shipped scenario files live."""

MAX_TARGET_SPEED_M_S = 15.0
NE = tuple[float, float]


class ScenarioError(ValueError):
    """A scenario file could not be read or is invalid; the message names file and field."""


class _Model(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class CameraConfig(_Model):
    """The simulated camera: pinhole geometry, frame rate and sensor effects."""

    width_px: int = Field(default=640, ge=16, le=4096, description="image width, pixels")
    height_px: int = Field(default=480, ge=16, le=4096, description="image height, pixels")
    hfov_deg: float = Field(default=80.0, ge=5.0, le=150.0, description="horizontal field of view")
    pitch_down_deg: float = Field(
        default=30.0, ge=-30.0, le=90.0, description="mount pitch below level"
    )
    fps: float = Field(default=30.0, gt=0.0, le=240.0, description="frame rate, Hz")
    stabilised: bool = Field(default=True, description="gimbal keeps only the vehicle's yaw")
    noise_std: float = Field(
        default=2.0, ge=0.0, le=40.0, description="read noise, 8-bit grey levels"
    )
    exposure_s: float = Field(
        default=0.01, ge=0.0, le=0.1, description="shutter time (motion blur)"
    )
    jpeg_quality: int | None = Field(
        default=None, ge=5, le=100, description="JPEG round trip at this quality; null: none"
    )
    vignetting: float = Field(default=0.25, ge=0.0, le=0.9, description="corner darkening, 0..0.9")
    auto_exposure_tau_s: float = Field(
        default=0.8, ge=0.0, le=10.0, description="time constant of the auto-exposure; 0: ideal"
    )
    exposure_jumps_per_min: float = Field(
        default=0.0, ge=0.0, le=60.0, description="sudden exposure steps (re-metering), per minute"
    )

    def intrinsics(self) -> CameraIntrinsics:
        """The pinhole intrinsics of this camera."""
        return CameraIntrinsics(
            width_px=self.width_px, height_px=self.height_px, hfov_deg=self.hfov_deg
        )


class RoadConfig(_Model):
    """An asphalt road along a polyline."""

    points_ne_m: tuple[NE, ...] = Field(min_length=2, description="centre line, (north, east) m")
    width_m: float = Field(default=7.0, ge=1.0, le=40.0, description="road width, m")
    lane_markings: bool = Field(default=True, description="dashed centre line")


class WaterConfig(_Model):
    """A water surface (pond, river) as a polygon."""

    polygon_ne_m: tuple[NE, ...] = Field(min_length=3, description="outline, (north, east) m")


class WorldConfig(_Model):
    """The procedural ground: one texture map that repeats every ``size_m``."""

    size_m: float = Field(
        default=150.0, ge=10.0, le=2000.0, description="side of the ground tile, m"
    )
    texel_m: float = Field(
        default=0.075, ge=0.01, le=1.0, description="ground texture resolution, m"
    )
    centre_ne_m: NE = Field(default=(0.0, 0.0), description="centre of the ground tile, m")
    ground: Literal["mixed", "field", "grass", "asphalt", "sand", "water"] = Field(
        default="mixed",
        description="surface everywhere off roads and water; mixed: patches of each",
    )
    roads: tuple[RoadConfig, ...] = ()
    water: tuple[WaterConfig, ...] = ()
    photo_textures: bool = Field(
        default=True, description="use packaged sample photos when importable"
    )
    ground_seed: int | None = Field(
        default=None,
        ge=0,
        le=2**32 - 1,
        description="seed of the ground map; null: the scenario seed",
    )
    haze_distance_m: float = Field(default=400.0, ge=10.0, le=1e5, description="haze e-folding, m")

    @model_validator(mode="after")
    def _map_fits(self) -> WorldConfig:
        if self.size_m / self.texel_m > 8192:
            raise ValueError(
                f"size_m / texel_m = {self.size_m / self.texel_m:.0f} texels per side; at most 8192"
            )
        return self


class LightingConfig(_Model):
    """Sun and illumination changes."""

    brightness: float = Field(default=1.0, ge=0.2, le=2.0, description="mean scene gain")
    variation: float = Field(
        default=0.15, ge=0.0, le=0.8, description="slow illumination swing, 0..0.8"
    )
    variation_period_s: float = Field(
        default=20.0, gt=0.0, le=3600.0, description="period of the swing"
    )
    cloud_events_per_min: float = Field(
        default=1.0, ge=0.0, le=60.0, description="passing clouds that dim the scene, per minute"
    )
    cloud_depth: float = Field(
        default=0.35, ge=0.0, le=0.9, description="dimming of one cloud, 0..0.9"
    )
    sun_azimuth_deg: float = Field(
        default=135.0, ge=-360.0, le=360.0, description="from north, east +"
    )
    sun_elevation_deg: float = Field(default=45.0, ge=5.0, le=90.0, description="above the horizon")
    tint_bgr: tuple[float, float, float] = Field(
        default=(1.0, 1.0, 1.0), description="colour gains"
    )
    shadows: bool = Field(default=True, description="cast shadows of targets and occluders")


class WaypointMotion(_Model):
    """Walk a polyline at a constant speed; corners are rounded."""

    type: Literal["waypoints"]
    points_ne_m: tuple[NE, ...] = Field(min_length=2)
    speed_m_s: float = Field(default=1.4, ge=0.0, le=MAX_TARGET_SPEED_M_S)
    loop: bool = Field(default=False, description="start over from the first point")
    start_delay_s: float = Field(default=0.0, ge=0.0, description="stand still this long first")


class RandomWalkMotion(_Model):
    """Wander with random turns, steering back when too far from the start."""

    type: Literal["random_walk"]
    start_ne_m: NE = (0.0, 0.0)
    start_heading_deg: float = Field(default=0.0, ge=-360.0, le=360.0)
    speed_m_s: float = Field(default=1.4, ge=0.0, le=MAX_TARGET_SPEED_M_S)
    speed_jitter: float = Field(default=0.2, ge=0.0, le=1.0, description="relative speed wander")
    turn_every_s: float = Field(
        default=6.0, gt=0.0, le=600.0, description="mean time between turns"
    )
    max_turn_deg: float = Field(default=90.0, ge=0.0, le=180.0)
    turn_rate_deg_s: float = Field(default=45.0, gt=0.0, le=720.0)
    bounds_radius_m: float = Field(default=50.0, gt=0.0, description="steer home beyond this")


class StopAndGoMotion(_Model):
    """A polyline walked in bursts: move ``go_s``, stand ``stop_s``, with jitter."""

    type: Literal["stop_and_go"]
    points_ne_m: tuple[NE, ...] = Field(min_length=2)
    speed_m_s: float = Field(default=1.4, ge=0.0, le=MAX_TARGET_SPEED_M_S)
    loop: bool = False
    go_s: float = Field(default=6.0, gt=0.0)
    stop_s: float = Field(default=3.0, ge=0.0)
    jitter: float = Field(
        default=0.3, ge=0.0, le=1.0, description="relative jitter of the durations"
    )
    accel_m_s2: float = Field(default=2.0, gt=0.0, le=20.0, description="start/stop acceleration")


Motion = Annotated[WaypointMotion | RandomWalkMotion | StopAndGoMotion, Field(discriminator="type")]


class TargetConfig(_Model):
    """A moving object on the ground."""

    kind: Literal["person", "car", "cyclist", "boat"]
    motion: Motion
    size_m: tuple[float, float, float] | None = Field(
        default=None, description="length, width, height of the 3-D box, m; null: typical for kind"
    )
    colour_bgr: tuple[int, int, int] | None = Field(
        default=None, description="main colour; null: drawn from the seed"
    )

    @model_validator(mode="after")
    def _positive_size(self) -> TargetConfig:
        if self.size_m is not None and not all(0.05 <= s <= 30.0 for s in self.size_m):
            raise ValueError("size_m entries must be in [0.05, 30] m")
        if self.colour_bgr is not None and not all(0 <= c <= 255 for c in self.colour_bgr):
            raise ValueError("colour_bgr entries must be in [0, 255]")
        return self


class DistractorConfig(TargetConfig):
    """Another object, by default looking like ``targets[look_like]``."""

    look_like: int | None = Field(default=0, ge=0, description="copy this target's look; null: own")
    look_variation: float = Field(default=0.08, ge=0.0, le=1.0, description="colour jitter, 0..1")


class OccluderConfig(_Model):
    """Something that hides targets: a tree crown, a roof, a bridge deck or a building."""

    kind: Literal["tree", "roof", "bridge", "building"]
    centre_ne_m: NE
    size_m: tuple[float, float] = Field(
        default=(6.0, 6.0),
        description="length along yaw, width; a tree's crown diameter is size_m[0]",
    )
    height_m: float = Field(default=6.0, gt=0.0, le=200.0, description="top above the ground, m")
    yaw_deg: float = Field(default=0.0, ge=-360.0, le=360.0)

    @model_validator(mode="after")
    def _positive_size(self) -> OccluderConfig:
        if not all(0.1 <= s <= 500.0 for s in self.size_m):
            raise ValueError("size_m entries must be in [0.1, 500] m")
        return self


class WindConfig(_Model):
    """Wind acting on the vehicle: a mean plus first-order (Gauss-Markov) gusts."""

    mean_north_m_s: float = Field(default=0.0, ge=-30.0, le=30.0)
    mean_east_m_s: float = Field(default=0.0, ge=-30.0, le=30.0)
    gust_std_m_s: float = Field(default=0.0, ge=0.0, le=15.0)
    gust_tau_s: float = Field(default=2.0, gt=0.0, le=120.0)


class VehicleConfig(_Model):
    """Where the vehicle starts and how high it takes off."""

    start_north_m: float = 0.0
    start_east_m: float = 0.0
    start_yaw_deg: float = Field(default=0.0, ge=-360.0, le=360.0)
    takeoff_alt_m: float = Field(default=10.0, gt=0.0, le=500.0)


class GimbalSpec(_Model):
    """A stabilised pitch-yaw camera gimbal on the vehicle, managed by its autopilot
    (Gimbal Protocol v2). It starts at the camera's ``pitch_down_deg``, looking ahead."""

    pitch_min_deg: float = Field(default=-90.0, ge=-180.0, le=0.0, description="lowest pitch")
    pitch_max_deg: float = Field(default=30.0, ge=0.0, le=180.0, description="highest pitch")
    yaw_limit_deg: float = Field(
        default=160.0, ge=0.0, le=180.0, description="yaw travel either side of the heading"
    )
    slew_rate_deg_s: float = Field(default=90.0, gt=0.0, le=1000.0, description="top speed")
    lag_time_constant_s: float = Field(
        default=0.08, ge=0.0, le=2.0, description="first-order lag toward the target"
    )
    attitude_rate_hz: float = Field(
        default=20.0, gt=0.0, le=200.0, description="GIMBAL_DEVICE_ATTITUDE_STATUS rate"
    )


class OperatorChange(_Model):
    """Parameters the demo operator sets, this long after it engaged."""

    after_engage_s: float = Field(ge=0.0, le=3600.0)
    set: dict[str, float] = Field(min_length=1, description="controller parameters by name")


class OperatorScript(_Model):
    """What the demo operator does in flight (in the order of ``after_engage_s``)."""

    changes: tuple[OperatorChange, ...] = ()


class Scenario(_Model):
    """One synthetic world: seed, camera, ground, lighting, objects, wind and start pose."""

    name: str = Field(min_length=1)
    seed: int = Field(default=0, ge=0, le=2**32 - 1)
    duration_s: float = Field(default=60.0, gt=0.0, le=3600.0)
    camera: CameraConfig = CameraConfig()
    world: WorldConfig = WorldConfig()
    lighting: LightingConfig = LightingConfig()
    targets: tuple[TargetConfig, ...] = Field(min_length=1)
    occluders: tuple[OccluderConfig, ...] = ()
    distractors: tuple[DistractorConfig, ...] = ()
    wind: WindConfig = WindConfig()
    vehicle: VehicleConfig = VehicleConfig()
    gimbal: GimbalSpec | None = None
    operator: OperatorScript = OperatorScript()

    @model_validator(mode="after")
    def _look_like_exists(self) -> Scenario:
        for i, d in enumerate(self.distractors):
            if d.look_like is not None and d.look_like >= len(self.targets):
                raise ValueError(
                    f"distractors[{i}].look_like = {d.look_like} but there are "
                    f"{len(self.targets)} targets"
                )
        return self

    def camera_model(self) -> CameraModel:
        """The pinhole camera model of this scenario's camera."""
        mount = CameraMount(
            pitch_down_deg=self.camera.pitch_down_deg, stabilised=self.camera.stabilised
        )
        return CameraModel(intrinsics=self.camera.intrinsics(), mount=mount)


def _format_loc(loc: tuple[int | str, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + part
    return out or "<top level>"


def scenario_from_dict(data: object, source: str = "<dict>") -> Scenario:
    """Validate a mapping into a :class:`Scenario`; errors name ``source`` and the field."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: the top level must be a mapping, got {type(data).__name__}")
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        lines = []
        for err in exc.errors():
            loc = tuple(p for p in err["loc"] if not (isinstance(p, str) and p in _UNION_TAGS))
            lines.append(f"{source}: {_format_loc(loc)}: {err['msg']}")
        raise ScenarioError("\n".join(lines)) from exc


_UNION_TAGS = {"waypoints", "random_walk", "stop_and_go"}


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario YAML file.

    Raises :class:`ScenarioError` naming the file (and the field, for invalid content).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot read scenario: {exc.strerror or exc}") from exc
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{p}: not valid YAML: {exc}") from exc
    return scenario_from_dict(_extended(data, p, ()), source=str(p))


def _extended(data: object, path: Path, chain: tuple[Path, ...]) -> object:
    """``data`` merged into the scenario it ``extends`` (recursively), else as it is."""
    if not isinstance(data, dict) or "extends" not in data:
        return data
    base_name = data["extends"]
    if not isinstance(base_name, str) or not base_name:
        raise ScenarioError(f"{path}: extends: expected a file name, got {base_name!r}")
    base_path = (path.parent / base_name).resolve()
    if base_path in chain or base_path == path.resolve():
        raise ScenarioError(f"{path}: extends: {base_name} extends this file again")
    try:
        base = yaml.safe_load(base_path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ScenarioError(
            f"{path}: extends: cannot read {base_path}: {exc.strerror or exc}"
        ) from exc
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{path}: extends: {base_path} is not valid YAML: {exc}") from exc
    base = _extended(base, base_path, (*chain, path.resolve()))
    if not isinstance(base, dict):
        raise ScenarioError(f"{path}: extends: {base_path} is not a mapping")
    own = {k: v for k, v in data.items() if k != "extends"}
    return _merged(base, own)


def _merged(base: dict[str, object], own: dict[str, object]) -> dict[str, object]:
    out = dict(base)
    for key, value in own.items():
        below = out.get(key)
        out[key] = (
            _merged(below, value) if isinstance(below, dict) and isinstance(value, dict) else value
        )
    return out


def resolve_scenario_path(name_or_path: str | Path) -> Path:
    """A scenario file path: an existing path as given, else ``configs/scenarios/<name>.yaml``."""
    p = Path(name_or_path)
    if p.exists():
        return p
    shipped = SCENARIO_DIR / (p.name if p.suffix == ".yaml" else f"{p.name}.yaml")
    if shipped.exists():
        return shipped
    raise ScenarioError(f"{p}: no such scenario file (nor {shipped.name} in {SCENARIO_DIR.name}/)")
