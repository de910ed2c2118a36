"""The operator's view and the broker-loss policy, with the app, the sim vehicle process,
the real MAVSDK core and a real mosquitto."""

from __future__ import annotations

import asyncio
import base64
import json
from pathlib import Path
from typing import Any

import aiomqtt
import cv2
import numpy as np
import pytest

from follow.core.types import FollowState
from tests.follow.app_harness import app_config, running_app, wait_for_state, wait_until

pytestmark = [pytest.mark.integration, pytest.mark.slow]


def test_preview_then_hold_while_the_broker_is_gone(mosquitto: Any, tmp_path: Path) -> None:
    config = app_config(
        "mqtt.preview_hz=2",
        "mqtt.preview_width_px=200",
        "mqtt.on_broker_lost=hold",
        mqtt_port=mosquitto.port,
    )
    base = f"{config.mqtt.prefix}/{config.vehicle_id}"

    async def scenario() -> dict[str, Any]:
        async with running_app(config) as (app, _task):
            await wait_for_state(app, FollowState.FOLLOWING, 60.0)
            previews: list[dict[str, Any]] = []
            async with aiomqtt.Client("127.0.0.1", mosquitto.port) as client:
                await client.subscribe(f"{base}/preview", qos=0)

                async def collect() -> None:
                    async for message in client.messages:
                        previews.append(json.loads(bytes(message.payload)))

                listener = asyncio.create_task(collect())
                await wait_until(lambda: len(previews) >= 2, 10.0, "two previews")
                listener.cancel()
            assert app.state == FollowState.FOLLOWING
            await asyncio.to_thread(mosquitto.stop)
            await wait_until(lambda: not app.mqtt.connected, 10.0, "broker loss noticed")
            await wait_until(lambda: app.state == FollowState.HOLD, 5.0, "HOLD")
            held = [t.reason for t in app.supervisor.transitions if t.to_state == FollowState.HOLD]
            await wait_until(
                lambda: app.link.telemetry().flight_mode.value == "HOLD", 10.0, "vehicle in Hold"
            )
            await asyncio.to_thread(mosquitto.start)
            await wait_until(lambda: app.mqtt.connected, 30.0, "reconnect")
            async with aiomqtt.Client("127.0.0.1", mosquitto.port) as client:
                await client.subscribe(f"{base}/state", qos=1)
                async with asyncio.timeout(10.0):
                    async for message in client.messages:
                        state = json.loads(bytes(message.payload))
                        break
            return {"previews": previews, "held": held, "state": state, "app": app}

    result = asyncio.run(scenario())
    first = result["previews"][0]
    jpeg = np.frombuffer(base64.b64decode(first["jpeg_b64"]), np.uint8)
    image = cv2.imdecode(jpeg, cv2.IMREAD_COLOR)
    assert image is not None and image.shape[1] == 200
    assert image.shape[0] == round(200 * first["height_px"] / first["width_px"])
    assert first["width_px"] > 200  # the full frame's size, for selecting on it
    assert result["held"] == ["MQTT broker lost"], result["held"]
    assert result["state"]["state"] == FollowState.HOLD.value
    # Nothing re-engages by itself when the broker comes back.
    assert result["app"].state == FollowState.HOLD
