"""``follow log-info FILE...``: what a .tlog or .ulg holds (counts, span, modes, damage)."""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from typing import Any


def register(subparsers: Any) -> None:
    """Add the ``log-info`` subcommand."""
    p = subparsers.add_parser(
        "log-info", help="summarise MAVLink .tlog or PX4 .ulg flight logs (damage included)"
    )
    p.add_argument("paths", nargs="+", metavar="FILE", help=".tlog, .ulg or .ulog file")
    p.add_argument("--top", type=int, default=10, help="how many message types to list")
    p.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    from follow.logs import LogError, read_flight_log
    from follow.logs.summary import summarize

    status = 0
    for path in args.paths:
        try:
            # Parser notices go to stderr so that stdout stays valid JSON.
            with contextlib.redirect_stdout(sys.stderr):
                log = read_flight_log(path)
        except LogError as exc:
            print(f"follow log-info: {exc}", file=sys.stderr)
            status = 2
            continue
        print(json.dumps(summarize(log, args.top), indent=2, allow_nan=False))
    return status
