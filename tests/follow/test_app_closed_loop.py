"""The app in closed loop with the real parts: the sim vehicle over UDP, the real MAVSDK
core, a real mosquitto and a plain MQTT client as the operator."""

from __future__ import annotations

import asyncio
import itertools
import json
import math
import time
from pathlib import Path
from typing import Any

import aiomqtt
import pytest

from follow.core.types import FollowState
from tests.follow.app_harness import (
    app_config,
    command_payload,
    new_values,
    rate_and_largest_gap,
    running_app,
    scenario_path,
    transition_times,
    vehicle_setpoints,
    visible_truth_box,
    wait_until,
)

pytestmark = [pytest.mark.integration, pytest.mark.slow]

FOLLOW_S = 32.0


class Operator:
    """A plain MQTT client that sends commands and collects replies by request id."""

    def __init__(self, client: aiomqtt.Client, base: str) -> None:
        self.client = client
        self.base = base
        self.replies: dict[str, dict[str, Any]] = {}
        self.availability: list[str] = []
        self._n = 0

    async def listen(self) -> None:
        async for message in self.client.messages:
            body = json.loads(bytes(message.payload))
            if message.topic.matches(f"{self.base}/reply"):
                self.replies[str(body.get("request_id"))] = body
            elif message.topic.matches(f"{self.base}/availability"):
                self.availability.append(body["status"])

    async def send(self, name: str, raw: bytes | None = None, **fields: Any) -> dict[str, Any]:
        self._n += 1
        rid = f"r{self._n}"
        payload = raw if raw is not None else command_payload(rid, **fields)
        await self.client.publish(f"{self.base}/cmd/{name}", payload, qos=1)
        await wait_until(lambda: rid in self.replies, 10.0, f"reply to {name} {rid}")
        return self.replies[rid]


def _max_gap_ms(times: list[float]) -> float:
    return max((b - a) * 1000.0 for a, b in itertools.pairwise(times))


