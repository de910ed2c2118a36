"""The control-path defects of the safety review, flown with the real parts: the sim
vehicle process over UDP, the real MAVSDK core, and a pymavlink ground station on the
vehicle's second link. Each is judged where the vehicle receives it."""

from __future__ import annotations

import asyncio
import math
from pathlib import Path
from typing import Any

import pytest
from pymavlink import mavutil

from follow.core.types import FlightMode, FollowState
from follow.flight_link import FlightLinkCommandError
from tests.follow.app_harness import (
    app_config,
    free_udp_port,
    new_values,
    rate_and_largest_gap,
    running_app,
    vehicle_commands,
    vehicle_setpoints,
    wait_until,
)

pytestmark = [pytest.mark.integration, pytest.mark.slow]

_LOCAL_POSITION_NED = 32
_SET_MESSAGE_INTERVAL = 511
_DO_SET_MODE = 176
_PX4_MODES = {"RTL": (4, 5), "POSCTL": (3, 0)}


def _moving(r: Any) -> bool:
    return math.hypot(r.vx, r.vy, r.vz) + abs(r.yaw_rate_rad_s) > 1e-6


def _ground_station(port: int) -> Any:
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255)
    gcs.wait_heartbeat(timeout=10)
    return gcs


async def _following(app: Any) -> None:
    await wait_until(lambda: app.state == FollowState.FOLLOWING, 40.0, "FOLLOWING")
    await wait_until(lambda: app.link.telemetry().flight_mode == FlightMode.OFFBOARD, 5, "OFFB")
    await asyncio.sleep(1.5)  # the controller is closing in: setpoints move


def test_frozen_position_stream_ends_following_with_zero_then_hold(tmp_path: Path) -> None:
    gcs_port = free_udp_port()
    config = app_config(
        f"sim.gcs_port={gcs_port}",
        "safety.telemetry_timeout_s=1.0",
        setpoint_log=tmp_path / "sp.csv",
        command_log=tmp_path / "cmd.csv",
    )

    async def scenario() -> dict[str, Any]:
        async with running_app(config) as (app, _task):
            await _following(app)
            gcs = await asyncio.to_thread(_ground_station, gcs_port)
            try:
                # The vehicle stops sending its position; heartbeats (mode, armed) go on.
                t_freeze = app.clock()
                gcs.mav.command_long_send(
                    1, 1, _SET_MESSAGE_INTERVAL, 0, _LOCAL_POSITION_NED, -1, 0, 0, 0, 0, 0
                )
                await wait_until(lambda: app.state != FollowState.FOLLOWING, 5.0, "not FOLLOWING")
                t_end = app.clock()
                await wait_until(lambda: app.state == FollowState.HOLD, 2.0, "HOLD")
                reason = app.supervisor.transitions[-1].reason
                published = app.state_dict()["state"]
                connected = app.link.telemetry().connected
                await wait_until(
                    lambda: app.link.telemetry().flight_mode == FlightMode.HOLD, 5.0, "Hold mode"
                )
            finally:
                gcs.close()
            return {"t_freeze": t_freeze, "t_end": t_end, "reason": reason,
                    "published": published, "connected": connected}  # fmt: skip

    out = asyncio.run(scenario())
    assert out["connected"], "heartbeats kept the link connected"
    # The last position arrived at most one stream period before the freeze command.
    assert out["t_end"] - out["t_freeze"] <= config.safety.telemetry_timeout_s + 0.5, out
    assert out["reason"].startswith("telemetry stale"), out["reason"]
    assert out["published"] == "HOLD"
    late = [r for r in vehicle_setpoints(config) if r.t_monotonic_s > out["t_end"] + 0.3]
    assert not any(_moving(r) for r in late), [r for r in late if _moving(r)][:3]
    holds = [
        c
        for c in vehicle_commands(config)
        if c.link == "api" and c.command == _DO_SET_MODE and c.t_monotonic_s > out["t_freeze"]
    ]
    assert holds and (int(holds[0].param2), int(holds[0].param3)) == (4, 3), holds


def test_a_tick_that_raises_every_cycle_stops_the_vehicle(tmp_path: Path) -> None:
    config = app_config(setpoint_log=tmp_path / "sp.csv")

    async def scenario() -> dict[str, Any]:
        async with running_app(config) as (app, _task):
            await _following(app)
            assert any(_moving(r) for r in vehicle_setpoints(config)[-10:])

            def broken(*args: Any, **kwargs: Any) -> Any:
                raise RuntimeError("controller bug")

            t_fail = app.clock()
            app.controller.step = broken  # every tick now raises before its setpoint
            await wait_until(lambda: app.state == FollowState.HOLD, 5.0, "HOLD")
            await wait_until(
                lambda: app.link.telemetry().flight_mode == FlightMode.HOLD, 5.0, "Hold mode"
            )
            await asyncio.sleep(0.5)
            return {"t_fail": t_fail, "trips": app.deadman.trips, "faults": list(app.faults),
                    "reason": app.supervisor.transitions[-1].reason,
                    "mode": app.link.telemetry().flight_mode}  # fmt: skip

    out = asyncio.run(scenario())
    log = vehicle_setpoints(config)
    after = [r for r in log if r.t_monotonic_s > out["t_fail"]]
    first_zero = next((r.t_monotonic_s for r in after if not _moving(r)), None)
    deadline_s = config.safety.watchdog_deadline_s + 1.0 / config.flight.setpoint_hz
    assert first_zero is not None and first_zero - out["t_fail"] <= deadline_s + 0.25, (
        first_zero and first_zero - out["t_fail"]
    )
    assert not any(_moving(r) for r in after if r.t_monotonic_s > out["t_fail"] + deadline_s + 0.3)
    assert out["trips"] == 1 and out["reason"] == "control loop missed its deadline"
    assert any("controller bug" in f for f in out["faults"])
    assert out["mode"] == FlightMode.HOLD


