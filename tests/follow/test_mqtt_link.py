"""Integration tests of MqttLink through a real mosquitto on a free loopback port."""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import socket
import subprocess
import sys
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

import aiomqtt
import pytest

from follow.mqtt import (
    CommandErrorKind,
    EngageCommand,
    MqttLink,
    MqttSettings,
    SelectCommand,
    SetCommand,
)
from tests.follow.mosquitto import MosquittoBroker, TlsFiles
from tests.follow.test_mqtt_commands import BAD_INPUTS

pytestmark = [pytest.mark.integration, pytest.mark.timeout(120)]

REPO_ROOT = Path(__file__).resolve().parents[2]
TIMEOUT_S = 10.0


def _settings(broker: MosquittoBroker, **kw: Any) -> MqttSettings:
    values: dict[str, Any] = {
        "port": broker.port,
        "prefix": "test",
        "vehicle_id": "v1",
        "backoff_initial_s": 0.05,
        "backoff_max_s": 0.5,
    }
    values.update(kw)
    return MqttSettings(**values)


@asynccontextmanager
async def _operator(broker: MosquittoBroker, **kw: Any) -> AsyncIterator[aiomqtt.Client]:
    async with aiomqtt.Client(
        "127.0.0.1",
        broker.port,
        protocol=aiomqtt.ProtocolVersion.V5,
        socket_options=((socket.IPPROTO_TCP, socket.TCP_NODELAY, 1),),
        **kw,
    ) as client:
        yield client


async def _next_json(client: aiomqtt.Client, topic: str) -> dict[str, Any]:
    async def first() -> dict[str, Any]:
        async for message in client.messages:
            if str(message.topic) == topic and message.payload:
                assert isinstance(message.payload, bytes)
                return dict(json.loads(message.payload))
        raise AssertionError("message stream ended")

    return await asyncio.wait_for(first(), TIMEOUT_S)


async def _wait_for(predicate: Callable[[], bool], timeout_s: float = TIMEOUT_S) -> None:
    deadline = asyncio.get_running_loop().time() + timeout_s
    while not predicate():
        if asyncio.get_running_loop().time() > deadline:
            raise AssertionError("condition not met in time")
        await asyncio.sleep(0.01)


def test_commands_replies_state_and_availability(mosquitto: MosquittoBroker) -> None:
    async def scenario() -> None:
        async with _operator(mosquitto) as op, MqttLink(_settings(mosquitto)) as link:
            assert await link.wait_connected(TIMEOUT_S)
            topics = link.topics
            await op.subscribe(topics.availability)
            availability = await _next_json(op, topics.availability)
            assert availability["status"] == "online" and availability["v"] == 1

            await op.subscribe(topics.reply)
            await op.publish(
                topics.command("select"),
                json.dumps({"v": 1, "request_id": "s1", "box_norm": [0.1, 0.2, 0.3, 0.4]}),
            )
            cmd = await link.next_command(TIMEOUT_S)
            assert isinstance(cmd, SelectCommand) and cmd.request_id == "s1"
            assert await link.accept(cmd)
            reply = await _next_json(op, topics.reply)
            assert reply == {**reply, "request_id": "s1", "status": "accepted", "reason": None}

            await op.publish(topics.command("engage"), json.dumps({"v": 1, "request_id": "e1"}))
            engage = await link.next_command(TIMEOUT_S)
            assert isinstance(engage, EngageCommand)
            assert await link.reject(engage, "no confirmed target")
            reply = await _next_json(op, topics.reply)
            assert reply["status"] == "rejected" and reply["reason"] == "no confirmed target"

            assert await link.publish_state(
                {"state": "TRACKING", "score": 0.9, "box": (1, 2, 3, 4)}
            )
        # A fresh client sees the retained state and the clean "offline".
        async with _operator(mosquitto) as late:
            await late.subscribe(topics.state)
            state = await _next_json(late, topics.state)
            assert state["state"] == "TRACKING" and state["box"] == [1, 2, 3, 4] and state["v"] == 1
            await late.subscribe(topics.availability)
            assert (await _next_json(late, topics.availability))["status"] == "offline"

    asyncio.run(scenario())


