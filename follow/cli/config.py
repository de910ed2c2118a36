"""``follow config``: validate a config (with overrides) and print it fully resolved."""

from __future__ import annotations

import argparse
from typing import Any


def register(subparsers: Any) -> None:
    """Add the ``config`` subcommand."""
    from follow.config import add_config_arguments

    p = subparsers.add_parser(
        "config",
        help="validate a config and print it with every default and path resolved",
        description="Validate a config file with --set overrides; exit 2 on an error.",
    )
    add_config_arguments(p)
    p.add_argument("--json", action="store_true", help="print JSON instead of YAML")
    p.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    import json

    import yaml

    from follow.config import config_digest, load_config_or_exit

    config = load_config_or_exit(args.config, args.overrides)
    data = config.model_dump(mode="json")
    if args.json:
        print(json.dumps(data, indent=2))
    else:
        print(f"# digest {config_digest(config)}")
        print(yaml.safe_dump(data, sort_keys=False), end="")
    return 0
