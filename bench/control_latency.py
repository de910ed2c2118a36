"""Frame-to-setpoint latency and setpoint jitter of the app over a minute of the sim.

Flies the default sim config (sim vehicle as its own process, the real MAVSDK core,
SiamAPN with the shipped checkpoint; ``--tracker oracle`` for the sim's true box, which
measures the control path without inference) and prints one JSON line per run: the
app's frame-to-setpoint latency (capture of the frame whose estimate produced the
setpoint, to the send), the setpoint intervals as the vehicle received them (median,
p95, p99, max, jitter as the standard deviation), and the largest gap.
``--recording both`` (the default) runs with the recorder off and on, side by side, and
adds their ratio.

    python bench/control_latency.py [--duration 60] [--recording off|on|both] [--tracker oracle]
"""

from __future__ import annotations

import argparse
import asyncio
import itertools
import json
import socket
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from follow.app.openmp_env import apply_openmp_defaults

apply_openmp_defaults()  # as `follow run` does, before torch loads

from follow.app.runtime import AppOptions, FollowApp  # noqa: E402
from follow.config import load_config  # noqa: E402
from follow.core.types import FollowState  # noqa: E402
from sim.autopilot import read_setpoint_log  # noqa: E402


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def run_once(
    duration_s: float, recording: bool, workdir: Path, tracker: str = "config"
) -> dict[str, object]:
    """One flight; the figures of its FOLLOWING time."""
    port = _free_udp_port()
    log = workdir / f"setpoints-{'rec' if recording else 'norec'}.csv"
    config = load_config(
        None,
        [
            f"sim.api_port={port}",
            f"flight.url=udpin://127.0.0.1:{port}",
            "flight.land_on_exit=false",
            f"sim.vehicle_setpoint_log={log}",
            f"recorder.enabled={'true' if recording else 'false'}",
            *(["tracker.type=oracle"] if tracker == "oracle" else []),
        ],
    )
    options = AppOptions(
        out_dir=workdir / ("rec" if recording else "norec"),
        duration_s=duration_s,
        write_video=False,
        install_signal_handlers=False,
    )
    app = FollowApp(config, options)
    summary = asyncio.run(app.run())
    follows = [tr for tr in app.supervisor.transitions if tr.to_state == FollowState.FOLLOWING]
    t0 = follows[0].t_s + 1.0 if follows else 0.0
    leaves = [tr.t_s for tr in app.supervisor.transitions if tr.from_state == FollowState.FOLLOWING]
    t1 = leaves[0] if leaves else float("inf")
    times = [r.t_monotonic_s for r in read_setpoint_log(log) if t0 < r.t_monotonic_s < t1]
    gaps = np.array([b - a for a, b in itertools.pairwise(times)]) * 1000.0
    return {
        "recording": recording,
        "following_s": round(float(summary["state_durations_s"]["FOLLOWING"]), 1),
        "frame_to_setpoint_ms_p50": summary["frame_to_setpoint_latency_ms_p50"],
        "frame_to_setpoint_ms_p95": summary["frame_to_setpoint_latency_ms_p95"],
        "vehicle_setpoints": len(times),
        "vehicle_interval_ms_p50": float(np.median(gaps)) if gaps.size else None,
        "vehicle_interval_ms_p95": float(np.percentile(gaps, 95)) if gaps.size else None,
        "vehicle_interval_ms_p99": float(np.percentile(gaps, 99)) if gaps.size else None,
        "vehicle_largest_gap_ms": float(gaps.max()) if gaps.size else None,
        "vehicle_jitter_ms_std": float(gaps.std()) if gaps.size else None,
        "app_setpoint_rate_hz": summary["setpoint_rate_hz"],
        "app_largest_gap_ms": summary["setpoint_largest_gap_ms"],
        "watchdog_trips": summary["watchdog_trips"],
        "recorder_drops": _recorder_drops(summary),
    }


def _recorder_drops(summary: dict[str, object]) -> object:
    recording = summary.get("recording")
    if not recording:
        return None
    manifest = Path(str(recording)) / "recording.json"
    if not manifest.exists():
        return None
    return json.loads(manifest.read_text()).get("dropped")


def main() -> int:
    """Run the benchmark and print its JSON lines."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="seconds per run")
    parser.add_argument("--recording", choices=("off", "on", "both"), default="both")
    parser.add_argument(
        "--tracker",
        choices=("config", "oracle"),
        default="config",
        help="the default config's tracker (SiamAPN) or the sim's true box (control path only)",
    )
    args = parser.parse_args()
    modes = {"off": [False], "on": [True], "both": [False, True]}[args.recording]
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for recording in modes:
            result = run_once(args.duration, recording, Path(tmp), args.tracker)
            results.append(result)
            print(json.dumps({"bench": "control_latency", **result}), flush=True)
    if len(results) == 2:
        off, on = results
        ratio = {
            k: (on[k] / off[k]) if off.get(k) and on.get(k) else None
            for k in ("frame_to_setpoint_ms_p50", "vehicle_interval_ms_p95",
                      "vehicle_largest_gap_ms")
        }  # fmt: skip
        print(json.dumps({"bench": "control_latency", "recording_on_over_off": ratio}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
