"""SimCameraSource with the real sim camera, from a fixed pose and from live telemetry."""

from __future__ import annotations

import asyncio
import math
import socket
import threading
import time
from typing import Any

import pytest

from follow.config import FlightConfig, SimSourceConfig
from follow.core.geometry import Pose
from follow.flight_link import MavsdkFlightLink
from follow.sources import SimCameraSource, pose_from_telemetry
from sim.autopilot import AutopilotConfig, SimVehicle
from sim.camera import SimCamera
from sim.scenario import load_scenario
from tests.conftest import REPO_ROOT

pytestmark = [
    pytest.mark.integration,
    pytest.mark.timeout(180),
    pytest.mark.xdist_group("test_sources_sim"),
]


@pytest.fixture(scope="module")
def scenario() -> Any:
    return load_scenario(REPO_ROOT / "configs" / "scenarios" / "walking_person.yaml")


@pytest.fixture(scope="module")
def camera(scenario: Any) -> SimCamera:
    return SimCamera(scenario)  # built once: its ground texture takes seconds


class _RecordingRenderer:
    """The real camera, remembering the poses it rendered from."""

    def __init__(self, camera: SimCamera) -> None:
        self.camera = camera
        self.poses: list[Pose] = []
        self.lock = threading.Lock()

    def render(self, pose: Pose, t_s: float) -> Any:
        with self.lock:
            self.poses.append(pose)
        return self.camera.render(pose, t_s)


def test_renders_scenario_frames_with_ground_truth(scenario: Any, camera: SimCamera) -> None:
    start = time.monotonic()
    pose = Pose(north_m=0.0, east_m=0.0, down_m=-10.0)  # the scenario's start, at 10 m
    source = SimCameraSource(
        scenario, lambda: (pose, time.monotonic() - start), SimSourceConfig(), renderer=camera
    )
    with source:
        frames = []
        deadline = time.monotonic() + 20.0
        while len(frames) < 10 and time.monotonic() < deadline:
            frame = source.next_frame(2.0)
            if frame is not None:
                frames.append(frame)
        assert len(frames) == 10
        assert source.fps == scenario.camera.fps
        for frame in frames:
            assert frame.image_bgr.shape == (480, 640, 3)
            truth = source.truth_for(frame.index)
            assert truth is not None and truth.box_xywh_px is not None
            x, y, w, h = truth.box_xywh_px
            assert 200 < x + w / 2 < 440 and 120 < y + h / 2 < 360  # the person, near centre
        both = source.latest_with_truth()
        assert both is not None and both[1].visible_fraction > 0.5
        assert not source.stalled(time.monotonic())


def test_renders_from_the_live_telemetry_pose(scenario: Any, camera: SimCamera) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = int(s.getsockname()[1])
    config = FlightConfig(
        url=f"udpin://127.0.0.1:{port}", allow_arm=True, allow_takeoff=True, takeoff_alt_m=3.0
    )
    link = MavsdkFlightLink(config)
    renderer = _RecordingRenderer(camera)
    start = time.monotonic()

    def pose_provider() -> tuple[Pose, float] | None:
        telemetry = link.telemetry()
        if telemetry.t_position_s == 0.0 or telemetry.t_attitude_s == 0.0:
            return None
        return pose_from_telemetry(telemetry), time.monotonic() - start

    async def scenario_run(vehicle: SimVehicle) -> None:
        async with link:
            with SimCameraSource(scenario, pose_provider, renderer=renderer) as source:
                await link.arm()
                await link.takeoff(3.0)
                assert await link.wait_telemetry(lambda t: t.height_m > 2.5, 60.0)
                await asyncio.sleep(0.3)
                frame = await asyncio.to_thread(source.next_frame, 5.0)
                assert frame is not None
                truth_pose = vehicle.truth().pose
                with renderer.lock:
                    rendered = renderer.poses[-1]
                assert rendered.height_m > 2.5
                assert abs(rendered.height_m - truth_pose.height_m) < 0.5
                assert abs(rendered.north_m - truth_pose.north_m) < 0.5
                yaw_error = math.remainder(rendered.yaw_rad - truth_pose.yaw_rad, math.tau)
                assert abs(yaw_error) < math.radians(5)
                assert source.frames_captured > 10
                await link.land()

    with SimVehicle(api_port=port, config=AutopilotConfig(boot_health_delay_s=0.5)) as vehicle:
        asyncio.run(scenario_run(vehicle))
    assert link.mavsdk_instances_created == link.mavsdk_instances_destroyed == 1