def test_a_failed_emergency_stop_still_holds_and_is_a_published_fault(tmp_path: Path) -> None:
    config = app_config(setpoint_log=tmp_path / "sp.csv")

    async def scenario() -> dict[str, Any]:
        async with running_app(config) as (app, _task):
            await _following(app)

            def refused() -> str:
                raise FlightLinkCommandError("emergency_hold", "DENIED", "test: link refuses")

            app.link.emergency_stop = refused
            app.block_control_loop(1.0)
            await wait_until(lambda: app.state == FollowState.HOLD, 10.0, "HOLD after the trip")
            state = app.state_dict()
            await wait_until(
                lambda: app.link.telemetry().flight_mode == FlightMode.HOLD, 5.0, "Hold mode"
            )
            return {"state": state, "trips": app.deadman.trips}

    out = asyncio.run(scenario())
    assert out["trips"] == 1
    assert out["state"]["state"] == "HOLD"
    assert any("emergency stop failed" in f for f in out["state"]["faults"]), out["state"]
    assert out["state"]["sending_setpoints"] is False


@pytest.mark.parametrize("pilot_mode", ["RTL", "POSCTL"])
def test_after_a_pilot_takeover_shutdown_commands_no_mode(tmp_path: Path, pilot_mode: str) -> None:
    gcs_port = free_udp_port()
    config = app_config(
        f"sim.gcs_port={gcs_port}",
        "flight.land_on_exit=true",  # the app would land at shutdown: it must not here
        "sim.vehicle_rc_present=true",  # a pilot with sticks: POSCTL is available
        setpoint_log=tmp_path / "sp.csv",
        command_log=tmp_path / "cmd.csv",
    )
    main, sub = _PX4_MODES[pilot_mode]

    async def scenario() -> dict[str, Any]:
        gcs = None
        async with running_app(config) as (app, _task):
            await _following(app)
            gcs = await asyncio.to_thread(_ground_station, gcs_port)
            t_pilot = app.clock()
            gcs.mav.command_long_send(1, 1, _DO_SET_MODE, 0, 1 | 128, main, sub, 0, 0, 0, 0)
            await wait_until(lambda: app.state == FollowState.HOLD, 5.0, "HOLD on takeover")
            reason = app.supervisor.transitions[-1].reason
            t_takeover = app.supervisor.transitions[-1].t_s
            await asyncio.sleep(0.5)
        # running_app has shut the app down (land_on_exit) and closed the flight link.
        await asyncio.sleep(0.5)
        if gcs is not None:
            gcs.close()
        return {"t_pilot": t_pilot, "reason": reason, "t_takeover": t_takeover}

    out = asyncio.run(scenario())
    assert "took over" in out["reason"]
    commands = vehicle_commands(config)
    pilot = [c for c in commands if c.link == "gcs" and c.command == _DO_SET_MODE]
    assert pilot and pilot[-1].result == 0, commands[-5:]  # the vehicle took the pilot's mode
    from_app = [
        c
        for c in commands
        if c.link == "api" and c.is_mode_command and c.t_monotonic_s > out["t_pilot"]
    ]
    assert from_app == [], from_app
    # Once the app has seen the takeover (the mode shows in a heartbeat up to ~1.5 s after
    # the pilot's switch), whatever still reaches the vehicle is zero.
    late = [r for r in vehicle_setpoints(config) if r.t_monotonic_s > out["t_takeover"] + 0.3]
    assert not any(_moving(r) for r in late), [r for r in late if _moving(r)][:3]


def test_setpoints_carry_new_values_at_the_configured_rate(tmp_path: Path) -> None:
    # MAVSDK alone resends the last setpoint at ~20 Hz; new values at the configured rate
    # can only come from the app's loop.
    config = app_config(setpoint_log=tmp_path / "sp.csv")

    async def scenario() -> tuple[float, float, dict[str, Any]]:
        async with running_app(config) as (app, _task):
            await _following(app)
            t0 = app.clock()
            await asyncio.sleep(6.0)
            t1 = app.clock()
            summary = app.metrics.summary(t1 - app._start_s)
        return t0, t1, summary

    t0, t1, summary = asyncio.run(scenario())
    window = [r for r in vehicle_setpoints(config) if t0 < r.t_monotonic_s < t1]
    rate_hz, gap_ms = rate_and_largest_gap([r.t_monotonic_s for r in new_values(window)])
    hz = config.flight.setpoint_hz
    assert rate_hz >= 0.7 * hz, (rate_hz, hz)  # a stall, not a figure (bench/)
    assert gap_ms < 200.0, gap_ms
    assert summary["setpoint_rate_hz"] >= 0.9 * hz, summary