def test_every_bad_command_gets_a_reply_naming_the_fault(mosquitto: MosquittoBroker) -> None:
    async def scenario() -> None:
        settings = _settings(mosquitto, max_payload_bytes=1_000_000)
        async with _operator(mosquitto) as op, MqttLink(settings, clock_s=lambda: 1e6) as link:
            assert await link.wait_connected(TIMEOUT_S)
            await op.subscribe(link.topics.reply)
            for case, suffix, payload, retained, kind, word in BAD_INPUTS:
                await op.publish(link.topics.command(suffix), payload, qos=1, retain=retained)
                reply = await _next_json(op, link.topics.reply)
                assert reply["status"] == "rejected", case
                assert reply["error"] == kind.value, (case, reply)
                assert word in reply["reason"], (case, reply)
                if retained:  # clear it from the broker
                    await op.publish(link.topics.command(suffix), b"", qos=1, retain=True)
            assert link.pending_commands() == 0
            assert link.stats.commands_accepted_by_bus == 0
            assert link.stats.commands_rejected_by_bus == len(BAD_INPUTS)

    asyncio.run(scenario())


def test_oversized_and_retained_at_subscribe(mosquitto: MosquittoBroker) -> None:
    async def scenario() -> None:
        settings = _settings(mosquitto, max_payload_bytes=256)
        async with _operator(mosquitto) as op:
            topics = MqttLink(settings).topics
            # Stored on the broker before the link subscribes.
            await op.publish(
                topics.command("engage"), json.dumps({"v": 1, "request_id": "old"}), retain=True
            )
            await op.subscribe(topics.reply)
            async with MqttLink(settings) as link:
                reply = await _next_json(op, topics.reply)
                assert reply["request_id"] == "old" and reply["error"] == "retained"
                big = json.dumps({"v": 1, "request_id": "big", "pad": "x" * 300})
                await op.publish(topics.command("select"), big)
                reply = await _next_json(op, topics.reply)
                assert reply["error"] == CommandErrorKind.OVERSIZED.value
                assert "256" in reply["reason"]
                assert link.pending_commands() == 0
            await op.publish(topics.command("engage"), b"", retain=True)

    asyncio.run(scenario())


def test_set_validator_rejects_by_name_and_bound(mosquitto: MosquittoBroker) -> None:
    def validate(params: dict[str, Any]) -> str | None:
        for name, value in params.items():
            if name == "crash.me":
                raise KeyError(name)
            if name != "follow.distance_m":
                return f"unknown parameter {name}"
            if not 2.0 <= value <= 30.0:
                return f"{name} must be within 2..30 m"
        return None

    async def scenario() -> None:
        async with (
            _operator(mosquitto) as op,
            MqttLink(_settings(mosquitto), validate_set=validate) as link,
        ):
            assert await link.wait_connected(TIMEOUT_S)
            await op.subscribe(link.topics.reply)
            topic = link.topics.command("set")
            for rid, params, reason in (
                ("a", {"follow.distance_m": 50}, "within 2..30"),
                ("b", {"gain.kp": 1}, "unknown parameter gain.kp"),
            ):
                await op.publish(topic, json.dumps({"v": 1, "request_id": rid, "params": params}))
                reply = await _next_json(op, link.topics.reply)
                assert reply["request_id"] == rid and reply["status"] == "rejected"
                assert reason in reply["reason"]
            assert link.pending_commands() == 0
            await op.publish(
                topic, json.dumps({"v": 1, "request_id": "boom", "params": {"crash.me": 1}})
            )
            reply = await _next_json(op, link.topics.reply)
            assert reply["request_id"] == "boom" and "could not be checked" in reply["reason"]
            await op.publish(
                topic, json.dumps({"v": 1, "request_id": "c", "params": {"follow.distance_m": 9}})
            )
            cmd = await link.next_command(TIMEOUT_S)
            assert isinstance(cmd, SetCommand) and cmd.as_dict() == {"follow.distance_m": 9.0}

    asyncio.run(scenario())


