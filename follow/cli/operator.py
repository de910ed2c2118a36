"""``follow select|engage|disengage|hold|cancel|status``: the operator's commands over MQTT.

Each command publishes to ``<prefix>/<vehicle_id>/cmd/<name>`` with a fresh
``request_id``, waits for the matching reply and prints it as JSON. Exit status:
0 accepted, 1 rejected, 3 no reply in time or broker unreachable, 2 bad arguments
or config. ``status`` prints the retained availability and state (0 if a state was
found, else 3). The broker and vehicle come from the config's ``mqtt`` section and
``vehicle_id``; flags override them.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

__all__ = ["parse_numbers", "register"]

EXIT_ACCEPTED, EXIT_REJECTED, EXIT_USAGE, EXIT_NO_REPLY = 0, 1, 2, 3


def parse_numbers(text: str, count: int) -> list[float]:
    """``"x,y,w,h"`` to ``count`` finite floats (an ``argparse`` type)."""
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != count:
        raise argparse.ArgumentTypeError(f"expected {count} comma-separated numbers, got {text!r}")
    try:
        values = [float(p) for p in parts]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"not a number in {text!r}") from exc
    if not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"numbers must be finite: {text!r}")
    return values


def _numbers(count: int) -> Any:
    return lambda text: parse_numbers(text, count)


def _add_connection_arguments(parser: argparse.ArgumentParser) -> None:
    from follow.config import add_config_arguments

    add_config_arguments(parser)
    g = parser.add_argument_group("broker (overrides the config)")
    g.add_argument("--host", help="broker host")
    g.add_argument("--port", type=int, help="broker port")
    g.add_argument("--prefix", help="topic prefix")
    g.add_argument("--vehicle-id", help="vehicle id in the topics")
    g.add_argument("--username", help="broker user name")
    g.add_argument("--password", help="broker password")
    g.add_argument("--tls-ca", metavar="FILE", help="CA certificate (turns TLS on)")
    g.add_argument("--tls-cert", metavar="FILE", help="client certificate")
    g.add_argument("--tls-key", metavar="FILE", help="client private key")
    g.add_argument(
        "--key-file",
        metavar="FILE",
        help="sign commands with this HMAC key (the vehicle's mqtt.command_key_file)",
    )
    g.add_argument(
        "--timeout", type=float, default=5.0, metavar="S", help="wait this long (default 5 s)"
    )


def register(subparsers: Any) -> None:
    """Add the operator subcommands: select, engage, disengage, hold, cancel, status."""
    p = subparsers.add_parser("select", help="select the target by a box or a point")
    target = p.add_mutually_exclusive_group(required=True)
    target.add_argument("--box", type=_numbers(4), metavar="X,Y,W,H", help="box in pixels")
    target.add_argument(
        "--norm-box", type=_numbers(4), metavar="X,Y,W,H", help="box as 0..1 of the image"
    )
    target.add_argument("--point", type=_numbers(2), metavar="X,Y", help="point in pixels")
    target.add_argument(
        "--norm-point", type=_numbers(2), metavar="X,Y", help="point as 0..1 of the image"
    )
    p.add_argument(
        "--frame-ts", type=float, metavar="TS", help="frame_ts of the preview the box is from"
    )
    _add_connection_arguments(p)
    p.set_defaults(handler=_run_command, operator_command="select")
    for name, text in (
        ("engage", "start following the selected target"),
        ("disengage", "stop following (hold), keep the target"),
        ("hold", "stop following and hold the vehicle (state HOLD); engage to go on"),
        ("cancel", "drop the target"),
    ):
        q = subparsers.add_parser(name, help=text)
        _add_connection_arguments(q)
        q.set_defaults(handler=_run_command, operator_command=name)
    s = subparsers.add_parser("status", help="print the vehicle's retained availability and state")
    _add_connection_arguments(s)
    s.set_defaults(handler=_run_status)


def _settings(args: argparse.Namespace) -> Any:
    from dataclasses import replace

    from follow.config import load_config_or_exit
    from follow.mqtt import MqttLinkError, MqttSettings

    config = load_config_or_exit(args.config, args.overrides)
    try:
        settings = MqttSettings.from_config(config.mqtt, config.vehicle_id)
    except (MqttLinkError, ValueError) as exc:  # password_env unset, bad values
        print(f"follow: {exc}", file=sys.stderr)
        raise SystemExit(EXIT_USAGE) from exc
    changes = {
        key: value
        for key, value in (
            ("host", args.host),
            ("port", args.port),
            ("prefix", args.prefix),
            ("vehicle_id", args.vehicle_id),
            ("username", args.username),
            ("password", args.password),
            ("tls_ca", args.tls_ca),
            ("tls_cert", args.tls_cert),
            ("tls_key", args.tls_key),
        )
        if value is not None
    }
    if getattr(args, "key_file", None) is not None:
        from follow.mqtt.signing import KeyFileError, read_key_file

        try:
            changes["command_key"] = read_key_file(args.key_file)
        except KeyFileError as exc:
            print(f"follow: --key-file: {exc}", file=sys.stderr)
            raise SystemExit(EXIT_USAGE) from exc
    try:
        return replace(settings, **changes)
    except ValueError as exc:
        print(f"follow: {exc}", file=sys.stderr)
        raise SystemExit(EXIT_USAGE) from exc


def _fields(args: argparse.Namespace) -> dict[str, Any]:
    if args.operator_command != "select":
        return {}
    fields: dict[str, Any] = {}
    for flag, key in (
        ("box", "box_px"),
        ("norm_box", "box_norm"),
        ("point", "point_px"),
        ("norm_point", "point_norm"),
    ):
        if getattr(args, flag) is not None:
            fields[key] = getattr(args, flag)
    if args.frame_ts is not None:
        fields["frame_ts"] = args.frame_ts
    return fields


def _run_command(args: argparse.Namespace) -> int:
    import asyncio

    from follow.mqtt import MqttLinkError
    from follow.mqtt.operator_client import send_command

    settings = _settings(args)
    try:
        reply = asyncio.run(
            send_command(settings, args.operator_command, _fields(args), args.timeout)
        )
    except MqttLinkError as exc:
        print(f"follow: {exc}", file=sys.stderr)
        return EXIT_NO_REPLY
    if reply is None:
        print(
            f"follow: no reply from {settings.prefix}/{settings.vehicle_id} "
            f"within {args.timeout:g} s",
            file=sys.stderr,
        )
        return EXIT_NO_REPLY
    print(json.dumps(reply, sort_keys=True))
    return EXIT_ACCEPTED if reply.get("status") == "accepted" else EXIT_REJECTED


def _run_status(args: argparse.Namespace) -> int:
    import asyncio

    from follow.mqtt import MqttLinkError
    from follow.mqtt.operator_client import read_status

    settings = _settings(args)
    try:
        status = asyncio.run(read_status(settings, args.timeout))
    except MqttLinkError as exc:
        print(f"follow: {exc}", file=sys.stderr)
        return EXIT_NO_REPLY
    print(json.dumps(status, sort_keys=True))
    return EXIT_ACCEPTED if status["state"] is not None else EXIT_NO_REPLY
