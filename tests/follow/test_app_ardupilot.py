"""The app flying the sim vehicle's ArduCopter personality with the real MAVSDK core:
discovered from the heartbeat (no config flag), health judged from ArduPilot's own reports,
arm and take-off in GUIDED, following with GUIDED velocity targets, a lost target (LOST,
then HOLD as BRAKE), the dead-man's switch (BRAKE), a pilot's takeover (any mode out of
GUIDED), and ``follow run`` with configs/ardupilot-sitl.yaml against ``follow sim-vehicle
--autopilot ardupilot``, which takes off, follows and lands."""

from __future__ import annotations

import asyncio
import json
import math
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from pymavlink import mavutil

from follow.app.sim_vehicle_process import SimVehicleProcess
from follow.core.types import FlightMode, FollowState
from tests.follow.app_harness import (
    REPO_ROOT,
    app_config,
    free_udp_port,
    running_app,
    scenario_path,
    transition_times,
    vehicle_commands,
    vehicle_setpoints,
    visible_truth_box,
    wait_until,
)

pytestmark = [pytest.mark.integration, pytest.mark.slow]

_BODY_NED = 8


def _moving(record: Any) -> bool:
    return math.hypot(record.vx, record.vy, record.vz) + abs(record.yaw_rate_rad_s) > 1e-6


def _modes_entered(config: Any, after_s: float) -> list[str]:
    return [
        r.mode_entered or ""
        for r in vehicle_commands(config)
        if r.mode_entered and r.t_monotonic_s > after_s
    ]


def test_follows_arducopter_loses_the_target_and_yields_to_a_pilot(tmp_path: Path) -> None:
    gcs_port = free_udp_port()
    config = app_config(
        "sim.vehicle_autopilot=ardupilot",
        "sim.vehicle_rc_present=true",  # a pilot can take over in LOITER
        f"sim.gcs_port={gcs_port}",
        "safety.lost_hold_s=1.5",
        setpoint_log=tmp_path / "sp.csv",
        command_log=tmp_path / "cmd.csv",
    )

    async def scenario() -> dict[str, Any]:
        out: dict[str, Any] = {}
        async with running_app(config) as (app, _task):
            assert app.link is not None
            out["autopilot"] = app.link.autopilot
            out["telemetry_autopilot"] = app.link.telemetry().autopilot
            await wait_until(lambda: app.state == FollowState.FOLLOWING, 40.0, "FOLLOWING")
            out["mode_following"] = app.link.telemetry().autopilot_mode
            await asyncio.sleep(8.0)
            out["left_following"] = [
                t for t in app.supervisor.transitions if t.from_state == FollowState.FOLLOWING
            ]
            setpoints = vehicle_setpoints(config)
            out["moving_body"] = sum(1 for r in setpoints if _moving(r) and r.frame == _BODY_NED)

            # The tracker fails on every frame: LOST, then HOLD; the vehicle brakes.
            worker = app.worker
            assert worker is not None
            tracker = worker._tracker
            real_update = tracker.update

            def failing(frame: Any) -> Any:
                raise RuntimeError("injected tracker failure")

            tracker.update = failing  # type: ignore[method-assign]
            t_fail = time.monotonic()
            await wait_until(lambda: app.state == FollowState.HOLD, 10.0, "HOLD after LOST")
            t_hold = time.monotonic()
            out["lost_seen"] = bool(transition_times(app, FollowState.LOST))
            await wait_until(
                lambda: app.link is not None and app.link.telemetry().autopilot_mode == "BRAKE",
                5.0,
                "BRAKE",
            )
            await asyncio.sleep(1.0)
            out["moving_after_hold"] = [
                r for r in vehicle_setpoints(config) if r.t_monotonic_s > t_hold + 0.5
                and _moving(r)
            ]  # fmt: skip
            out["modes_after_fail"] = _modes_entered(config, t_fail)
            tracker.update = real_update  # type: ignore[method-assign]

            # Selected and engaged again from BRAKE; then a pilot's ground station selects
            # LOITER.
            refusals: list[str] = []

            async def select_and_engage() -> None:
                while True:
                    seen = visible_truth_box(app)
                    if seen is not None:
                        frame, box = seen
                        ok, why = await app.operator.select_and_wait(box, frame)
                        for _ in range(25 if ok else 0):  # until the target is confirmed
                            ok, why = await app.operator.engage()
                            if ok:
                                return
                            await asyncio.sleep(0.2)
                        refusals.append(why)
                    await asyncio.sleep(0.3)

            try:
                await asyncio.wait_for(select_and_engage(), 20.0)
            except TimeoutError as exc:
                raise AssertionError(f"not engaged again: {refusals[-3:]}") from exc
            await wait_until(
                lambda: (
                    app.link is not None
                    and app.link.telemetry().autopilot_mode == "GUIDED"
                    and app.state == FollowState.FOLLOWING
                ),
                8.0,
                "GUIDED again",
            )
            # The control loop hangs 1.5 s: the dead-man's switch brakes the copter.
            t_block = time.monotonic()
            app.block_control_loop(1.5)
            await wait_until(lambda: app.deadman.trips > 0, 5.0, "a dead-man trip")
            await wait_until(
                lambda: app.link is not None and app.link.telemetry().autopilot_mode == "BRAKE",
                5.0,
                "BRAKE after the trip",
            )
            out["deadman_moving_late"] = [
                r for r in vehicle_setpoints(config)
                if r.t_monotonic_s > t_block + 1.0 and _moving(r)
            ]  # fmt: skip
            await asyncio.wait_for(select_and_engage(), 20.0)
            await wait_until(
                lambda: app.link is not None and app.link.telemetry().autopilot_mode == "GUIDED"
                and app.state == FollowState.FOLLOWING,
                8.0,
                "GUIDED after the trip",
            )  # fmt: skip
            pilot = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs_port}", source_system=255)
            try:
                await asyncio.to_thread(pilot.wait_heartbeat, timeout=10)
                t_pilot = time.monotonic()
                pilot.mav.command_long_send(1, 1, 176, 0, 1 | 128, 5, 0, 0, 0, 0, 0)  # LOITER
                await wait_until(lambda: app.state == FollowState.HOLD, 5.0, "HOLD on takeover")
                out["takeover_reason"] = app.supervisor.transitions[-1].reason
                t_hold = time.monotonic()
                await asyncio.sleep(7.0)
            finally:
                pilot.close()
            out["api_commands_after_pilot"] = [
                r for r in vehicle_commands(config)
                if r.link == "api" and r.t_monotonic_s > t_pilot and r.is_mode_command
            ]  # fmt: skip
            # The app sends one zero setpoint when it yields; MAVSDK resends the latest at
            # 20 Hz until the heartbeat has shown a mode other than GUIDED for a beat and
            # offboard started over 3 s ago: only zeros after HOLD, and nothing 6 s on.
            out["moving_after_takeover"] = [
                r for r in vehicle_setpoints(config)
                if r.t_monotonic_s > t_hold + 0.1 and _moving(r)
            ]  # fmt: skip
            out["setpoints_late"] = [
                r for r in vehicle_setpoints(config) if r.t_monotonic_s > t_pilot + 6.0
            ]
            out["mode_end"] = app.link.telemetry().autopilot_mode
            out["flight_mode_end"] = app.link.telemetry().flight_mode
        return out

    out = asyncio.run(scenario())
    print(out)
    assert out["autopilot"] == "ardupilot" and out["telemetry_autopilot"] == "ardupilot"
    assert out["mode_following"] == "GUIDED"
    assert out["left_following"] == [], out["left_following"]
    assert out["moving_body"] > 100, out["moving_body"]
    assert out["lost_seen"]
    assert out["moving_after_hold"] == [], out["moving_after_hold"][:3]
    assert out["modes_after_fail"] == ["BRAKE"], out["modes_after_fail"]
    assert out["deadman_moving_late"] == [], out["deadman_moving_late"][:3]
    assert "pilot" in out["takeover_reason"], out["takeover_reason"]
    assert out["api_commands_after_pilot"] == [], out["api_commands_after_pilot"]
    assert out["moving_after_takeover"] == [], out["moving_after_takeover"][:3]
    assert out["setpoints_late"] == [], out["setpoints_late"][:3]
    assert out["mode_end"] == "LOITER" and out["flight_mode_end"] == FlightMode.LOITER


