"""The pure core in a closed loop: camera model -> estimator -> controller -> safety.

A point vehicle with a first-order velocity response flies the filtered commands; a
person walks a square. The boxes come from the one camera model, with pixel noise.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

import numpy as np
import pytest

from follow.config import ControllerConfig, EstimatorConfig, SafetyConfig
from follow.control.controller import FollowController
from follow.core.geometry import CameraIntrinsics, CameraModel, CameraMount, Pose
from follow.core.types import FlightMode, FollowState, Telemetry, VelocityCommand
from follow.estimation.estimator import TargetEstimator
from follow.safety.supervisor import SafetySupervisor

CAMERA = CameraModel(CameraIntrinsics(640, 480, 80.0), CameraMount(pitch_down_deg=35.0))
DT = 1.0 / 30.0


@dataclass(frozen=True)
class Result:
    box_xywh: tuple[float, float, float, float]
    score: float = 0.9
    lost: bool = False


def _target(t: float) -> tuple[float, float, float, float]:
    """A walk around a 30 m square at 1.4 m/s: (north, east, vel_north, vel_east)."""
    side, speed = 30.0, 1.4
    s = (t * speed) % (4 * side)
    leg, along = divmod(s, side)
    corners = [(15.0, 0.0), (15.0 + side, 0.0), (15.0 + side, side), (15.0, side)]
    n0, e0 = corners[int(leg)]
    n1, e1 = corners[(int(leg) + 1) % 4]
    dn, de = (n1 - n0) / side, (e1 - e0) / side
    return n0 + dn * along, e0 + de * along, dn * speed, de * speed


class Vehicle:
    """Velocity tracking with a time constant, like a multicopter's velocity loop."""

    def __init__(self) -> None:
        self.n, self.e, self.h, self.yaw = 0.0, 0.0, 9.5, 0.0
        self.vn = self.ve = self.vup = self.yaw_rate = 0.0

    def step(self, cmd: VelocityCommand, dt: float, tau: float = 0.3) -> None:
        y = math.radians(self.yaw)
        want_n = cmd.forward_m_s * math.cos(y) - cmd.right_m_s * math.sin(y)
        want_e = cmd.forward_m_s * math.sin(y) + cmd.right_m_s * math.cos(y)
        k = dt / tau
        self.vn += k * (want_n - self.vn)
        self.ve += k * (want_e - self.ve)
        self.vup += k * (-cmd.down_m_s - self.vup)
        self.yaw_rate += k * (cmd.yaw_rate_deg_s - self.yaw_rate)
        self.n += self.vn * dt
        self.e += self.ve * dt
        self.h += self.vup * dt
        self.yaw = (self.yaw + self.yaw_rate * dt + 180.0) % 360.0 - 180.0

    def telemetry(self, t: float) -> Telemetry:
        return Telemetry(t_s=t, north_m=self.n, east_m=self.e, down_m=-self.h, yaw_deg=self.yaw,
                         vel_north_m_s=self.vn, vel_east_m_s=self.ve, relative_altitude_m=self.h,
                         flight_mode=FlightMode.OFFBOARD, armed=True, in_air=True,
                         health_ok=True, connected=True)  # fmt: skip


def _box(vehicle: Vehicle, t: float, rng: random.Random) -> tuple[float, ...] | None:
    n, e, _, _ = _target(t)
    r = 0.25
    corners = np.array([[n + a, e + b, d] for a in (-r, r) for b in (-r, r) for d in (0.0, -1.7)])
    pose = Pose(vehicle.n, vehicle.e, -vehicle.h, yaw_rad=math.radians(vehicle.yaw))
    box = CAMERA.box_corners_px(corners, pose)
    if box is None:
        return None
    x, y, w, h = box
    if x < 0 or y < 0 or x + w > 640 or y + h > 480:
        return None
    return tuple(v + rng.gauss(0.0, 1.0) for v in box)


@pytest.mark.parametrize("vertical_mode", ["height", "centre"])
def test_closed_loop_follows_a_walking_person(vertical_mode: str) -> None:
    rng = random.Random(3)
    controller = FollowController(ControllerConfig(vertical_mode=vertical_mode))  # type: ignore[arg-type]
    estimator = TargetEstimator(CAMERA, EstimatorConfig())
    safety = SafetySupervisor(SafetyConfig())
    vehicle = Vehicle()
    vehicle.yaw = 0.0
    t = 0.0
    safety.select(t)
    distance_errors: list[float] = []
    centred = frames = 0
    for i in range(int(60.0 / DT)):
        t = i * DT
        tel = vehicle.telemetry(t)
        safety.on_telemetry(tel, t)
        safety.on_frame(t)
        box = _box(vehicle, t, rng)
        result = Result(box) if box is not None else Result((0, 0, 1, 1), 0.0, True)  # type: ignore[arg-type]
        safety.on_track(result, t)
        estimate = estimator.update(result if box else None, (640, 480), tel, t)
        safety.on_estimate(estimate, t)
        safety.tick(t)
        if safety.state == FollowState.TRACKING and safety.engage_blocker(t) is None:
            assert safety.engage(t).accepted
        command = safety.filter(controller.step(estimate, DT), tel, t)
        vehicle.step(command, DT)
        if t > 15.0:
            assert safety.state == FollowState.FOLLOWING, safety.transitions[-1]
            n, e, _, _ = _target(t)
            distance_errors.append(math.hypot(n - vehicle.n, e - vehicle.e) - 12.0)
            frames += 1
            if estimate is not None:
                centred += abs(estimate.error_x_norm) < 0.3 and abs(estimate.error_y_norm) < 0.3
    rms = math.sqrt(sum(x * x for x in distance_errors) / len(distance_errors))
    assert rms < 1.5
    assert centred / frames > 0.95


def test_core_step_benchmark_runs(capsys: pytest.CaptureFixture[str]) -> None:
    import json
    import runpy
    import sys
    from pathlib import Path

    bench = Path(__file__).resolve().parents[2] / "bench" / "core_step.py"
    argv = sys.argv
    sys.argv = [str(bench), "--frames", "60"]
    try:
        runpy.run_path(str(bench), run_name="__main__")
    finally:
        sys.argv = argv
    figures = json.loads(capsys.readouterr().out)
    assert figures["frames"] == 60 and figures["state"] == "FOLLOWING"
    assert figures["estimator_median_us"] > 0.0
