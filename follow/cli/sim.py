"""``follow sim``: the synthetic world's tools.

- ``follow sim render --scenario S --out DIR --frames N``: save a few PNG frames (seen from
  a chase camera) with the ground-truth box drawn, to look at.
- ``follow sim export-dataset --scenario S --sequences N --out DIR [--seed K]``: write a
  GOT-10k-style dataset (see ``sim/export.py``).

``--scenario`` takes a path or the name of a file in ``configs/scenarios/``. A bad
scenario exits with status 2 and a message naming the file and the field.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any


def register(subparsers: Any) -> None:
    """Add the ``sim`` command group."""
    p = subparsers.add_parser("sim", help="synthetic world: preview frames, export datasets")
    sub = p.add_subparsers(dest="sim_command", metavar="SIM_COMMAND")
    p.set_defaults(handler=lambda args: _usage(p))

    r = sub.add_parser("render", help="save PNG frames with the truth box drawn")
    r.add_argument("--scenario", required=True, help="scenario file or name")
    r.add_argument("--out", required=True, type=Path, help="output folder")
    r.add_argument("--frames", type=int, default=6, help="how many frames to save")
    r.add_argument(
        "--every-s",
        type=float,
        default=None,
        help="seconds between saved frames (default: spread over the scenario)",
    )
    r.add_argument("--start-s", type=float, default=0.0, help="time of the first frame")
    r.add_argument(
        "--altitude-m",
        type=float,
        default=None,
        help="chase-camera height (default: the scenario's takeoff altitude)",
    )
    r.set_defaults(handler=_render)

    e = sub.add_parser("export-dataset", help="write a GOT-10k-style dataset")
    e.add_argument("--scenario", required=True, help="scenario file or name")
    e.add_argument("--sequences", type=int, required=True, help="number of sequences")
    e.add_argument("--out", required=True, type=Path, help="output folder")
    e.add_argument("--seed", type=int, default=0, help="export seed (varies every sequence)")
    e.add_argument("--frames", type=int, default=150, help="frames per sequence")
    e.add_argument(
        "--randomise",
        action="store_true",
        help="heavy domain randomisation (ground, light, sensor, looks, geometry)",
    )
    e.add_argument("--jpeg-quality", type=int, default=92, help="quality of the saved frames")
    e.set_defaults(handler=_export)


def _usage(parser: argparse.ArgumentParser) -> int:
    parser.print_help(sys.stderr)
    return 2


def _load(name: str) -> Any:
    from sim.scenario import ScenarioError, load_scenario, resolve_scenario_path

    try:
        return load_scenario(resolve_scenario_path(name))
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return None


def _positive(value: int, name: str) -> bool:
    if value <= 0:
        print(f"error: --{name} must be positive, got {value}", file=sys.stderr)
        return False
    return True


def _render(args: argparse.Namespace) -> int:
    scenario = _load(args.scenario)
    if scenario is None or not _positive(args.frames, "frames"):
        return 2
    import cv2

    from sim.camera import SimCamera
    from sim.chase import ChaseCamera, ChaseConfig

    cam = SimCamera(scenario)
    alt = args.altitude_m if args.altitude_m is not None else scenario.vehicle.takeoff_alt_m
    chaser = ChaseCamera(cam.world, ChaseConfig(altitude_m=alt), seed=scenario.seed)
    every = args.every_s
    if every is None:
        every = max(1.0 / cam.fps, (scenario.duration_s - args.start_s) / args.frames)
    args.out.mkdir(parents=True, exist_ok=True)
    for i in range(args.frames):
        t = args.start_s + i * every
        pose = chaser.pose(t)
        frame = cam.render(
            pose,
            t,
            vehicle_velocity_ned_m_s=chaser.velocity_ned_m_s(t),
            yaw_rate_rad_s=chaser.yaw_rate_rad_s(t),
        )
        img = frame.image_bgr.copy()
        truth = frame.truth
        if truth.box_xywh_px is not None:
            x, y, w, h = truth.box_xywh_px
            cv2.rectangle(
                img,
                (round(x), round(y)),
                (round(x + w), round(y + h)),
                (0, 255, 255),
                1,
                cv2.LINE_AA,
            )
        label = f"t={t:.2f}s visible={truth.visible_fraction:.2f}"
        (tw, th), _ = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, 0.45, 1)
        cv2.rectangle(img, (2, 2), (10 + tw, 10 + th), (0, 0, 0), -1)
        cv2.putText(
            img, label, (6, 6 + th), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA
        )
        path = args.out / f"{scenario.name}_{i:03d}.png"
        cv2.imwrite(str(path), img)
        print(f"{path}  {label}  box={_fmt(truth.box_xywh_px)}")
    return 0


def _fmt(box: tuple[float, float, float, float] | None) -> str:
    return "none" if box is None else "({:.1f}, {:.1f}, {:.1f}, {:.1f})".format(*box)


def _export(args: argparse.Namespace) -> int:
    scenario = _load(args.scenario)
    if scenario is None:
        return 2
    if not (_positive(args.sequences, "sequences") and _positive(args.frames, "frames")):
        return 2
    from sim.export import ExportOptions, SequenceSummary, export_dataset

    def progress(i: int, n: int, s: SequenceSummary) -> None:
        print(
            f"[{i}/{n}] {s.name}: {s.frames} frames ({s.visible_frames} with the target "
            f"visible) in {s.seconds:.1f} s",
            file=sys.stderr,
            flush=True,
        )

    options = ExportOptions(
        sequences=args.sequences,
        frames=args.frames,
        seed=args.seed,
        randomise=args.randomise,
        jpeg_quality=args.jpeg_quality,
    )
    export_dataset(scenario, args.out, options, progress)
    print(f"wrote {args.sequences} sequences to {args.out}")
    return 0