def test_follow_run_with_the_ardupilot_sitl_config(tmp_path: Path) -> None:
    port = free_udp_port()
    commands = tmp_path / "cmd.csv"
    with SimVehicleProcess(
        Path(scenario_path("walking_person")), port, command_log=commands, autopilot="ardupilot"
    ):
        run = subprocess.run(
            [sys.executable, "-m", "follow", "run",
             "--config", str(REPO_ROOT / "configs" / "ardupilot-sitl.yaml"),
             "--set", f"flight.url=udpin://127.0.0.1:{port}",
             "--set", "tracker.type=oracle", "--set", "mqtt.enabled=false",
             "--set", "recorder.enabled=false",
             "--duration", "25", "--out", str(tmp_path / "run"), "--no-status", "--no-video"],
            capture_output=True, text=True, timeout=200, cwd=tmp_path,
        )  # fmt: skip
    assert run.returncode == 0, run.stderr[-3000:]
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    print({k: summary.get(k) for k in (
        "distance_error_rms_m", "steady_state_distance_error_rms_m", "settle_time_s",
        "max_speed_m_s", "max_distance_to_target_m", "engage_fall_back_m",
        "target_in_central_30pct_share", "setpoint_rate_hz", "state_durations_s")})  # fmt: skip
    assert summary["state_durations_s"]["FOLLOWING"] > 20.0, summary["state_durations_s"]
    assert summary["steady_state_distance_error_rms_m"] < 0.5, summary
    assert summary["target_in_central_30pct_share"] >= 0.95, summary
    assert summary["max_speed_m_s"] <= 5.0 + 0.5, summary
    assert not summary.get("faults"), summary.get("faults")
    modes = [r.mode_entered for r in _read_commands(commands) if r.mode_entered]
    assert modes[:2] == ["STABILIZE", "GUIDED"], modes  # take-off in GUIDED
    assert modes[-1] == "LAND", modes  # landed at the end (land_on_exit)


def _read_commands(path: Path) -> list[Any]:
    from sim.autopilot import read_command_log

    return read_command_log(path)
