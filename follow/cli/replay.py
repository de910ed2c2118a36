"""``follow replay``: replay a recorded flight, a flight from another ground station
(``--video V --tlog T``) or a tracking sequence offline (docs/replay.md)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

TRACKERS = ("recorded", "siamapn", "untrained", "mil", "kcf", "csrt")


def _box(text: str) -> tuple[float, float, float, float]:
    parts = [p for p in text.replace(" ", "").split(",") if p]
    try:
        x, y, w, h = (float(p) for p in parts)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected x,y,w,h in pixels, got {text!r}") from exc
    if w <= 0 or h <= 0:
        raise argparse.ArgumentTypeError(f"box width and height must be positive: {text!r}")
    return x, y, w, h


def register(subparsers: Any) -> None:
    """Add the ``replay`` subcommand."""
    p = subparsers.add_parser(
        "replay",
        help="replay a recorded flight, a .tlog with its video, or a tracking sequence",
        description="Re-run the pipeline offline on recorded inputs, with the recorded "
        "times, and compare with what was recorded. SOURCE is a recording folder "
        "(flight-*/) or a tracking sequence folder (img/ + groundtruth.txt); or give "
        "--video and --tlog for a flight from another ground station.",
    )
    p.add_argument("source", nargs="?", type=Path, default=None, metavar="SOURCE")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    p.add_argument(
        "--config", type=Path, default=None, metavar="FILE",
        help="config to replay with (default: the recording's config.yaml snapshot; "
        "configs/sim.yaml for --video/--tlog)",
    )  # fmt: skip
    p.add_argument(
        "--set", dest="overrides", metavar="KEY=VALUE", action="append", default=[],
        help="override one config field, e.g. --set controller.yaw.kp_per_s=2.0",
    )  # fmt: skip
    p.add_argument(
        "--tracker", choices=TRACKERS, default="recorded",
        help="recorded: reuse the recorded tracker results (recordings); siamapn (with "
        "--weights), untrained (SiamAPN with untrained weights), or an OpenCV baseline "
        "(mil; kcf/csrt need the contrib build). Sequences and --video default to mil",
    )  # fmt: skip
    p.add_argument("--weights", type=Path, default=None, metavar="W", help="SiamAPN weights")
    p.add_argument("--device", default="cpu", help="torch device for SiamAPN (default cpu)")
    p.add_argument("--video", type=Path, default=None, metavar="V", help="video of the flight")
    p.add_argument("--tlog", type=Path, default=None, metavar="T", help=".tlog of the flight")
    p.add_argument(
        "--time-offset", type=float, default=0.0, metavar="S",
        help="tlog time (s after its first record) of the video's first frame",
    )  # fmt: skip
    p.add_argument(
        "--init", type=_box, default=None, metavar="X,Y,W,H",
        help="the target's box in the video's first frame (with --video)",
    )  # fmt: skip
    p.add_argument(
        "--max-frames", type=int, default=None, metavar="N",
        help="only the first N frames (sequences and --video)",
    )  # fmt: skip
    p.add_argument("--no-video", action="store_true", help="do not write the annotated MP4")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(handler=_run)


def _headline(summary: dict[str, Any]) -> dict[str, Any]:
    keys = (
        "source_kind", "ticks", "frames", "span_s", "wall_s", "speed_x_real_time",
        "differs_from_recording", "success_auc", "precision_20px", "setpoint_diff",
        "input_damage",
    )  # fmt: skip
    out = {k: summary[k] for k in keys if k in summary}
    for name in ("safe_command_diff", "state_diff"):
        if name in summary:
            d = dict(summary[name])
            d.pop("differing", None)
            d.pop("differing_frames", None)
            out[name] = d
    return out


def _run(args: argparse.Namespace) -> int:
    from follow.config import ConfigError, exit_on_config_error
    from follow.replay import ReplayError, ReplaySettings, run_replay

    settings = ReplaySettings(
        tracker=args.tracker,
        weights=args.weights,
        device=args.device,
        write_video=not args.no_video,
        progress=not args.no_progress,
        max_frames=args.max_frames,
        time_offset_s=args.time_offset,
        init_box_xywh_px=args.init,
    )
    try:
        summary = run_replay(
            args.out, settings, source=args.source, config=args.config,
            overrides=args.overrides, video=args.video, tlog=args.tlog,
        )  # fmt: skip
    except ConfigError as exc:
        exit_on_config_error(exc)
    except ReplayError as exc:
        print(f"follow replay: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(_headline(summary), indent=1, default=str))
    print(f"outputs in {args.out}/ ({', '.join(summary.get('outputs', []))}, summary.json)")
    return 0
