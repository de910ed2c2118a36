"""Safety in flight with the real parts: the dead-man's switch, a pilot's takeover and
the geofence, against the sim vehicle over UDP through the real MAVSDK core."""

from __future__ import annotations

import asyncio
import math
from pathlib import Path
from typing import Any

import pytest
from pymavlink import mavutil

from follow.core.types import FlightMode, FollowState
from tests.follow.app_harness import (
    app_config,
    app_context,
    free_udp_port,
    running_app,
    vehicle_setpoints,
    wait_until,
)

pytestmark = [pytest.mark.integration, pytest.mark.slow]


def _mode(app: Any) -> FlightMode:
    """The vehicle's mode as its own heartbeat reports it (through MAVSDK)."""
    return app.link.telemetry().flight_mode


def _moving(record: Any) -> bool:
    return math.hypot(record.vx, record.vy, record.vz) + abs(record.yaw_rate_rad_s) > 1e-6


def test_dead_mans_switch_then_pilot_takeover(tmp_path: Path) -> None:
    gcs_port = free_udp_port()
    config = app_config(f"sim.gcs_port={gcs_port}", setpoint_log=tmp_path / "sp.csv")

    async def scenario() -> dict[str, Any]:
        out: dict[str, Any] = {}
        async with running_app(config) as (app, _task):
            await wait_until(lambda: app.state == FollowState.FOLLOWING, 30.0, "FOLLOWING")
            await wait_until(
                lambda: (log := vehicle_setpoints(config)) != [] and _moving(log[-1]),
                10.0,
                "a moving setpoint",
            )
            # The control loop hangs (it blocks the event loop for 1.5 s).
            t_block = app.clock()
            app.block_control_loop(1.5)
            await wait_until(lambda: app.state == FollowState.HOLD, 10.0, "HOLD after the trip")
            log = vehicle_setpoints(config)
            zero_after = [
                r.t_monotonic_s for r in log if r.t_monotonic_s > t_block and not _moving(r)
            ]
            out["zero_after_s"] = zero_after[0] - t_block if zero_after else None
            out["moving_late"] = [r for r in log if r.t_monotonic_s > t_block + 0.5 and _moving(r)]
            await wait_until(lambda: _mode(app) == FlightMode.HOLD, 5.0, "the vehicle in Hold")
            out["trips"] = app.deadman.trips

            # The operator engages again; then a pilot's ground station commands Hold.
            async def engage() -> None:
                while not (await app.operator.engage())[0]:
                    await asyncio.sleep(0.2)

            await asyncio.wait_for(engage(), 15.0)
            await wait_until(
                lambda: app.link.telemetry().flight_mode == FlightMode.OFFBOARD,
                5.0,
                "OFFBOARD",
                context=lambda: app_context(app),
            )
            pilot = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs_port}", source_system=255)
            try:
                await asyncio.to_thread(pilot.wait_heartbeat, timeout=10)
                t_pilot = app.clock()
                pilot.mav.command_long_send(1, 1, 176, 0, 1 | 128, 4, 3, 0, 0, 0, 0)
                await wait_until(lambda: app.state == FollowState.HOLD, 5.0, "HOLD on takeover")
                out["takeover_reason"] = app.supervisor.transitions[-1].reason
                out["sending_after_takeover"] = app.step.sending
                await asyncio.sleep(6.0)
                out["late_setpoints"] = [
                    r for r in vehicle_setpoints(config) if r.t_monotonic_s > t_pilot + 5.0
                ]
                out["vehicle_mode"] = _mode(app)
            finally:
                pilot.close()
        return out

    out = asyncio.run(scenario())
    assert out["trips"] == 1
    assert out["zero_after_s"] is not None and out["zero_after_s"] < 0.5, out["zero_after_s"]
    assert out["moving_late"] == [], out["moving_late"][:3]
    assert "took over" in out["takeover_reason"]
    assert out["sending_after_takeover"] is False
    assert out["late_setpoints"] == []
    assert out["vehicle_mode"] == FlightMode.HOLD
