"""GOT-10k-style dataset export from scenarios, with optional heavy domain randomisation.

Layout of ``out_dir``::

    list.txt                      one sequence folder name per line
    <name>_<NNNN>/
        00000001.jpg ...          the frames
        groundtruth.txt           x,y,w,h per frame (visible box, pixels; 0,0,0,0 if absent)
        absence.label             1 when the target is not visible at all, else 0
        cover.label               visible fraction in GOT-10k's 0..8 levels (8: fully visible)
        cut_by_image.label        1 when the target's box leaves the image
        visible_fraction.txt      the visible fraction, 0..1, per frame
        world_truth.csv           t_s, target NED position and velocity, camera pose
        meta_info.ini             scenario, seed, kind, resolution, fps

Each sequence gets its own seed (from the export seed and the sequence number), so its
looks, random paths, lighting events and noise differ; the ground stays the scenario's
own (built once). With ``randomise`` the ground (kind and seed), lighting, sensor, field
of view, target size and aspect, look-alike distractors and the chase geometry are drawn
per sequence as well. The camera follows
the target with :class:`sim.chase.ChaseCamera` (there is no autopilot in an export).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from sim.camera import SimCamera
from sim.chase import ChaseCamera, ChaseConfig
from sim.looks import DEFAULT_SIZE_M
from sim.scenario import Scenario, scenario_from_dict

__all__ = [
    "ExportOptions",
    "SequenceSummary",
    "cover_level",
    "export_dataset",
    "randomised_scenario",
]


@dataclass(frozen=True)
class ExportOptions:
    """How many sequences, how long, and how varied."""

    sequences: int = 1
    frames: int = 150
    seed: int = 0
    randomise: bool = False
    jpeg_quality: int = 92


@dataclass(frozen=True)
class SequenceSummary:
    """What one exported sequence holds."""

    name: str
    path: Path
    frames: int
    visible_frames: int
    seconds: float


def cover_level(visible_fraction: float) -> int:
    """GOT-10k cover level 0..8 of a visible fraction (0: hidden, 8: fully visible)."""
    if visible_fraction <= 0.0:
        return 0
    if visible_fraction >= 0.999:
        return 8
    return min(7, 1 + int(visible_fraction / 0.15))


def randomised_scenario(base: Scenario, rng: np.random.Generator) -> Scenario:
    """A heavily randomised variant of ``base`` (ground, light, sensor, target, distractors)."""
    data = base.model_dump(mode="python")
    data["seed"] = int(rng.integers(0, 2**31))
    world = data["world"]
    world.update(
        ground=str(rng.choice(["mixed", "mixed", "field", "grass", "asphalt", "sand", "water"])),
        texel_m=max(float(world["texel_m"]), world["size_m"] / 1536.0),
        ground_seed=None,
        photo_textures=bool(rng.random() < 0.7),
        haze_distance_m=float(rng.uniform(150, 1200)),
    )
    data["lighting"] = dict(
        brightness=float(rng.uniform(0.55, 1.45)),
        variation=float(rng.uniform(0.0, 0.4)),
        variation_period_s=float(rng.uniform(5, 40)),
        cloud_events_per_min=float(rng.uniform(0, 4)),
        cloud_depth=float(rng.uniform(0.1, 0.6)),
        sun_azimuth_deg=float(rng.uniform(0, 360)),
        sun_elevation_deg=float(rng.uniform(15, 80)),
        tint_bgr=tuple(float(x) for x in rng.uniform(0.85, 1.15, size=3)),
        shadows=bool(rng.random() < 0.8),
    )
    cam = data["camera"]
    cam.update(
        hfov_deg=float(rng.uniform(55, 100)),
        pitch_down_deg=float(rng.uniform(20, 60)),
        noise_std=float(rng.uniform(0, 7)),
        exposure_s=float(rng.uniform(0, 0.03)),
        jpeg_quality=None if rng.random() < 0.3 else int(rng.integers(35, 96)),
        vignetting=float(rng.uniform(0, 0.5)),
        auto_exposure_tau_s=float(rng.uniform(0.2, 2.0)),
        exposure_jumps_per_min=float(rng.uniform(0, 4)),
    )
    target = data["targets"][0]
    size = np.asarray(target["size_m"] or DEFAULT_SIZE_M[target["kind"]], float)
    scale, aspect = rng.uniform(0.8, 1.25), rng.uniform(0.85, 1.15)
    size = size * scale * np.array([aspect, aspect, 1.0 / aspect])
    target["size_m"] = tuple(float(x) for x in np.clip(size, 0.05, 30.0))
    target["colour_bgr"] = None
    distractors = list(data["distractors"])
    start = _start_ne(base)
    for _ in range(int(rng.integers(0, 3))):
        distractors.append(
            dict(
                kind=target["kind"],
                look_like=0,
                look_variation=float(rng.uniform(0.0, 0.3)),
                motion=dict(
                    type="random_walk",
                    start_ne_m=tuple(float(x) for x in start + rng.uniform(-6, 6, size=2)),
                    speed_m_s=float(rng.uniform(0.5, 3.0)),
                    turn_every_s=3.0,
                    bounds_radius_m=10.0,
                ),
            )
        )
    data["distractors"] = distractors
    return scenario_from_dict(data, source=f"randomised({base.name})")


def _start_ne(s: Scenario) -> np.ndarray:
    m = s.targets[0].motion
    if m.type == "random_walk":
        return np.asarray(m.start_ne_m, float)
    return np.asarray(m.points_ne_m[0], float)


def _sequence_seed(export_seed: int, index: int) -> np.random.Generator:
    return np.random.default_rng([export_seed, 1001, index])


def export_sequence(
    scenario: Scenario,
    seq_dir: Path,
    frames: int,
    start_s: float,
    chase: ChaseConfig,
    jpeg_quality: int = 92,
) -> SequenceSummary:
    """Render ``frames`` frames of ``scenario`` from a chase camera into ``seq_dir``."""
    t_begin = time.perf_counter()
    seq_dir.mkdir(parents=True, exist_ok=True)
    cam = SimCamera(scenario)
    chaser = ChaseCamera(cam.world, chase, seed=scenario.seed)
    boxes, absent, cover, cut, fractions, truth_rows = [], [], [], [], [], []
    w, h = cam.width_px, cam.height_px
    for i in range(frames):
        t = start_s + i / cam.fps
        pose = chaser.pose(t)
        frame = cam.render(
            pose,
            t,
            vehicle_velocity_ned_m_s=chaser.velocity_ned_m_s(t),
            yaw_rate_rad_s=chaser.yaw_rate_rad_s(t),
        )
        cv2.imwrite(
            str(seq_dir / f"{i + 1:08d}.jpg"),
            frame.image_bgr,
            [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality],
        )
        tr = frame.truth
        box = tr.box_xywh_px or (0.0, 0.0, 0.0, 0.0)
        boxes.append(",".join(f"{v:.4f}" for v in box))
        absent.append("1" if tr.box_xywh_px is None else "0")
        cover.append(str(cover_level(tr.visible_fraction)))
        full = tr.full_box_xywh_px
        leaves = (
            full is None
            or full[0] < 0
            or full[1] < 0
            or full[0] + full[2] > w
            or (full[1] + full[3] > h)
        )
        cut.append("1" if leaves else "0")
        fractions.append(f"{tr.visible_fraction:.4f}")
        p, v = tr.target_position_ned_m, tr.target_velocity_ned_m_s
        truth_rows.append(
            f"{t:.4f},{p[0]:.4f},{p[1]:.4f},{p[2]:.4f},{v[0]:.4f},{v[1]:.4f},{v[2]:.4f},"
            f"{pose.north_m:.4f},{pose.east_m:.4f},{pose.down_m:.4f},{pose.yaw_rad:.6f}"
        )
    _write_lines(seq_dir / "groundtruth.txt", boxes)
    _write_lines(seq_dir / "absence.label", absent)
    _write_lines(seq_dir / "cover.label", cover)
    _write_lines(seq_dir / "cut_by_image.label", cut)
    _write_lines(seq_dir / "visible_fraction.txt", fractions)
    _write_lines(
        seq_dir / "world_truth.csv",
        [
            "t_s,north_m,east_m,down_m,vel_north_m_s,vel_east_m_s,vel_down_m_s,"
            "cam_north_m,cam_east_m,cam_down_m,cam_yaw_rad",
            *truth_rows,
        ],
    )
    kind = scenario.targets[0].kind
    (seq_dir / "meta_info.ini").write_text(
        "[METAINFO]\n"
        f"scenario: {scenario.name}\nseed: {scenario.seed}\nobject_class: {kind}\n"
        f"resolution: ({w}, {h})\nfps: {cam.fps:g}\nstart_s: {start_s:.3f}\n"
        f"altitude_m: {chase.altitude_m:.2f}\n",
        encoding="utf-8",
    )
    return SequenceSummary(
        seq_dir.name, seq_dir, frames, absent.count("0"), time.perf_counter() - t_begin
    )


def _write_lines(path: Path, lines: list[str]) -> None:
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def export_dataset(
    scenario: Scenario,
    out_dir: str | Path,
    options: ExportOptions,
    progress: Callable[[int, int, SequenceSummary], None] | None = None,
) -> list[SequenceSummary]:
    """Export ``options.sequences`` sequences of ``scenario`` into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summaries: list[SequenceSummary] = []
    for i in range(options.sequences):
        rng = _sequence_seed(options.seed, i)
        if options.randomise:
            variant = randomised_scenario(scenario, rng)
            chase = ChaseConfig(
                altitude_m=float(rng.uniform(6, 30)),
                yaw_wobble_deg=float(rng.uniform(0, 12)),
                range_wobble=float(rng.uniform(0, 0.35)),
                wobble_period_s=float(rng.uniform(5, 15)),
            )
        else:
            # Same ground as designed (built once), new looks, paths, light and noise.
            ground_seed = scenario.world.ground_seed
            world = scenario.world.model_copy(
                update={"ground_seed": scenario.seed if ground_seed is None else ground_seed}
            )
            variant = scenario.model_copy(
                update={"seed": int(rng.integers(0, 2**31)), "world": world}
            )
            chase = ChaseConfig(
                altitude_m=scenario.vehicle.takeoff_alt_m, yaw_wobble_deg=4.0, range_wobble=0.1
            )
        seq_len_s = options.frames / variant.camera.fps
        latest = max(0.0, variant.duration_s - seq_len_s)
        start = float(rng.uniform(0.0, latest)) if latest > 0 else 0.0
        name = f"{scenario.name}_{i + 1:04d}"
        summary = export_sequence(
            variant, out / name, options.frames, start, chase, options.jpeg_quality
        )
        summaries.append(summary)
        if progress is not None:
            progress(i + 1, options.sequences, summary)
    list_path = out / "list.txt"
    existing = list_path.read_text(encoding="utf-8").split() if list_path.exists() else []
    names = sorted(set(existing) | {s.name for s in summaries})
    _write_lines(list_path, names)
    return summaries
