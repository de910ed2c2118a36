"""The app pointing the sim vehicle's gimbal through the real MAVSDK core's Gimbal plugin,
against both personalities: control taken on engage, the target centred, control released
on disengage and taken again, another controller (a ground station on the vehicle's GCS
link) yielded to and not fought, engage refused while it holds the gimbal, and a gimbal
that stops reporting: zero command and HOLD within 1 s, control released."""

from __future__ import annotations

import asyncio
import time
from typing import Any

import pytest
from pymavlink import mavutil

from follow.core.types import GIMBAL_APP_CONTROLS, FollowState
from tests.follow.app_harness import (
    app_config,
    app_context,
    free_udp_port,
    running_app,
    scenario_path,
    wait_until,
)

pytestmark = [pytest.mark.integration, pytest.mark.slow, pytest.mark.timeout(240)]

_GCS = "system 255 component 190"


class _GroundStation:
    """A pymavlink ground station on the vehicle's GCS link: takes and releases the
    gimbal and sets the sim's parameters."""

    def __init__(self, port: int, autopilot: str) -> None:
        self.bytewise = autopilot == "px4"  # PX4 packs an int's bits; ArduPilot sends floats
        self.mav = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}", source_system=255, source_component=190
        )
        self.mav.wait_heartbeat(timeout=10)

    def configure_gimbal(self, primary: int) -> None:
        """DO_GIMBAL_MANAGER_CONFIGURE: -2 take primary control, -3 release it."""
        for _ in range(3):  # UDP: said thrice, the manager acknowledges each
            self.mav.mav.command_long_send(
                1, 1, mavutil.mavlink.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE, 0,
                primary, primary, -1, -1, 0, 0, 0,
            )  # fmt: skip

    def set_param(self, name: str, value: int) -> None:
        from sim.autopilot.params import encode_param_value

        kind = mavutil.mavlink.MAV_PARAM_TYPE_INT32
        raw = encode_param_value(value, self.bytewise)
        for _ in range(3):
            self.mav.mav.param_set_send(1, 1, name.encode(), raw, kind)

    def close(self) -> None:
        self.mav.close()


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_the_app_points_releases_yields_and_holds_on_a_silent_gimbal(autopilot: str) -> None:
    gcs_port = free_udp_port()
    config = app_config(
        f"sim.vehicle_autopilot={autopilot}",
        f"sim.scenario={scenario_path('walking_person_gimbal')}",
        "gimbal.enabled=true",
        f"sim.gcs_port={gcs_port}",
        "flight.takeoff_alt_m=5",
    )

    async def scenario() -> dict[str, Any]:
        out: dict[str, Any] = {}
        async with running_app(config) as (app, _task):
            link, step, operator = app.link, app.step, app.operator
            assert link is not None and operator is not None

            def controller() -> str:
                return link.telemetry().gimbal_controller  # type: ignore[union-attr]

            def ctx() -> str:
                tel = link.telemetry()  # type: ignore[union-attr]
                age_s = time.monotonic() - tel.t_gimbal_s
                return (
                    f"{app_context(app)}; gimbal {controller()!r}, pointing "
                    f"{step.gimbal_pointing}, its attitude {age_s:.2f} s old"
                )

            await wait_until(lambda: app.state == FollowState.FOLLOWING, 40.0, "FOLLOWING")
            await wait_until(
                lambda: controller() == GIMBAL_APP_CONTROLS, 3.0, "control", context=ctx
            )
            out["pointing"] = step.gimbal_pointing
            await asyncio.sleep(8.0)  # follow
            m = app.metrics
            out["centred_y"] = m.following_centred_y / max(m.following_frames, 1)
            tel, estimate = link.telemetry(), step.estimate
            assert estimate is not None
            out["pitch_off_los_deg"] = abs(tel.gimbal_pitch_deg - estimate.los_pitch_deg)

            # Release on disengage, take again on engage.
            await operator.disengage()
            await wait_until(lambda: controller() == "", 3.0, "released", context=ctx)
            out["released_pointing"] = step.gimbal_pointing
            await wait_until(lambda: operator.engage_blocker() is None, 5.0, "engageable",
                             context=ctx)  # fmt: skip
            ok, reason = await operator.engage()
            assert ok, reason
            await wait_until(
                lambda: controller() == GIMBAL_APP_CONTROLS, 3.0, "retaken", context=ctx
            )

            # A ground station takes the gimbal: the app yields and does not take it back.
            gcs = await asyncio.to_thread(_GroundStation, gcs_port, autopilot)
            try:
                await asyncio.to_thread(gcs.configure_gimbal, -2)
                await wait_until(
                    lambda: controller() == _GCS, 3.0, "the GCS in control", context=ctx
                )
                await wait_until(lambda: not step.gimbal_pointing, 1.0, "yielded", context=ctx)
                await asyncio.sleep(2.0)
                out["after_yield"] = (controller(), app.state, step.gimbal_pointing)
                await operator.disengage()
                out["refused"] = await operator.engage()
                await asyncio.to_thread(gcs.configure_gimbal, -3)
                await wait_until(lambda: controller() == "", 3.0, "the GCS released", context=ctx)
                await wait_until(lambda: operator.engage_blocker() is None, 5.0, "engageable",
                                 context=ctx)  # fmt: skip
                ok, reason = await operator.engage()
                assert ok, reason
                await wait_until(lambda: controller() == GIMBAL_APP_CONTROLS, 3.0, "taken",
                                 context=ctx)  # fmt: skip
                await asyncio.sleep(1.0)

                # The gimbal stops reporting: zero and HOLD within 1 s.
                await asyncio.to_thread(gcs.set_param, "SIM_GIMBAL_FAIL", 1)
                failed_s = time.monotonic()
                held_s = await wait_until(lambda: app.state == FollowState.HOLD, 3.0, "HOLD",
                                          context=ctx)  # fmt: skip
                out["hold_after_s"] = held_s - failed_s
                out["hold_reason"] = app.supervisor.transitions[-1].reason
                await asyncio.sleep(0.3)
                out["command_after_hold"] = step.command
                out["gimbal_after_hold"] = (step.gimbal_pointing, step.gimbal_command)
            finally:
                await asyncio.to_thread(gcs.close)
        return out

    out = asyncio.run(scenario())
    print(out)
    assert out["pointing"] is True
    # From engage on, the first half second the gimbal turns from where it stood.
    assert out["centred_y"] >= 0.9, out
    assert out["pitch_off_los_deg"] < 3.0, out
    assert out["released_pointing"] is False
    assert out["after_yield"] == (_GCS, FollowState.FOLLOWING, False), out
    accepted, reason = out["refused"]
    assert not accepted and _GCS in reason, out
    assert out["hold_after_s"] <= 1.0, out
    assert "gimbal stopped reporting" in out["hold_reason"], out
    assert out["command_after_hold"].is_zero, out
    assert out["gimbal_after_hold"][0] is False, out
