"""Cost of the pure core per frame: estimator update, controller step, safety filter.

Prints one JSON line with medians and p95 in microseconds over a simulated walk.
Run: ``python bench/core_step.py [--frames N]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import statistics
import time
from dataclasses import dataclass

import numpy as np

from follow.config import ControllerConfig, EstimatorConfig, SafetyConfig
from follow.control.controller import FollowController
from follow.core.geometry import CameraIntrinsics, CameraModel, CameraMount, Pose
from follow.core.types import FlightMode, Telemetry
from follow.estimation.estimator import TargetEstimator
from follow.safety.supervisor import SafetySupervisor


@dataclass(frozen=True)
class _Result:
    box_xywh: tuple[float, float, float, float]
    score: float = 0.9
    lost: bool = False


def main() -> None:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--frames", type=int, default=3000)
    args = parser.parse_args()
    camera = CameraModel(CameraIntrinsics(640, 480, 80.0), CameraMount(pitch_down_deg=35.0))
    estimator = TargetEstimator(camera, EstimatorConfig())
    controller = FollowController(ControllerConfig())
    safety = SafetySupervisor(SafetyConfig(confirm_frames=1))
    telemetry = Telemetry(
        down_m=-9.5,
        flight_mode=FlightMode.OFFBOARD,
        armed=True,
        in_air=True,
        health_ok=True,
        connected=True,
    )
    pose = Pose(0.0, 0.0, -9.5)
    timings: dict[str, list[float]] = {"estimator": [], "controller": [], "safety": []}
    safety.select(0.0)
    for i in range(args.frames):
        t = i / 30.0
        n, e = 13.0 + 0.5 * math.sin(t * 0.5), 2.0 * math.sin(t * 0.3)
        corners = np.array(
            [[n + a, e + b, d] for a in (-0.25, 0.25) for b in (-0.25, 0.25) for d in (0, -1.7)]
        )
        box = camera.box_corners_px(corners, pose)
        assert box is not None
        t0 = time.perf_counter()
        estimate = estimator.update(_Result(box), (640, 480), telemetry, t)
        t1 = time.perf_counter()
        command = controller.step(estimate, 1.0 / 30.0)
        t2 = time.perf_counter()
        telemetry = dataclasses.replace(telemetry, t_s=t, t_position_s=t, t_attitude_s=t)
        safety.on_telemetry(telemetry, t)
        safety.on_frame(t)
        safety.on_track(_Result(box), t)
        safety.on_estimate(estimate, t)
        safety.tick(t)
        if i == 5:
            safety.engage(t)
        safety.filter(command, telemetry, t)
        t3 = time.perf_counter()
        timings["estimator"].append((t1 - t0) * 1e6)
        timings["controller"].append((t2 - t1) * 1e6)
        timings["safety"].append((t3 - t2) * 1e6)
    out: dict[str, object] = {"frames": args.frames, "state": safety.state.value}
    for name, values in timings.items():
        values.sort()
        out[f"{name}_median_us"] = round(statistics.median(values), 1)
        out[f"{name}_p95_us"] = round(values[int(0.95 * len(values))], 1)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
