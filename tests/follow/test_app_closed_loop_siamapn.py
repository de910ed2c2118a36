"""The app in closed loop with its default tracker, the shipped SiamAPN checkpoint.

The same real parts as the oracle closed-loop test (the sim vehicle as its own process
over UDP, the real MAVSDK core), but every box now comes from the trained network on the
rendered frames: the test judges what a user of the default config gets.
"""

from __future__ import annotations

import asyncio
import math
import time
from pathlib import Path
from typing import Any

import pytest

from follow.config import SiamAPNTrackerConfig
from follow.core.types import FollowState
from tests.follow.app_harness import (
    app_config,
    new_values,
    rate_and_largest_gap,
    running_app,
    vehicle_setpoints,
    wait_for_state,
)

pytestmark = [pytest.mark.integration, pytest.mark.slow]

FOLLOW_S = 30.0


def test_default_siamapn_follows_the_walking_person(tmp_path: Path) -> None:
    config = app_config(setpoint_log=tmp_path / "sp.csv", tracker="config")
    assert isinstance(config.tracker, SiamAPNTrackerConfig), "the default tracker is SiamAPN"

    async def scenario() -> dict[str, Any]:
        async with running_app(config) as (app, _task):
            await wait_for_state(app, FollowState.FOLLOWING, 60.0)
            t_engaged = time.monotonic()
            await asyncio.sleep(FOLLOW_S)
            return {"app": app, "t_engaged": t_engaged, "state": app.state}

    result = asyncio.run(scenario())
    app = result["app"]
    summary = app._finish()
    assert summary["tracker"]["backend"] == "siamapn"
    assert summary["tracker"]["sha256"], summary["tracker"]
    assert result["state"] == FollowState.FOLLOWING, app.supervisor.transitions[-3:]
    following_s = summary["state_durations_s"]["FOLLOWING"]
    assert following_s >= 0.9 * FOLLOW_S, summary["state_durations_s"]
    assert summary["distance_error_rms_m"] < 2.5, summary
    assert summary["target_in_central_30pct_share"] >= 0.9, summary
    assert summary["tracker_fps"] > 5.0, summary

    limits = config.safety
    log = [r for r in vehicle_setpoints(config) if r.t_monotonic_s > result["t_engaged"]]
    # New values at the configured rate: MAVSDK's own ~20 Hz resend repeats the last one.
    rate_hz, _gap_ms = rate_and_largest_gap([r.t_monotonic_s for r in new_values(log)])
    assert rate_hz >= 0.7 * config.flight.setpoint_hz, rate_hz  # a stall, not a figure
    assert summary["setpoint_rate_hz"] >= 0.9 * config.flight.setpoint_hz, summary
    for r in log:
        assert math.hypot(r.vx, r.vy) <= limits.max_horizontal_speed_m_s + 1e-3, r
        assert abs(r.vz) <= limits.max_vertical_speed_m_s + 1e-3, r
        assert abs(math.degrees(r.yaw_rate_rad_s)) <= limits.max_yaw_rate_deg_s + 1e-3, r
