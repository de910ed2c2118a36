"""``follow train --config configs/train/<name>.yaml [--resume]``: train SiamAPN.

Runs as one process, or as one rank of ``torchrun --nproc_per_node N -m follow train ...``.
A bad config names the file and the field and exits with status 2.
"""

from __future__ import annotations

import argparse
import logging
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)


def register(subparsers: Any) -> None:
    """Add the ``train`` subcommand."""
    p = subparsers.add_parser("train", help="train SiamAPN from a YAML config")
    p.add_argument("--config", required=True, type=Path, help="configs/train/<name>.yaml")
    p.add_argument("--resume", action="store_true", help="continue from OUT_DIR/last.pt")
    p.add_argument("--max-steps", type=int, default=None, help="stop after this many steps")
    p.add_argument(
        "--max-minutes",
        type=float,
        default=None,
        help="stop (checkpoint and export) once this much time has passed",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress line on stderr")
    p.set_defaults(handler=_run)


def load_train_config(path: Path) -> Any:
    """Read and validate a training YAML; raises ``TrainConfigError`` naming file and field."""
    import yaml

    from tracker.train.config import config_from_mapping
    from tracker.train.errors import TrainConfigError

    try:
        data = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise TrainConfigError(f"{path}: cannot read ({exc.strerror})") from exc
    except yaml.YAMLError as exc:
        raise TrainConfigError(f"{path}: not valid YAML ({exc})") from exc
    return config_from_mapping(data, str(path))


def _git_commit() -> str | None:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5, check=True
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


def _hardware() -> str:
    import torch

    if torch.cuda.is_available():
        return f"{torch.cuda.device_count()} x {torch.cuda.get_device_name(0)}"
    return f"{platform.processor() or platform.machine()}, {torch.get_num_threads()} threads"


def _leave_process_group() -> None:
    import torch.distributed as dist

    if dist.is_available() and dist.is_initialized():
        dist.destroy_process_group()


def _run(args: argparse.Namespace) -> int:
    from tracker.train.errors import DatasetError, TrainConfigError, TrainError
    from tracker.train.runtime import init_distributed
    from tracker.train.trainer import Trainer

    try:
        config = load_train_config(args.config)
    except TrainConfigError as exc:
        print(f"follow train: {exc}", file=sys.stderr)
        return 2
    started = time.time()
    try:
        ctx = init_distributed(config.device)
        trainer = Trainer(config, Path.cwd(), dist=ctx, show_progress=not args.no_progress)
        if args.resume:
            state = trainer.out_dir / "last.pt"
            if not state.is_file():
                print(f"follow train: --resume but {state} does not exist", file=sys.stderr)
                return 2
            trainer.load_state(state)
            log.info("resumed from %s at step %d (epoch %d)", state, trainer.step, trainer.epoch)
        max_s = None if args.max_minutes is None else 60.0 * args.max_minutes
        trainer.fit(max_steps=args.max_steps, max_seconds=max_s)
        trainer.save_state()
    except (DatasetError, TrainError, RuntimeError) as exc:
        print(f"follow train: {exc}", file=sys.stderr)
        return 1
    finally:
        _leave_process_group()
    if ctx.is_main:
        weights = trainer.out_dir / "siamapn.pt"
        trainer.export_weights(
            weights,
            {
                "config_file": str(args.config),
                "git_commit": _git_commit(),
                "hardware": _hardware(),
                "torch": str(__import__("torch").__version__),
                "wall_s_this_session": round(time.time() - started, 1),
                "finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            },
        )
        print(f"weights: {weights} (step {trainer.step} of {trainer.total_steps})")
    return 0
