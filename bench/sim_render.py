"""Benchmark: SimCamera frames per second at 640x480 on one core.

Prints one JSON line: the median frames/s over repeated timed runs of a chase-camera
sequence, the median milliseconds of each render stage, and the one-off ground build
time. ``cv2.setNumThreads(1)`` keeps OpenCV on one core.

    python bench/sim_render.py [--scenario walking_person] [--frames 120] [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim.camera import SimCamera
from sim.chase import ChaseCamera, ChaseConfig
from sim.scenario import load_scenario, resolve_scenario_path, scenario_from_dict


def main() -> int:
    """Run the benchmark and print its JSON line."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--scenario", default="walking_person")
    ap.add_argument("--frames", type=int, default=120)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument(
        "--jpeg-quality", type=int, default=None, help="also round-trip JPEG at this quality"
    )
    args = ap.parse_args()
    cv2.setNumThreads(1)
    base = load_scenario(resolve_scenario_path(args.scenario))
    data = base.model_dump(mode="python")
    data["camera"].update(width_px=640, height_px=480, jpeg_quality=args.jpeg_quality)
    scenario = scenario_from_dict(data)
    t0 = time.perf_counter()
    cam = SimCamera(scenario)
    build_s = time.perf_counter() - t0
    chaser = ChaseCamera(
        cam.world,
        ChaseConfig(altitude_m=scenario.vehicle.takeoff_alt_m, yaw_wobble_deg=5.0),
        seed=1,
    )
    times = [i / cam.fps for i in range(args.frames)]
    poses = [(chaser.pose(t), chaser.velocity_ned_m_s(t), chaser.yaw_rate_rad_s(t)) for t in times]
    cam.render(poses[0][0], 0.0)  # warm-up
    fps_runs: list[float] = []
    stages: dict[str, list[float]] = {}
    for _ in range(args.repeats):
        start = time.perf_counter()
        for t, (pose, vel, yaw_rate) in zip(times, poses, strict=True):
            frame = cam.render(pose, t, vehicle_velocity_ned_m_s=vel, yaw_rate_rad_s=yaw_rate)
            for k, v in frame.stage_ms.items():
                stages.setdefault(k, []).append(v)
        fps_runs.append(args.frames / (time.perf_counter() - start))
    # Side-by-side reference: one plain 640x480 warp of the same ground map, so that a
    # loaded machine shows up as a slow reference too.
    ref_runs = []
    src = cam.ground.levels[0]
    m = np.array([[0.0, 1.0, 10.0], [0.6, 2.0, 5.0], [0.0, 0.004, 1.0]])
    for _ in range(args.repeats):
        start = time.perf_counter()
        for _ in range(args.frames):
            cv2.warpPerspective(
                src,
                m,
                (640, 480),
                flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                borderMode=cv2.BORDER_WRAP,
            )
        ref_runs.append((time.perf_counter() - start) / args.frames * 1e3)
    result = {
        "bench": "sim_render",
        "scenario": scenario.name,
        "resolution": "640x480",
        "threads": cv2.getNumThreads(),
        "frames_per_run": args.frames,
        "repeats": args.repeats,
        "fps_median": round(statistics.median(fps_runs), 1),
        "fps_runs": [round(f, 1) for f in fps_runs],
        "stage_ms_median": {k: round(statistics.median(v), 3) for k, v in stages.items()},
        "jpeg_quality": args.jpeg_quality,
        "ground_build_s": round(build_s, 2),
        "reference_warp_ms_median": round(statistics.median(ref_runs), 3),
        "load_average_1min": round(os.getloadavg()[0], 2),
        "cpu_count": os.cpu_count(),
    }
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
