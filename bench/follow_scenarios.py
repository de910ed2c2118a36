"""Fly each of the sim scenarios and print how well the app follows.

    python bench/follow_scenarios.py [--tracker siamapn|oracle] [--duration S] [--only NAME ...]

Each scenario is its own flight of the default sim (configs/sim.yaml): the sim vehicle as
its own process, the real MAVSDK core, the sim camera; the demo operator selects the
target and engages. ``--tracker oracle`` steers on the sim's true box (the controller
alone), ``siamapn`` on the shipped checkpoint. Each scenario sets limits that can follow
its target (SCENARIO_OVERRIDES: a 12 m/s car needs more than the 6 m/s default, and a
vehicle that flies 0.78 of its command needs a command limit of 1.28x the speed it must
reach) and, for the fast ones, a stance that keeps it in view (farther, higher: the
camera's pitch unchanged). The gimbal scenarios (``*_gimbal``: the camera on the sim
vehicle's gimbal) fly twice, with the app pointing the gimbal (``gimbal.enabled``) and
without (the gimbal stays at the camera's pitch). One JSON line per flight with the
summary's figures, then a table; "centred x/y" are the shares of FOLLOWING frames with
the target's centre in the central 30 % across and up and down.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
import time
from pathlib import Path
from typing import Any

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

from follow.app.openmp_env import apply_openmp_defaults  # noqa: E402

apply_openmp_defaults()  # as `follow run` does, before torch loads

from follow.app.runtime import AppOptions, FollowApp  # noqa: E402
from follow.config import load_config  # noqa: E402
from tests.follow.app_harness import free_udp_port  # noqa: E402

_FAST = (
    "safety.max_horizontal_accel_m_s2=5", "controller.forward.max_accel_m_s2=4",
    "controller.right_max_accel_m_s2=4", "safety.max_target_distance_m=60",
)  # fmt: skip
SCENARIO_OVERRIDES: dict[str, tuple[str, ...]] = {
    "walking_person": (),
    "runner_occlusion": ("controller.forward.max_speed_m_s=6",),
    "crossing_lookalikes": (),
    "fast_lowres": (  # farther and higher: the cyclist's U-turns stay in view
        "controller.follow_distance_m=20", "controller.follow_height_m=16.8",
        "safety.max_horizontal_speed_m_s=16", "controller.forward.max_speed_m_s=15",
        "controller.right_max_speed_m_s=10", "sim.vehicle_params={MPC_XY_VEL_MAX: 16}",
        "estimator.target_depth_m=1.75", "estimator.target_width_m=0.6", *_FAST,
    ),
    "car_road": (  # farther and higher: the car stays in view around the corners
        "controller.follow_distance_m=25", "controller.follow_height_m=17.5",
        "safety.max_horizontal_speed_m_s=20", "controller.forward.max_speed_m_s=20",
        "controller.right_max_speed_m_s=12", "safety.geofence_radius_m=600",
        "sim.vehicle_params={MPC_XY_VEL_MAX: 20}", "estimator.target_depth_m=4.4",
        "estimator.target_width_m=1.8", "estimator.target_height_m=1.5", *_FAST,
    ),
    "walking_person_gimbal": (),
    "runner_occlusion_gimbal": ("controller.forward.max_speed_m_s=6",),
    "stance_change_gimbal": (),  # the scenario's operator changes the stance in flight
}  # fmt: skip

KEYS = (
    "distance_error_rms_m", "steady_state_distance_error_rms_m", "distance_error_max_m",
    "settle_time_s", "max_speed_m_s", "max_distance_to_target_m", "max_distance_following_m",
    "engage_fall_back_m",
    "target_in_central_30pct_share", "following_centred_x_share",
    "following_centred_y_share", "following_centred_share", "track_losses", "state_durations_s",
    "setpoint_rate_hz", "setpoint_largest_gap_ms", "vehicle_speed_ratio",
)  # fmt: skip


async def _fly(
    name: str, tracker: str, duration_s: float, extra: list[str], autopilot: str,
    gimbal: bool,
) -> dict[str, Any]:  # fmt: skip
    port = free_udp_port()
    overrides = [
        f"sim.scenario={REPO_ROOT / 'configs' / 'scenarios' / f'{name}.yaml'}",
        f"sim.api_port={port}", f"flight.url=udpin://127.0.0.1:{port}",
        "flight.land_on_exit=false", f"sim.vehicle_autopilot={autopilot}",
        f"gimbal.enabled={str(gimbal).lower()}", *SCENARIO_OVERRIDES[name], *extra,
    ]  # fmt: skip
    if tracker == "oracle":
        overrides.append("tracker.type=oracle")
    config = load_config(None, overrides)
    options = AppOptions(duration_s=duration_s, write_video=False, install_signal_handlers=False)
    summary = await FollowApp(config, options).run()
    return {k: summary.get(k) for k in KEYS} | {
        "max_target_distance_m": config.safety.max_target_distance_m
    }


def _cell(value: Any, spec: str = ".2f") -> str:
    return "-" if value is None else format(value, spec)


def main() -> None:
    """Fly the scenarios; print JSON lines and a table."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tracker", choices=("siamapn", "oracle"), default="siamapn")
    parser.add_argument("--duration", type=float, default=40.0, metavar="S")
    parser.add_argument("--only", nargs="*", default=None)
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a config override for every scenario, after the scenario's own (repeatable)",
    )
    parser.add_argument(
        "--autopilot",
        choices=("px4", "ardupilot"),
        default="px4",
        help="the sim vehicle's personality",
    )
    args = parser.parse_args()
    rows = []
    for name in args.only or list(SCENARIO_OVERRIDES):
        for gimbal in (True, False) if name.endswith("_gimbal") else (False,):
            t0 = time.monotonic()
            out = asyncio.run(
                _fly(name, args.tracker, args.duration, args.set, args.autopilot, gimbal)
            )
            out = {
                "scenario": name, "gimbal": gimbal, "tracker": args.tracker,
                "autopilot": args.autopilot, **out,
            }  # fmt: skip
            print(json.dumps(out, default=str), flush=True)
            took_s = time.monotonic() - t0
            print(f"  ({name}, gimbal {gimbal}: {took_s:.0f} s)", file=sys.stderr, flush=True)
            rows.append(out)
    print(
        "| scenario | gimbal | RMS (m) | steady RMS (m) | steady max (m) | settle (s) "
        "| fall-back (m) | max speed (m/s) | max range (m) | max range FOLLOWING (m) "
        "| centred | centred x | centred y | losses | LOST (s) | HOLD (s) |"
    )
    print("|" + " --- |" * 16)
    for r in rows:
        durations = r.get("state_durations_s") or {}
        print(
            f"| {r['scenario']} | {'on' if r['gimbal'] else '-'} "
            f"| {_cell(r['distance_error_rms_m'])} "
            f"| {_cell(r['steady_state_distance_error_rms_m'])} "
            f"| {_cell(r['distance_error_max_m'])} | {_cell(r['settle_time_s'], '.1f')} "
            f"| {_cell(r['engage_fall_back_m'])} | {_cell(r['max_speed_m_s'], '.1f')} "
            f"| {_cell(r['max_distance_to_target_m'], '.1f')} "
            f"| {_cell(r.get('max_distance_following_m'), '.1f')} "
            f"| {_cell(r['target_in_central_30pct_share'])} "
            f"| {_cell(r['following_centred_x_share'])} "
            f"| {_cell(r['following_centred_y_share'])} | {r['track_losses']} "
            f"| {_cell(durations.get('LOST'), '.1f')} | {_cell(durations.get('HOLD'), '.1f')} |"
        )


if __name__ == "__main__":
    main()
