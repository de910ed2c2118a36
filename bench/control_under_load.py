"""The control loop under CPU load: fly the default sim with N busy processes beside it.

    python bench/control_under_load.py [--seconds 60] [--busy 0 1 2] [--tracker config|oracle]
                                       [--set KEY=VALUE ...]

For each N: N processes spinning in a Python loop (normal priority) start, the default
sim flies for ``--seconds`` (the sim vehicle as its own process, the real MAVSDK core,
the sim camera, the shipped SiamAPN), then the busy processes stop. One JSON line per N:
setpoint rate, largest and p99 gap between the app's setpoints, watchdog trips, the
tracker's fps in the loop and its p95 inference time, frame-to-setpoint latency p50/p95,
the time FOLLOWING and the track losses.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

from follow.app.openmp_env import apply_openmp_defaults, openmp_settings  # noqa: E402

apply_openmp_defaults()  # as `follow run` does, before torch loads

from follow.app.runtime import AppOptions, FollowApp  # noqa: E402
from follow.config import load_config  # noqa: E402
from tests.follow.app_harness import free_udp_port  # noqa: E402

_SPIN = "while True: pass"


async def _fly(seconds: float, tracker: str, extra: list[str]) -> dict[str, Any]:
    port = free_udp_port()
    overrides = [f"sim.api_port={port}", f"flight.url=udpin://127.0.0.1:{port}",
                 "flight.land_on_exit=false", *extra]  # fmt: skip
    if tracker == "oracle":
        overrides.append("tracker.type=oracle")
    app = FollowApp(
        load_config(None, overrides),
        AppOptions(duration_s=seconds, write_video=False, install_signal_handlers=False),
    )
    summary = await app.run()
    stats = app.worker.stats() if app.worker else None
    return {
        "setpoint_rate_hz": summary.get("setpoint_rate_hz"),
        "setpoint_largest_gap_ms": summary.get("setpoint_largest_gap_ms"),
        "setpoint_gap_ms_p99": summary.get("setpoint_gap_ms_p99"),
        "watchdog_trips": app.deadman.trips,
        "tracker_fps": round(stats.fps, 1) if stats else None,
        "tracker_infer_ms_p50": round(stats.infer_ms_p50, 1) if stats else None,
        "tracker_infer_ms_p95": round(stats.infer_ms_p95, 1) if stats else None,
        "frame_to_setpoint_latency_ms_p50": summary.get("frame_to_setpoint_latency_ms_p50"),
        "frame_to_setpoint_latency_ms_p95": summary.get("frame_to_setpoint_latency_ms_p95"),
        "following_s": (summary.get("state_durations_s") or {}).get("FOLLOWING"),
        "track_losses": summary.get("track_losses"),
        **openmp_settings(),
    }


def main() -> None:
    """Fly once per load level; print one JSON line each."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--busy", type=int, nargs="*", default=[0, 1, 2])
    parser.add_argument("--tracker", choices=("config", "oracle"), default="config")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="KEY=VALUE", help="config override (repeatable)")  # fmt: skip
    args = parser.parse_args()
    for n in args.busy:
        spinners = [subprocess.Popen([sys.executable, "-c", _SPIN]) for _ in range(n)]
        try:
            out = asyncio.run(_fly(args.seconds, args.tracker, args.overrides))
        finally:
            for p in spinners:
                p.kill()
                p.wait()
        print(json.dumps({"bench": "control_under_load", "busy_processes": n,
                          "tracker": args.tracker, "overrides": args.overrides, **out}),
              flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
