"""The least an engage from hover can fall back, on the sim vehicle, by any command.

    python bench/engage_floor.py [--speed 1.4] [--rates 2 3 4 5 8]

A target moves straight away from a hovering vehicle at ``--speed`` m/s. Until the
vehicle flies that fast, the distance grows; the growth at that moment is the fall-back
(``engage_fall_back_m`` of ``summary.json`` measures the same). For each limit on the
command's rate of change (the controller's slew, the envelope's
``max_horizontal_accel_m_s2``), the command that loses least is the one ramped up at that
limit until the vehicle reaches the target's speed: the vehicle's response grows with its
command. The last row steps the command at once to the largest the vehicle accepts, which
leaves only the vehicle's own limits (its lag, ``MPC_ACC_HOR`` and ``MPC_JERK_MAX`` in the
sim's PX4 defaults, ``sim.dynamics.DynamicsConfig``) between it and the target.

No wind, no tracker, no app: the vehicle model alone, stepped at 200 Hz. One JSON line per
limit, then a table.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

from sim.dynamics import ControlTarget, DynamicsConfig, Multicopter  # noqa: E402

DT_S = 0.005
HEIGHT_M = 10.0
HOVER_S = 15.0


def fall_back_m(target_speed_m_s: float, rate_m_s3: float | None) -> tuple[float, float]:
    """(fall-back in m, seconds to reach the target's speed) for one command-rate limit.

    ``rate_m_s3`` None: the command steps to the vehicle's speed limit at once.
    """
    config = DynamicsConfig()
    vehicle = Multicopter(config)
    vehicle.set_motors(True)
    vehicle.set_target(ControlTarget(hold_north_m=0.0, hold_east_m=0.0, hold_down_m=-HEIGHT_M))
    for _ in range(int(HOVER_S / DT_S)):  # climb, then hover still
        vehicle.step(DT_S)
    start_north_m = vehicle.state().north_m
    ceiling = config.max_speed_xy_m_s
    command, t = 0.0, 0.0
    while vehicle.state().vel_north_m_s < target_speed_m_s:
        if t > 30.0:
            raise RuntimeError("the vehicle never reached the target's speed")
        command = ceiling if rate_m_s3 is None else min(ceiling, command + rate_m_s3 * DT_S)
        vehicle.set_target(
            ControlTarget(vel_north_m_s=command, hold_down_m=-HEIGHT_M, offboard_velocity=True)
        )
        vehicle.step(DT_S)
        t += DT_S
    return target_speed_m_s * t - (vehicle.state().north_m - start_north_m), t


def main(argv: list[str] | None = None) -> int:
    """Print the floor for each limit."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--speed", type=float, default=1.4, help="target speed (m/s)")
    parser.add_argument(
        "--rates", type=float, nargs="+", default=[2.0, 3.0, 4.0, 5.0, 8.0],
        help="command-rate limits to try (m/s^2)",
    )  # fmt: skip
    args = parser.parse_args(argv)
    if not (math.isfinite(args.speed) and args.speed > 0.0):
        parser.error("--speed must be a positive number")
    if not all(math.isfinite(r) and r > 0.0 for r in args.rates):
        parser.error("--rates must be positive numbers")
    c = DynamicsConfig()
    rows = []
    for rate in [*args.rates, None]:
        fall_back, t = fall_back_m(args.speed, rate)
        row = {
            "target_speed_m_s": args.speed,
            "command_rate_limit_m_s2": rate,
            "engage_fall_back_floor_m": round(fall_back, 3),
            "time_to_target_speed_s": round(t, 3),
            "vehicle": {
                "velocity_time_constant_s": c.velocity_time_constant_s,
                "max_accel_xy_m_s2": c.max_accel_xy_m_s2,
                "max_jerk_xy_m_s3": c.max_jerk_xy_m_s3,
                "speed_tracking_ratio": c.speed_tracking_ratio,
            },
        }
        rows.append(row)
        print(json.dumps(row), flush=True)
    print(f"\ntarget moving away at {args.speed:g} m/s from a hovering vehicle")
    print("| command rate limit (m/s²) | fall-back floor (m) | time to the target's speed (s) |")
    print("| --- | --- | --- |")
    for row in rows:
        rate = row["command_rate_limit_m_s2"]
        label = "none (a step)" if rate is None else f"{rate:g}"
        print(
            f"| {label} | {row['engage_fall_back_floor_m']:.2f} "
            f"| {row['time_to_target_speed_s']:.2f} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
