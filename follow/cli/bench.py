"""``follow bench tracker``: the tracker speed benchmark (same as bench/tracker_speed.py).

The options are defined here, free of torch, so that building the ``follow`` parser stays
fast; torch is imported only when the benchmark runs.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from follow.app.openmp_env import apply_openmp_defaults

DEFAULT_DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
DEFAULT_NANOTRACK = DEFAULT_DATA.parent / "models" / "nanotrack" / "v2"


def add_tracker_bench_options(parser: argparse.ArgumentParser) -> None:
    """Options of the tracker speed benchmark."""
    parser.add_argument("--threads", type=int, default=2, help="CPU threads (default 2)")
    parser.add_argument("--rounds", type=int, default=20, help="timed rounds (default 20)")
    parser.add_argument("--warmup", type=int, default=2, help="untimed rounds (default 2)")
    parser.add_argument(
        "--burst",
        type=int,
        default=4,
        help="consecutive updates of a mode per round, the first untimed (default 4; "
        "1: every update timed, each right after the other modes')",
    )
    parser.add_argument(
        "--fast",
        default="auto",
        choices=("bf16", "fp16", "auto"),
        help="reduced-precision mode to compare with fp32 (default auto)",
    )
    parser.add_argument(
        "--weights",
        help="checkpoint (default: the shipped checkpoint; 'random' for untrained AlexNet "
        "weights with valid anchors)",
    )
    parser.add_argument(
        "--nanotrack-dir",
        type=Path,
        default=DEFAULT_NANOTRACK if DEFAULT_NANOTRACK.is_dir() else None,
        help="NanoTrack v2 ONNX pair for OpenCV's TrackerNano, timed beside ours (default "
        "../shared/models/nanotrack/v2 where it exists)",
    )
    parser.add_argument("--no-onnx", action="store_true", help="skip the ONNX Runtime mode")
    parser.add_argument("--no-official", action="store_true", help="skip the official modes")
    parser.add_argument("--no-cuda", action="store_true", help="skip the CUDA line")
    parser.add_argument(
        "--agreement",
        action="store_true",
        help="also measure bf16-vs-fp32 and ONNX-Runtime-vs-fp32 step-wise IoU on every "
        "frame of DATA/sot",
    )
    parser.add_argument(
        "--data",
        type=Path,
        default=DEFAULT_DATA,
        help="folder holding sot/ for --agreement (default ../shared/data)",
    )


def register(subparsers: Any) -> None:
    """Add the ``bench`` subcommand with its ``tracker`` benchmark."""
    p = subparsers.add_parser("bench", help="run a benchmark and print its JSON line")
    benches = p.add_subparsers(dest="bench", metavar="BENCH", required=True)
    tracker_parser = benches.add_parser(
        "tracker", help="SiamAPN tracker speed beside the official procedure and NanoTrack v2"
    )
    add_tracker_bench_options(tracker_parser)
    tracker_parser.set_defaults(handler=run_tracker_bench)


def run_tracker_bench(args: argparse.Namespace) -> int:
    """Run the tracker benchmark and print one JSON line per device.

    The OpenMP wait settings are the app's (:mod:`follow.app.openmp_env`) unless the
    environment sets them; the JSON line reports them.
    """
    apply_openmp_defaults()
    from tracker.speed_report import run

    for line in run(args):
        print(json.dumps(line), flush=True)
    return 0
