"""``follow eval DATASET --tracker siamapn|csrt|kcf|mil [...] --out DIR``: one-pass evaluation.

DATASET is a sequence folder (``img/`` + ``groundtruth.txt``, or GOT-10k style) or a
folder of them. Every tracker runs on the same sequences; the command writes per-sequence
and overall tables, the predicted boxes and success / precision plots.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path
from typing import Any

TRACKERS = ("siamapn", "nanotrack", "csrt", "kcf", "mil")


def register(subparsers: Any) -> None:
    """Add the ``eval`` subcommand."""
    p = subparsers.add_parser("eval", help="one-pass evaluation of trackers on a dataset")
    p.add_argument("dataset", type=Path, help="a sequence folder or a folder of sequences")
    p.add_argument(
        "--tracker",
        action="append",
        choices=TRACKERS,
        required=True,
        help="tracker to evaluate (repeat for several)",
    )
    p.add_argument(
        "--weights",
        default=None,
        help="SiamAPN weights for siamapn (default: the shipped weights/siamapn-mobile.pt)",
    )
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument(
        "--nanotrack-dir",
        type=Path,
        default=None,
        help="folder with NanoTrack v2's nanotrack_backbone_sim.onnx and nanotrack_head_sim.onnx "
        "(for --tracker nanotrack), e.g. ../shared/models/nanotrack/v2",
    )
    p.add_argument("--max-frames", type=int, default=None, help="evaluate only the first N frames")
    p.add_argument("--sequence", action="append", default=None, help="only these sequence names")
    p.add_argument(
        "--precision",
        choices=("fp32", "bf16", "fp16", "auto"),
        default="fp32",
        help="SiamAPN inference precision",
    )
    p.add_argument("--device", default="cpu", help="SiamAPN device (cpu, cuda)")
    p.add_argument(
        "--tracker-param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a SiamAPN inference setting (tracker.TrackerConfig field), e.g. "
        "penalty_k=0.1, window_influence=0.5, lr=0.2 (repeat for several)",
    )
    p.set_defaults(handler=_run)


def _factories(args: argparse.Namespace) -> dict[str, Any]:
    from tracker.eval.baselines import OpenCVTracker, opencv_factory

    out: dict[str, Any] = {}
    for name in dict.fromkeys(args.tracker):
        if name == "siamapn":
            from tracker import SiamAPNTracker, TrackerConfig
            from tracker.weights import load_weights

            model = load_weights(args.weights)
            cfg = TrackerConfig.for_model(
                model, precision=args.precision, **_tracker_params(args.tracker_param)
            )
            out[name] = lambda m=model, c=cfg: SiamAPNTracker(m, c, device=args.device)
        elif name == "nanotrack":
            from tracker.eval.nanotrack import NanoTrackTracker, nanotrack_paths

            if args.nanotrack_dir is None:
                raise ValueError("--tracker nanotrack needs --nanotrack-dir DIR")
            backbone, head = nanotrack_paths(args.nanotrack_dir)
            out[name] = lambda b=backbone, h=head: NanoTrackTracker(b, h)
        else:
            opencv_factory(name)  # fail now, with the fix in the message, if it is missing
            out[name] = lambda k=name: OpenCVTracker(k)
    return out


def _tracker_params(items: list[str]) -> dict[str, Any]:
    """``NAME=VALUE`` pairs as TrackerConfig overrides; unknown names are a ValueError."""
    from tracker import TrackerConfig

    numeric = {
        f.name: f.type
        for f in dataclasses.fields(TrackerConfig)
        if f.type in ("float", "int", float, int)
    }
    out: dict[str, Any] = {}
    for item in items:
        name, sep, raw = item.partition("=")
        name = name.strip()
        if not sep or name not in numeric:
            raise ValueError(
                f"--tracker-param {item!r}: expected NAME=VALUE with NAME one of "
                f"{', '.join(sorted(numeric))}"
            )
        try:
            out[name] = int(raw) if numeric[name] in ("int", int) else float(raw)
        except ValueError:
            raise ValueError(f"--tracker-param {item!r}: {raw!r} is not a number") from None
    return out


def _run(args: argparse.Namespace) -> int:
    from follow.cli._eval_report import write_calibration, write_plots, write_tables
    from tracker.errors import TrackerError
    from tracker.eval.metrics import summarise
    from tracker.eval.runner import SequenceRun, run_sequence
    from tracker.train.datasets import find_sequence_dirs, read_got10k_sequence, read_otb_sequence
    from tracker.train.errors import DatasetError

    try:
        dirs = find_sequence_dirs(args.dataset)
        if args.sequence:
            dirs = [d for d in dirs if d.name in set(args.sequence)]
        if not dirs:
            raise DatasetError(f"{args.dataset}: no sequences found")
        seqs = [
            read_otb_sequence(d) if (d / "img").is_dir() else read_got10k_sequence(d) for d in dirs
        ]
        factories = _factories(args)
    except (DatasetError, TrackerError, ValueError, OSError) as exc:
        print(f"follow eval: {exc}", file=sys.stderr)
        return 2
    runs: dict[str, list[SequenceRun]] = {name: [] for name in factories}
    for seq in seqs:
        for name, make in factories.items():
            run = run_sequence(name, make, seq, args.max_frames)
            runs[name].append(run)
            m = run.metrics
            print(
                f"{name:8s} {seq.name:28s} AUC {m.success_auc:.3f}  P@20 {m.precision_20px:.3f}"
                f"  nP {m.norm_precision:.3f}  {run.fps:7.1f} fps",
                flush=True,
            )
    overall = {name: summarise([r.metrics for r in rs]) for name, rs in runs.items()}
    args.out.mkdir(parents=True, exist_ok=True)
    rows = write_tables(args.out, runs, overall)
    write_plots(args.out, overall, args.dataset.name)
    calibration = write_calibration(args.out, runs)
    print("\noverall:")
    for r in rows:
        print(
            f"  {r['tracker']:8s} AUC {r['success_auc']}  P@20 {r['precision_20px']}  "
            f"nP {r['norm_precision']}  {r['fps']} fps  ({r['sequences']} sequences)"
        )
    if "siamapn" in calibration:
        cal: Any = calibration["siamapn"]
        print(
            f"\nsiamapn score: on target (IoU >= 0.5, {cal.on_target_frames} frames) p05 "
            f"{cal.on_p05:.3f} p50 {cal.on_p50:.3f}; off target or hidden (IoU <= 0.1, "
            f"{cal.off_target_frames} frames) p50 {cal.off_p50:.3f} p95 {cal.off_p95:.3f}; "
            f"best lost threshold {cal.threshold:.3f} (balanced accuracy "
            f"{cal.balanced_accuracy:.3f})"
        )
    print(f"tables and plots in {args.out}")
    return 0