def test_broker_restart_reconnects_and_republishes_online(mosquitto: MosquittoBroker) -> None:
    changes: list[bool] = []

    async def scenario() -> None:
        async with MqttLink(_settings(mosquitto), on_connection_change=changes.append) as link:
            assert await link.wait_connected(TIMEOUT_S)
            await link.publish_state({"state": "FOLLOWING"})
            await asyncio.to_thread(mosquitto.stop)
            assert await link.wait_disconnected(TIMEOUT_S)
            assert not await link.publish_state({"state": "FOLLOWING"})  # dropped, not raised
            await asyncio.to_thread(mosquitto.restart)
            assert await link.wait_connected(TIMEOUT_S)
            async with _operator(mosquitto) as op:
                await op.subscribe(link.topics.availability)
                assert (await _next_json(op, link.topics.availability))["status"] == "online"
                await op.subscribe(link.topics.state)  # persistence is off: republished by us
                assert (await _next_json(op, link.topics.state))["state"] == "FOLLOWING"
                await op.publish(
                    link.topics.command("cancel"), json.dumps({"v": 1, "request_id": "x"})
                )
                assert (await link.next_command(TIMEOUT_S)) is not None
            assert link.stats.connects == 2

    asyncio.run(scenario())
    assert changes == [True, False, True, False]  # the last: the link closed


def test_last_will_offline_when_the_process_dies(mosquitto: MosquittoBroker) -> None:
    script = (
        "import asyncio, sys\n"
        "from follow.mqtt import MqttLink, MqttSettings\n"
        "async def main():\n"
        f"    s = MqttSettings(port={mosquitto.port}, prefix='test', vehicle_id='v1')\n"
        "    async with MqttLink(s) as link:\n"
        "        await link.wait_connected(10)\n"
        "        print('up', flush=True)\n"
        "        await asyncio.sleep(60)\n"
        "asyncio.run(main())\n"
    )
    env = {**os.environ, "PYTHONPATH": str(REPO_ROOT)}
    proc = subprocess.Popen(
        [sys.executable, "-c", script], stdout=subprocess.PIPE, cwd=REPO_ROOT, env=env
    )
    try:
        assert proc.stdout is not None
        assert proc.stdout.readline().strip() == b"up"

        async def scenario() -> None:
            async with _operator(mosquitto) as op:
                topic = "test/v1/availability"
                await op.subscribe(topic)
                assert (await _next_json(op, topic))["status"] == "online"
                proc.kill()
                assert (await _next_json(op, topic))["status"] == "offline"

        asyncio.run(scenario())
    finally:
        proc.kill()
        proc.wait(10)
        if proc.stdout is not None:
            proc.stdout.close()


def test_preview_is_rate_limited(mosquitto: MosquittoBroker) -> None:
    async def scenario() -> None:
        async with (
            _operator(mosquitto) as op,
            MqttLink(_settings(mosquitto, preview_hz=0.2)) as link,
        ):
            assert await link.wait_connected(TIMEOUT_S)
            await op.subscribe(link.topics.preview)
            assert await link.publish_preview(b"\xff\xd8jpeg\xff\xd9", 12.5, 320, 240)
            assert not await link.publish_preview(b"\xff\xd8jpeg\xff\xd9", 12.6, 320, 240)
            preview = await _next_json(op, link.topics.preview)
            assert preview["frame_ts"] == 12.5 and preview["width_px"] == 320
            assert preview["jpeg_b64"] == "/9hqcGVn/9k="
            assert link.stats.previews_skipped == 1

    asyncio.run(scenario())


def test_password_auth(mosquitto_factory: Callable[..., MosquittoBroker]) -> None:
    broker = mosquitto_factory(users={"pilot": "s3cret"})

    async def scenario() -> None:
        async with MqttLink(_settings(broker, username="pilot", password="wrong")) as bad:
            assert not await bad.wait_connected(1.5)
        async with MqttLink(_settings(broker, username="pilot", password="s3cret")) as good:
            assert await good.wait_connected(TIMEOUT_S)

    asyncio.run(scenario())


def test_tls_with_client_certificate(
    mosquitto_factory: Callable[..., MosquittoBroker], test_pki: TlsFiles
) -> None:
    broker = mosquitto_factory(tls=test_pki, require_client_cert=True)

    async def scenario() -> None:
        async with MqttLink(_settings(broker, tls_ca=str(test_pki.ca))) as no_cert:
            assert not await no_cert.wait_connected(1.5)
        settings = _settings(
            broker,
            tls_ca=str(test_pki.ca),
            tls_cert=str(test_pki.client_cert),
            tls_key=str(test_pki.client_key),
        )
        async with MqttLink(settings) as link:
            assert await link.wait_connected(TIMEOUT_S)
            assert await link.publish_state({"state": "IDLE"})

    asyncio.run(scenario())


