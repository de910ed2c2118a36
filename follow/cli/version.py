"""``follow version``: print the package version."""

from __future__ import annotations

import argparse
from typing import Any


def register(subparsers: Any) -> None:
    """Add the ``version`` subcommand."""
    p = subparsers.add_parser("version", help="print the siamfollow version")
    p.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    from follow import __version__

    print(f"siamfollow {__version__}")
    return 0