def test_follow_walking_person_selected_over_mqtt(mosquitto: Any, tmp_path: Path) -> None:
    config = app_config(
        "sim.select_target=false", setpoint_log=tmp_path / "sp.csv", mqtt_port=mosquitto.port
    )
    base = f"{config.mqtt.prefix}/{config.vehicle_id}"

    async def scenario() -> dict[str, Any]:
        async with running_app(config) as (app, _task):
            async with aiomqtt.Client("127.0.0.1", mosquitto.port) as client:
                await client.subscribe(f"{base}/reply", qos=1)
                await client.subscribe(f"{base}/availability", qos=1)
                op = Operator(client, base)
                listener = asyncio.create_task(op.listen())
                await wait_until(lambda: visible_truth_box(app) is not None, 20.0, "target")
                seen = visible_truth_box(app)
                assert seen is not None
                frame, box = seen
                reply = await op.send(
                    "select", box_px=list(box), frame_ts=app.mqtt.frame_ts_of(frame.t_capture_s)
                )
                assert reply["status"] == "accepted", reply
                assert app.state == FollowState.TRACKING

                async def engaged() -> dict[str, Any]:
                    while True:
                        r = await op.send("engage")
                        if r["status"] == "accepted":
                            return r
                        await asyncio.sleep(0.2)

                await asyncio.wait_for(engaged(), 10.0)
                t_engaged = time.monotonic()
                await asyncio.sleep(FOLLOW_S)
                assert app.state == FollowState.FOLLOWING, app.supervisor.transitions[-1]

                # Bad input while following: answered with a reason, no state change.
                bad = [
                    ("select", b"{not json"),
                    ("engage", json.dumps({"v": 1}).encode()),
                    ("set", command_payload("x1", params={"yaw.kp_per_s": "fast"})),
                    ("set", command_payload("x2", params={"follow_distance_m": 1000.0})),
                    ("warp", command_payload("x3")),
                ]
                for name, payload in bad:
                    before = len(app.supervisor.transitions)
                    await client.publish(f"{base}/cmd/{name}", payload, qos=1)
                    await asyncio.sleep(0.3)
                    assert app.state == FollowState.FOLLOWING
                    assert len(app.supervisor.transitions) == before
                reply = await op.send("set", params={"follow_distance_m": 1000.0})
                assert reply["status"] == "rejected" and "follow_distance_m" in reply["reason"]
                assert (
                    app.controller.config.follow_distance_m == config.controller.follow_distance_m
                )
                reply = await op.send("select", box_px=[10, 10, 40, 40])
                assert reply["status"] == "rejected" and "disengage" in reply["reason"]

                # The broker goes away and comes back: the app republishes availability.
                op.availability.clear()
                await asyncio.to_thread(mosquitto.restart)
                listener.cancel()
            async with aiomqtt.Client("127.0.0.1", mosquitto.port) as client2:
                await client2.subscribe(f"{base}/availability", qos=1)
                op2 = Operator(client2, base)
                listener2 = asyncio.create_task(op2.listen())
                await wait_until(lambda: "online" in op2.availability, 30.0, "availability")
                # The app marks itself connected once its own publish is acknowledged, which
                # can come a moment after a subscriber already holds the message.
                await wait_until(lambda: app.mqtt.connected, 5.0, "app connected")
                listener2.cancel()
            log = vehicle_setpoints(config)
            window = [r for r in log if t_engaged + 0.5 < r.t_monotonic_s < t_engaged + FOLLOW_S]
            following = [r.t_monotonic_s for r in window]
            fresh_hz, _ = rate_and_largest_gap([r.t_monotonic_s for r in new_values(window)])
            return {"gap_ms": _max_gap_ms(following), "fresh_hz": fresh_hz, "app": app}

    result = asyncio.run(scenario())
    app = result["app"]
    summary = app._finish()
    # New setpoint values at the configured rate can only come from the app: MAVSDK's own
    # resend (about 20 Hz) repeats the last value bit for bit.
    # Bounds that catch a stalled stream, loose enough for a test beside other tests on two
    # cores; the figures themselves come from bench/control_under_load.py.
    assert result["fresh_hz"] >= 0.7 * config.flight.setpoint_hz, result["fresh_hz"]
    assert result["gap_ms"] < 200.0, result["gap_ms"]
    assert summary["distance_error_rms_m"] < 1.5, summary
    assert summary["target_in_central_30pct_share"] >= 0.95, summary
    # The app's own send rate (the summary counts the app's sends, not MAVSDK's resends).
    assert summary["setpoint_rate_hz"] > 0.9 * config.flight.setpoint_hz


def test_long_occlusion_loses_then_holds_without_motion_commands(tmp_path: Path) -> None:
    config = app_config(
        f"sim.scenario={scenario_path('runner_occlusion')}",
        "safety.lost_hold_s=1.5",
        setpoint_log=tmp_path / "sp.csv",
    )

    async def scenario() -> tuple[Any, float, float]:
        async with running_app(config) as (app, _task):
            await wait_until(lambda: bool(transition_times(app, FollowState.LOST)), 60.0, "LOST")
            await wait_until(lambda: bool(transition_times(app, FollowState.HOLD)), 5.0, "HOLD")
            t_lost = transition_times(app, FollowState.LOST)[0]
            t_hold = transition_times(app, FollowState.HOLD)[0]
            await asyncio.sleep(1.0)
            return app, t_lost, t_hold

    _app, t_lost, t_hold = asyncio.run(scenario())
    assert t_hold - t_lost <= config.safety.lost_hold_s + 0.5
    moving = [
        r
        for r in vehicle_setpoints(config)
        if t_lost + 0.1 < r.t_monotonic_s < t_hold
        and math.hypot(r.vx, r.vy, r.vz) + abs(r.yaw_rate_rad_s) > 0.0
    ]
    assert moving == [], moving[:3]
    assert [r for r in vehicle_setpoints(config) if r.t_monotonic_s > t_hold + 3.5] == []