def test_settings_from_app_config(monkeypatch: pytest.MonkeyPatch) -> None:
    from follow.config import MqttConfig
    from follow.mqtt import MqttLinkError

    config = MqttConfig(
        port=1999,
        prefix="fleet",
        username="pilot",
        password_env="TEST_MQTT_PASSWORD",
        reconnect_min_s=0.25,
        reconnect_max_s=4.0,
        tls={"enabled": True, "ca_file": "ca.pem"},
        max_payload_bytes=512,
    )
    monkeypatch.delenv("TEST_MQTT_PASSWORD", raising=False)
    with pytest.raises(MqttLinkError, match="TEST_MQTT_PASSWORD"):
        MqttSettings.from_config(config, "v7")
    monkeypatch.setenv("TEST_MQTT_PASSWORD", "pw")
    settings = MqttSettings.from_config(config, "v7")
    assert (settings.port, settings.prefix, settings.vehicle_id) == (1999, "fleet", "v7")
    assert settings.password == "pw" and settings.use_tls and settings.tls_ca == "ca.pem"
    assert (settings.backoff_initial_s, settings.backoff_max_s) == (0.25, 4.0)
    assert settings.max_payload_bytes == 512 and settings.client_id == "fleet-v7"
    link = MqttLink.from_config(MqttConfig(), "v7")
    assert link.topics.command("select") == "siamfollow/v7/cmd/select"


def test_backoff_grows_with_jitter_and_caps() -> None:
    import random

    from follow.mqtt import backoff_delay_s

    settings = MqttSettings(backoff_initial_s=0.5, backoff_max_s=8.0, backoff_jitter=0.5)
    rng = random.Random(1)
    delays = [[backoff_delay_s(settings, n, rng) for _ in range(50)] for n in range(8)]
    for n, samples in enumerate(delays):
        base = min(8.0, 0.5 * 2**n)
        assert all(base * 0.5 <= d <= base for d in samples)
        assert max(samples) - min(samples) > 0.1 * base  # jittered, not constant


def test_encode_preview_scales_and_draws_the_box() -> None:
    import cv2
    import numpy as np

    from follow.mqtt import encode_preview

    image = np.full((480, 640, 3), 40, np.uint8)
    jpeg = encode_preview(image, (320.0, 240.0, 160.0, 120.0), width_px=320, jpeg_quality=80)
    assert jpeg[:2] == b"\xff\xd8"
    small = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
    assert small.shape == (240, 320, 3)
    assert small[120, 200, 1] > 200 and small[120, 200, 2] < 100  # left edge, green
    assert abs(int(small[60, 60, 1]) - 40) < 10  # background untouched
    plain = cv2.imdecode(np.frombuffer(encode_preview(image), np.uint8), cv2.IMREAD_COLOR)
    assert abs(int(plain[120, 200, 1]) - 40) < 10


def test_state_publisher_runs_at_its_rate(mosquitto: MosquittoBroker) -> None:
    async def scenario() -> None:
        ticks = 0

        def state() -> dict[str, Any]:
            nonlocal ticks
            ticks += 1
            return {"state": "IDLE", "tick": ticks}

        async with (
            _operator(mosquitto) as op,
            MqttLink(_settings(mosquitto, state_hz=10.0)) as link,
        ):
            assert await link.wait_connected(TIMEOUT_S)
            await op.subscribe(link.topics.state)
            task = asyncio.create_task(link.run_state_publisher(state))
            seen = [(await _next_json(op, link.topics.state))["tick"] for _ in range(4)]
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
            assert seen == sorted(seen) and len(set(seen)) == 4

    asyncio.run(scenario())


def test_frame_ts_round_trip_between_clocks() -> None:
    import time

    async def scenario() -> None:
        link = MqttLink(MqttSettings(), clock_s=lambda: 5000.0 + time.monotonic())
        t = time.monotonic() - 0.25
        frame_ts = link.frame_ts_of(t)
        assert abs(frame_ts - (5000.0 + t)) < 0.01
        assert abs(link.monotonic_of(frame_ts) - t) < 0.01

    asyncio.run(scenario())
