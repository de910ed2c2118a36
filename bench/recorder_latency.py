"""How long the recorder's ``record_*`` calls take in a loop that mimics the app.

A 20 Hz setpoint loop records telemetry and a setpoint each tick, and a 30 fps camera
records a 640x480 frame and its result. The same loop runs with the recorder writing
MP4 segments to a temporary folder and with a disabled recorder, side by side.

    python bench/recorder_latency.py [--seconds 5]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from follow.core.types import FollowState, Frame, Telemetry, VelocityCommand
from follow.recording import Recorder, RecorderConfig


def run(recorder: Recorder, seconds: float) -> dict[str, list[float]]:
    """Drive the recorder in real time; returns per-call durations in microseconds."""
    rng = np.random.default_rng(0)
    base = rng.integers(0, 255, (480, 640, 3), dtype=np.uint8)
    times: dict[str, list[float]] = {"setpoint_tick": [], "frame_tick": []}
    t0 = time.monotonic()
    next_setpoint = next_frame = t0
    index = 0
    while (now := time.monotonic()) - t0 < seconds:
        if now >= next_setpoint:
            start = time.perf_counter()
            recorder.record_telemetry(Telemetry(t_s=now, north_m=now - t0), t_s=now)
            recorder.record_setpoint(VelocityCommand(1.0), t_s=now)
            times["setpoint_tick"].append((time.perf_counter() - start) * 1e6)
            next_setpoint += 1 / 20
        if now >= next_frame:
            image = np.roll(base, index, axis=1)
            start = time.perf_counter()
            recorder.record_frame(Frame(index, now, image), now)
            recorder.record_result(index, t_s=now, state=FollowState.FOLLOWING)
            times["frame_tick"].append((time.perf_counter() - start) * 1e6)
            next_frame += 1 / 30
            index += 1
        time.sleep(max(0.0, min(next_setpoint, next_frame) - time.monotonic()))
    return times


def _summary(values: list[float]) -> str:
    ordered = sorted(values)
    p99 = ordered[int(0.99 * (len(ordered) - 1))]
    return (
        f"median {statistics.median(values):7.1f} us  p99 {p99:7.1f} us  max {ordered[-1]:8.1f} us"
    )


def main() -> None:
    """Print the call durations with recording on and off."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for label, config in (("off", RecorderConfig(enabled=False)), ("on ", RecorderConfig())):
            recorder = Recorder(config, Path(tmp))
            times = run(recorder, args.seconds)
            stats = recorder.close()
            for name, values in times.items():
                print(f"recording {label} {name:14s} n={len(values):4d}  {_summary(values)}")
            print(f"recording {label} dropped={stats.dropped_total} written={dict(stats.written)}")


if __name__ == "__main__":
    main()
