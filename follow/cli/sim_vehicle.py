"""``follow sim-vehicle``: the sim autopilot standalone, behaving like PX4 SITL.

It sends MAVLink to ``127.0.0.1:14540`` (the API/offboard link; MAVSDK apps connect with
``udpin://127.0.0.1:14540``) and to ``127.0.0.1:14550`` (ground station), answers
whoever talks to it, and stops cleanly on SIGTERM or SIGINT.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import signal
import sys
import threading
import time
from typing import Any

__all__ = ["register"]


def register(subparsers: Any) -> None:
    """Add the ``sim-vehicle`` subcommand."""
    p = subparsers.add_parser(
        "sim-vehicle",
        help="run the sim autopilot (stands in for PX4 or ArduCopter SITL)",
        description=__doc__,
    )
    p.add_argument(
        "--autopilot",
        choices=("px4", "ardupilot"),
        default="px4",
        help="personality: PX4 (default) or ArduCopter (its modes, parameters, GUIDED "
        "velocity targets, streams only on request)",
    )
    p.add_argument("--api-port", type=int, default=14540, help="API/offboard link port")
    p.add_argument("--gcs-port", type=int, default=14550, help="ground-station link port (0: none)")
    p.add_argument("--host", default="127.0.0.1", help="address the links send to")
    p.add_argument("--scenario", help="scenario YAML: start pose, takeoff altitude, wind, seed")
    p.add_argument(
        "--home",
        metavar="LAT,LON,ALT",
        help="latitude and longitude (deg) and altitude AMSL (m) of the local origin",
    )
    p.add_argument(
        "--speed-factor", type=float, default=1.0, help="simulated seconds per wall second"
    )
    p.add_argument("--seed", type=int, default=None, help="random seed (default: scenario's, or 0)")
    p.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="set a parameter of the personality at start (repeatable), e.g. "
        "COM_OBL_RC_ACT=5 (PX4) or GUID_TIMEOUT=2 (ArduCopter)",
    )
    p.add_argument(
        "--ideal",
        action="store_true",
        help="switch off the PX4 imperfections (under-tracking, drift)",
    )
    p.add_argument(
        "--duration-s", type=float, default=None, help="stop by itself after this many seconds"
    )
    p.add_argument(
        "--exit-with-parent",
        type=int,
        default=None,
        metavar="PID",
        help="stop --orphan-grace-s after the process PID (the parent that started this "
        "one) is gone, however it ended",
    )
    p.add_argument(
        "--orphan-grace-s",
        type=float,
        default=30.0,
        metavar="S",
        help="with --exit-with-parent: how long to fly on without the parent, as an "
        "autopilot outlives a killed companion and its failsafe acts (default 30)",
    )
    p.add_argument(
        "--setpoint-log",
        metavar="FILE",
        default=None,
        help="append every offboard setpoint received to FILE (CSV: monotonic time, frame, "
        "vx, vy, vz, yaw rate)",
    )
    p.add_argument(
        "--rc",
        action="store_true",
        help="a pilot's RC link is present: Position, Altitude and Stabilized modes are "
        "accepted (a pilot can take over in them)",
    )
    p.add_argument(
        "--gimbal",
        action="store_true",
        help="carry a stabilised pitch/yaw camera gimbal (component 154) with the autopilot "
        "as its MAVLink gimbal manager (Gimbal Protocol v2, as MAVSDK's Gimbal plugin uses); "
        "a --scenario with a gimbal section carries its gimbal without the flag",
    )
    p.add_argument(
        "--command-log",
        metavar="FILE",
        default=None,
        help="append every command received to FILE (CSV: monotonic time, link, source "
        "system, command id, param1-3, result)",
    )
    p.set_defaults(handler=_run)


def _parse_params(items: list[str]) -> dict[str, float]:
    params: dict[str, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise ValueError(f"--param {item!r}: expected NAME=VALUE")
        try:
            params[name.strip().upper()] = float(value)
        except ValueError as exc:
            raise ValueError(f"--param {item!r}: {value!r} is not a number") from exc
    return params


def _parse_home(text: str | None) -> tuple[float, float, float] | None:
    if text is None:
        return None
    parts = text.split(",")
    try:
        lat, lon, alt = (float(p) for p in parts)
    except ValueError as exc:
        raise ValueError(f"--home {text!r}: expected LAT,LON,ALT in degrees and metres") from exc
    return lat, lon, alt


def _error(message: str) -> int:
    print(f"follow sim-vehicle: error: {message}", file=sys.stderr)
    return 2


def _run(args: argparse.Namespace) -> int:
    from sim.autopilot import (
        AutopilotConfig,
        GimbalConfig,
        ParamError,
        SimVehicle,
        SimVehicleError,
    )
    from sim.autopilot.config import AutopilotConfigError
    from sim.dynamics import DynamicsConfig

    for name in ("api_port", "gcs_port"):
        port = getattr(args, name)
        if not 0 <= port <= 65535 or (name == "api_port" and port == 0):
            return _error(f"--{name.replace('_', '-')} {port} is not a valid UDP port")
    try:
        params = _parse_params(args.param)
        config = AutopilotConfig(
            speed_factor=args.speed_factor,
            rc_present=args.rc,
            autopilot=args.autopilot,
            gimbal=GimbalConfig(enabled=args.gimbal),
        )
        home = _parse_home(args.home)
        if home is not None:
            config = dataclasses.replace(
                config, home_lat_deg=home[0], home_lon_deg=home[1], home_alt_amsl_m=home[2]
            )
        dynamics = DynamicsConfig.ideal() if args.ideal else DynamicsConfig()
        common: dict[str, Any] = {
            "api_port": args.api_port,
            "gcs_port": args.gcs_port or None,
            "host": args.host,
            "dynamics": dynamics,
            "config": config,
            "setpoint_log_path": args.setpoint_log,
            "command_log_path": args.command_log,
        }
        if args.seed is not None:
            common["seed"] = args.seed
        if args.scenario:
            from sim.scenario import ScenarioError, load_scenario

            try:
                scenario = load_scenario(args.scenario)
            except ScenarioError as exc:
                return _error(str(exc))
            vehicle = SimVehicle.from_scenario(
                scenario, params=params, gimbal=True if args.gimbal else None, **common
            )
        else:
            vehicle = SimVehicle(params=params, **common)
    except (ValueError, ParamError, AutopilotConfigError) as exc:
        return _error(str(exc))

    stop = threading.Event()

    def _on_signal(signum: int, _frame: Any) -> None:
        stop.set()

    previous = {sig: signal.signal(sig, _on_signal) for sig in (signal.SIGTERM, signal.SIGINT)}
    try:
        try:
            vehicle.start()
        except SimVehicleError as exc:
            print(f"follow sim-vehicle: {exc}", file=sys.stderr)
            return 1
        for line in vehicle.describe_links():
            _say(f"sim-vehicle: sending MAVLink on link {line}")
        if vehicle.gimbal is not None:
            _say("sim-vehicle: gimbal device 1/154, the autopilot (1/1) its gimbal manager")
        _say(
            f"sim-vehicle: connect MAVSDK with udpin://{args.host}:{args.api_port}; "
            "Ctrl-C or SIGTERM stops"
        )
        deadline = None if args.duration_s is None else time.monotonic() + args.duration_s
        orphaned_at: float | None = None
        while not stop.is_set():
            now = time.monotonic()
            if deadline is not None and now >= deadline:
                break
            gone = args.exit_with_parent is not None and os.getppid() != args.exit_with_parent
            if gone and orphaned_at is None:
                orphaned_at = now
                _say(
                    f"sim-vehicle: parent process {args.exit_with_parent} is gone: stopping "
                    f"in {args.orphan_grace_s:g} s"
                )
            if orphaned_at is not None and now - orphaned_at >= args.orphan_grace_s:
                break
            stop.wait(0.2)
    finally:
        vehicle.stop()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    _say("sim-vehicle: stopped")
    return 0


def _say(line: str) -> None:
    """Print a status line; a closed stdout (the reader died) must not stop the vehicle."""
    try:
        print(line, flush=True)
    except OSError:  # BrokenPipeError and friends: go on without the console
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - lives as long as the process
