"""QGroundControl's click-to-track, with a pymavlink client as the ground station: the
app is a MAVLink camera beside the autopilot's link (real MAVSDK core, sim vehicle)."""

from __future__ import annotations

import asyncio
import time
from typing import Any

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mav

from follow.core.types import FollowState
from tests.follow.app_harness import (
    app_config,
    free_udp_port,
    running_app,
    visible_truth_box,
    wait_until,
)

pytestmark = [pytest.mark.integration, pytest.mark.slow]


def _gcs(port: int) -> Any:
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255)
    gcs.mav = mav.MAVLink(gcs, srcSystem=255, srcComponent=190)  # MAVLink 2, as QGC
    gcs.mav.robust_parsing = True
    deadline = time.monotonic() + 15.0
    while time.monotonic() < deadline:  # the camera's own heartbeat, not the autopilot's
        hb = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=1.0)
        if hb is not None and hb.get_srcComponent() == mav.MAV_COMP_ID_CAMERA:
            assert hb.type == mav.MAV_TYPE_CAMERA
            return gcs
    raise AssertionError("no camera heartbeat")


def _command(gcs: Any, command: int, *params: float) -> int:
    p = [*params, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0][:7]
    gcs.mav.command_long_send(1, mav.MAV_COMP_ID_CAMERA, command, 0, *p)
    deadline = time.monotonic() + 15.0
    while time.monotonic() < deadline:
        ack = gcs.recv_match(type="COMMAND_ACK", blocking=True, timeout=1.0)
        if ack is not None and ack.command == command:
            return int(ack.result)
    raise AssertionError(f"no ack for command {command}")


def _next(gcs: Any, kind: str) -> Any:
    msg = gcs.recv_match(type=kind, blocking=True, timeout=10.0)
    assert msg is not None, f"no {kind}"
    return msg


def test_track_rectangle_selects_status_follows_stop_cancels() -> None:
    gcs_port = free_udp_port()
    config = app_config(
        "sim.select_target=false",
        "gcs_camera.enabled=true",
        f"gcs_camera.url=udpout:127.0.0.1:{gcs_port}",
    )

    async def scenario() -> dict[str, Any]:
        out: dict[str, Any] = {}
        async with running_app(config) as (app, _task):
            gcs = await asyncio.to_thread(_gcs, gcs_port)
            try:
                r = await asyncio.to_thread(
                    _command, gcs, mav.MAV_CMD_REQUEST_MESSAGE,
                    mav.MAVLINK_MSG_ID_CAMERA_INFORMATION,
                )  # fmt: skip
                info = await asyncio.to_thread(_next, gcs, "CAMERA_INFORMATION")
                out["info_ack"], out["flags"] = r, info.flags
                await wait_until(lambda: visible_truth_box(app) is not None, 20.0, "target")
                seen = visible_truth_box(app)
                assert seen is not None
                frame, (x, y, w, h) = seen
                fw, fh = frame.width_px, frame.height_px
                rect = (x / fw, y / fh, (x + w) / fw, (y + h) / fh)
                out["track_ack"] = await asyncio.to_thread(
                    _command, gcs, mav.MAV_CMD_CAMERA_TRACK_RECTANGLE, *rect
                )
                out["state_after_track"] = app.state
                out["interval_ack"] = await asyncio.to_thread(
                    _command, gcs, mav.MAV_CMD_SET_MESSAGE_INTERVAL,
                    mav.MAVLINK_MSG_ID_CAMERA_TRACKING_IMAGE_STATUS, 100_000,
                )  # fmt: skip
                await asyncio.sleep(0.5)
                status = await asyncio.to_thread(_next, gcs, "CAMERA_TRACKING_IMAGE_STATUS")
                truth = visible_truth_box(app)
                out["status"], out["truth"] = status, truth
                out["stop_ack"] = await asyncio.to_thread(
                    _command, gcs, mav.MAV_CMD_CAMERA_STOP_TRACKING
                )
                out["state_after_stop"] = app.state
                out["bad_ack"] = await asyncio.to_thread(
                    _command, gcs, mav.MAV_CMD_CAMERA_TRACK_RECTANGLE, 0.5, 0.5, 0.5, 0.5
                )
                out["state_after_bad"] = app.state
            finally:
                gcs.close()
        return out

    out = asyncio.run(scenario())
    assert out["info_ack"] == mav.MAV_RESULT_ACCEPTED
    assert out["flags"] & mav.CAMERA_CAP_FLAGS_HAS_TRACKING_RECTANGLE
    assert out["flags"] & mav.CAMERA_CAP_FLAGS_HAS_TRACKING_POINT
    assert out["track_ack"] == mav.MAV_RESULT_ACCEPTED
    assert out["state_after_track"] == FollowState.TRACKING  # selected, not engaged
    assert out["interval_ack"] == mav.MAV_RESULT_ACCEPTED
    s = out["status"]
    assert s.tracking_status == mav.CAMERA_TRACKING_STATUS_FLAGS_ACTIVE
    assert s.tracking_mode == mav.CAMERA_TRACKING_MODE_RECTANGLE
    frame, (x, y, w, h) = out["truth"]
    fw, fh = frame.width_px, frame.height_px
    assert abs((s.rec_top_x + s.rec_bottom_x) / 2 - (x + w / 2) / fw) < 0.05, s
    assert abs((s.rec_top_y + s.rec_bottom_y) / 2 - (y + h / 2) / fh) < 0.05, s
    assert out["stop_ack"] == mav.MAV_RESULT_ACCEPTED
    assert out["state_after_stop"] == FollowState.IDLE
    assert out["bad_ack"] == mav.MAV_RESULT_DENIED  # a zero-size rectangle
    assert out["state_after_bad"] == FollowState.IDLE
