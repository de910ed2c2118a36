"""``follow run``: the main job. With no config it flies the embedded sim default."""

from __future__ import annotations

import argparse
import asyncio
import json
import logging
import sys
from pathlib import Path
from typing import Any

_log = logging.getLogger(__name__)


def register(subparsers: Any) -> None:
    """Add the ``run`` subcommand."""
    p = subparsers.add_parser(
        "run",
        help="follow a target (default: the embedded sim, configs/sim.yaml)",
        description="Run the follow-me companion. With no --config it starts the sim "
        "vehicle and the sim camera, takes off, selects the scenario's target, follows "
        "it and lands at the end.",
    )
    from follow.config import add_config_arguments

    add_config_arguments(p)
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="stop after S seconds of following time (default: until SIGINT)",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=Path("runs/latest"),
        metavar="DIR",
        help="where the MP4, the plot and summary.json go (default: runs/latest)",
    )
    p.add_argument(
        "--wait-select",
        action="store_true",
        help="wait for an operator's MQTT select instead of selecting by itself",
    )
    p.add_argument(
        "--ui-port",
        type=int,
        default=None,
        metavar="PORT",
        help="serve the operator page on this port (sets ui.enabled and ui.port; it binds "
        "ui.host, 127.0.0.1 by default)",
    )
    p.add_argument("--no-video", action="store_true", help="do not write the annotated MP4")
    p.add_argument("--no-status", action="store_true", help="no live status line")
    p.set_defaults(handler=_run)


def _user_problem(exc: BaseException) -> str | None:
    """The one-line message for an error a user can fix (no autopilot, an unhealthy one,
    a missing file or weights, a refused arm), or None for a bug (keep the traceback)."""
    from follow.flight_link import FlightLinkError
    from follow.mqtt import MqttLinkError
    from follow.operator_ui.access import OperatorUiError
    from sim.scenario import ScenarioError
    from tracker.errors import TrackerError

    if isinstance(exc, BaseExceptionGroup) and len(exc.exceptions) == 1:
        return _user_problem(exc.exceptions[0])
    user_errors = (
        FlightLinkError, MqttLinkError, OperatorUiError, ScenarioError, TrackerError,
        FileNotFoundError,
    )  # fmt: skip
    if isinstance(exc, user_errors):
        return str(exc)
    return None


def _run(args: argparse.Namespace) -> int:
    from follow.app.runtime import AppOptions, FollowApp
    from follow.config import load_config_or_exit

    overrides = list(args.overrides)
    if args.ui_port is not None:
        overrides += ["ui.enabled=true", f"ui.port={args.ui_port}"]
    config = load_config_or_exit(args.config, overrides)
    if args.wait_select and not config.mqtt.enabled:
        _log.warning("--wait-select without mqtt.enabled: nobody can select; enabling MQTT")
        config = config.model_copy(
            update={"mqtt": config.mqtt.model_copy(update={"enabled": True})}
        )
    options = AppOptions(
        out_dir=args.out,
        duration_s=args.duration,
        wait_select=args.wait_select,
        status_line=not args.no_status,
        write_video=not args.no_video,
    )
    try:
        summary = asyncio.run(FollowApp(config, options).run())
    except BaseException as exc:  # a clean line and status 2 for what a user can fix
        problem = _user_problem(exc)
        if problem is None:
            raise
        print(f"follow run: {problem}", file=sys.stderr)
        return 2
    print()
    keys = (
        "state_durations_s", "track_losses", "distance_error_rms_m",
        "steady_state_distance_error_rms_m", "distance_error_max_m", "settle_time_s",
        "max_speed_m_s", "max_distance_to_target_m", "max_distance_following_m",
        "engage_fall_back_m", "target_in_central_30pct_share", "vehicle_speed_ratio",
        "setpoint_rate_hz", "setpoint_largest_gap_ms",
        "frame_to_setpoint_latency_ms_p50", "frame_to_setpoint_latency_ms_p95", "peak_rss_mb",
    )  # fmt: skip
    print(json.dumps({k: summary.get(k) for k in keys}, indent=1, default=str))
    print(f"outputs in {args.out}/ (follow.mp4, trajectory.png, summary.json)")
    return 0 if not summary.get("faults") else 1
