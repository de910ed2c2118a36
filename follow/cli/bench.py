"""``follow bench tracker``: the tracker speed benchmark (same as bench/tracker_speed.py)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

_DEFAULT_DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"


def register(subparsers: Any) -> None:
    """Add the ``bench`` subcommand with its ``tracker`` benchmark."""
    from tracker.speed_report import add_arguments

    p = subparsers.add_parser("bench", help="run a benchmark and print its JSON line")
    benches = p.add_subparsers(dest="bench", metavar="BENCH", required=True)
    tracker_parser = benches.add_parser("tracker", help="SiamAPN tracker speed")
    add_arguments(tracker_parser, _DEFAULT_DATA)
    tracker_parser.set_defaults(handler=_run_tracker)


def _run_tracker(args: argparse.Namespace) -> int:
    from tracker.speed_report import run

    for line in run(args):
        print(json.dumps(line), flush=True)
    return 0
