"""``follow validate --config configs/train/<name>.yaml [--weights W]``: the validation split.

Runs SiamAPN on the training config's ``validation`` sequences (crop511, never trained
on; ``tracker.eval.crop_validation``) and prints one JSON line: localisation success AUC
of the shifted-crop pairs, and how the score separates on-target from off-target frames
at ``--lost-score`` and at its best threshold. For choosing an epoch and calibrating
``tracker.lost_score`` on real images; the test sequences are never used.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any


def register(subparsers: Any) -> None:
    """Add the ``validate`` subcommand."""
    p = subparsers.add_parser("validate", help="SiamAPN on a training config's validation split")
    p.add_argument("--config", required=True, type=Path, help="configs/train/<name>.yaml")
    p.add_argument("--weights", default=None, help="weights (default: the shipped checkpoint)")
    p.add_argument(
        "--lost-score",
        type=float,
        default=None,
        help="threshold judged (default: the value calibrated with the weights)",
    )
    p.add_argument("--frame-step", type=int, default=2, help="every Nth crop is a search (2)")
    p.add_argument("--precision", default="auto", choices=("fp32", "bf16", "auto"))
    p.add_argument("--no-progress", action="store_true", help="no progress line on stderr")
    p.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    from follow.cli.train import load_train_config
    from tracker import SiamAPNTracker, TrackerConfig
    from tracker.errors import TrackerError
    from tracker.eval.crop_validation import validate_crops
    from tracker.train.datasets import read_crop511
    from tracker.train.errors import DatasetError, TrainConfigError
    from tracker.weights import load_weights

    try:
        cfg = load_train_config(args.config)
        if cfg.validation is None:
            raise TrainConfigError(f"{args.config}: validation: no validation split configured")
        root = cfg.resolve(cfg.validation.path, Path.cwd())
        sequences = read_crop511(root, include=cfg.validation.sequences)
        model = load_weights(args.weights)
    except (TrainConfigError, DatasetError, TrackerError, OSError) as exc:
        print(f"follow validate: {exc}", file=sys.stderr)
        return 2
    tracker_config = TrackerConfig.for_model(model, precision=args.precision)

    def progress(done: int, total: int) -> None:
        if not args.no_progress:
            print(f"\rvalidation pairs {done}/{total}", end="", file=sys.stderr, flush=True)

    result = validate_crops(
        lambda: SiamAPNTracker(model, tracker_config),
        sequences,
        frame_step=args.frame_step,
        progress=progress,
    )
    if not args.no_progress:
        print(file=sys.stderr)
    line = {
        "weights": str(args.weights or "shipped"),
        "sequences": [s.name for s in sequences],
        **result.summary(
            tracker_config.lost_score_threshold if args.lost_score is None else args.lost_score
        ),
    }
    print(json.dumps(line))
    return 0
