"""The ``follow`` command line: one parser, one module per subcommand.

Every module in this package (other than this one) exposes ``register(subparsers)``,
which adds its sub-parser and sets the default ``handler`` (a callable that takes the
parsed namespace and returns an exit status). Modules import their heavy dependencies
inside the handler, so that ``follow --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import pkgutil
import sys
from collections.abc import Sequence

from follow.app.openmp_env import apply_openmp_defaults

__all__ = ["build_parser", "main", "subcommand_modules"]


def subcommand_modules() -> list[str]:
    """Names of the subcommand modules in this package, sorted."""
    return sorted(
        f"{__name__}.{m.name}" for m in pkgutil.iter_modules(__path__) if not m.name.startswith("_")
    )


def build_parser() -> argparse.ArgumentParser:
    """Build the top-level parser with every subcommand module registered."""
    parser = argparse.ArgumentParser(
        prog="follow",
        description="siamfollow: keep a chosen target in view and follow it.",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in subcommand_modules():
        importlib.import_module(name).register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``follow`` console script; returns the exit status."""
    apply_openmp_defaults()  # before torch loads (follow/app/openmp_env.py says why)
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    handler = getattr(args, "handler", None)
    if handler is None:
        parser.print_help(sys.stderr)
        return 2
    return int(handler(args) or 0)
