"""Signed operator commands: the HMAC check, and refusals through a real mosquitto."""

from __future__ import annotations

import asyncio
import json
import logging
import os
import time
from pathlib import Path
from typing import Any

import aiomqtt
import pytest

from follow.cli import main
from follow.mqtt import MqttLink, MqttSettings, SelectCommand
from follow.mqtt.signing import CommandVerifier, KeyFileError, read_key_file, sign_body
from tests.follow.mosquitto import MosquittoBroker

KEY = b"k" * 32
TOPIC = "ops/d1/cmd/engage"


def _body(rid: str = "r1") -> dict[str, Any]:
    return {"v": 1, "request_id": rid}


def test_a_signed_command_passes_once() -> None:
    v = CommandVerifier(KEY, max_age_s=5.0)
    signed = sign_body(_body(), TOPIC, KEY, 1000.0)
    assert v.check(TOPIC, signed, 1000.5) is None
    assert v.check(TOPIC, signed, 1001.0) == ("replayed", "nonce already used: a replayed command")


@pytest.mark.parametrize(
    ("change", "kind"),
    [
        (lambda b: {k: v for k, v in b.items() if k != "auth"}, "unsigned"),
        (lambda b: {**b, "auth": {"ts": 1000.0}}, "unsigned"),
        (lambda b: {**b, "request_id": "r2"}, "bad_signature"),  # payload changed after signing
        (lambda b: sign_body(_body(), TOPIC, b"x" * 32, 1000.0), "bad_signature"),  # other key
        (lambda b: sign_body(_body(), "ops/d2/cmd/engage", KEY, 1000.0), "bad_signature"),
        (lambda b: sign_body(_body(), TOPIC, KEY, 990.0), "stale"),
        (lambda b: sign_body(_body(), TOPIC, KEY, 1010.0), "stale"),  # from the future
    ],
)
def test_unsigned_wrong_and_stale_commands_are_refused(change: Any, kind: str) -> None:
    v = CommandVerifier(KEY, max_age_s=5.0)
    body = change(sign_body(_body(), TOPIC, KEY, 1000.0))
    refusal = v.check(TOPIC, body, 1000.0)
    assert refusal is not None and refusal[0] == kind, refusal


def test_a_stale_signature_says_which_way_the_clocks_differ() -> None:
    v = CommandVerifier(KEY, max_age_s=5.0)
    past = v.check(TOPIC, sign_body(_body("p"), TOPIC, KEY, 1000.0 - 120.0), 1000.0)
    future = v.check(TOPIC, sign_body(_body("f"), TOPIC, KEY, 1000.0 + 12.0), 1000.0)
    assert past == ("stale", "signed 120.0 s ago, outside command_max_age_s (5 s)")
    assert future == ("stale", "signed 12.0 s in the future, outside command_max_age_s (5 s)")


def test_key_file_must_hold_32_bytes(tmp_path: Path) -> None:
    short = tmp_path / "short.key"
    short.write_text("abc\n")
    with pytest.raises(KeyFileError, match="at least 32"):
        read_key_file(short)
    good = tmp_path / "good.key"
    good.write_text("ab" * 32 + "\n")
    assert read_key_file(good) == b"ab" * 32


async def _vehicle_round(port: int, messages: list[tuple[str, bytes]]) -> tuple[list, list]:
    """Publish ``messages`` to a signing vehicle link; its replies and accepted commands."""
    settings = MqttSettings(port=port, prefix="ops", vehicle_id="d1", command_key=KEY)
    replies: list[dict[str, Any]] = []
    accepted: list[Any] = []
    async with MqttLink(settings) as link:
        assert await link.wait_connected(10.0)
        async with aiomqtt.Client("127.0.0.1", port) as client:
            await client.subscribe("ops/d1/reply", qos=1)

            async def listen() -> None:
                async for message in client.messages:
                    replies.append(json.loads(message.payload))  # type: ignore[arg-type]

            listener = asyncio.create_task(listen())
            for topic, payload in messages:
                await client.publish(topic, payload, qos=1)
            deadline = time.monotonic() + 10.0
            while len(replies) + len(accepted) < len(messages) and time.monotonic() < deadline:
                cmd = await link.next_command(0.05)
                if cmd is not None:
                    accepted.append(cmd)
                    await link.accept(cmd)
            await asyncio.sleep(0.3)
            listener.cancel()
    return replies, accepted


@pytest.mark.integration
def test_through_a_real_broker_only_the_signed_fresh_command_gets_through(
    mosquitto: MosquittoBroker, caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level(logging.INFO, logger="follow.mqtt.link")
    topic = "ops/d1/cmd/select"
    body = {"v": 1, "request_id": "", "box_px": [10, 10, 40, 40]}
    now = time.time()

    def signed(rid: str, t: float, key: bytes = KEY) -> bytes:
        return json.dumps(sign_body({**body, "request_id": rid}, topic, key, t)).encode()

    good = signed("good", now)
    messages = [
        (topic, json.dumps({**body, "request_id": "unsigned"}).encode()),
        (topic, signed("wrong", now, key=b"w" * 32)),
        (topic, signed("stale", now - 60.0)),
        (topic, good),
        (topic, good),  # the same message again: a replay
    ]
    replies, accepted = asyncio.run(_vehicle_round(mosquitto.port, messages))
    assert [c.request_id for c in accepted] == ["good"]
    assert all(isinstance(c, SelectCommand) for c in accepted)
    refused = {r["request_id"]: r for r in replies if r.get("status") == "rejected"}
    assert refused["unsigned"]["error"] == "unsigned"
    assert refused["wrong"]["error"] == "bad_signature"
    assert refused["stale"]["error"] == "stale"
    assert refused["stale"]["reason"].startswith("signed 60.")  # 60 s and a little
    assert " s ago, outside command_max_age_s" in refused["stale"]["reason"]
    logged = [r.getMessage() for r in caplog.records if "refused" in r.getMessage()]
    assert any(refused["stale"]["reason"] in line for line in logged), logged  # the same words
    assert refused["good"]["error"] == "replayed"
    assert all(r["reason"] for r in refused.values())


@pytest.mark.integration
def test_operator_cli_signs_with_the_key_file(
    mosquitto: MosquittoBroker, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    key_file = tmp_path / "command.key"
    key_file.write_bytes(KEY)
    os.chmod(key_file, 0o600)

    async def vehicle_and_operator() -> list[Any]:
        settings = MqttSettings(port=mosquitto.port, prefix="ops", vehicle_id="d1", command_key=KEY)
        got: list[Any] = []
        async with MqttLink(settings) as link:
            assert await link.wait_connected(10.0)
            cli = asyncio.create_task(asyncio.to_thread(main, [
                "engage", "--port", str(mosquitto.port), "--prefix", "ops",
                "--vehicle-id", "d1", "--key-file", str(key_file), "--timeout", "5",
            ]))  # fmt: skip
            deadline = time.monotonic() + 10.0
            while not got and time.monotonic() < deadline:
                cmd = await link.next_command(0.05)
                if cmd is not None:
                    got.append(cmd)
                    await link.accept(cmd)
            assert await cli == 0
        return got

    got = asyncio.run(vehicle_and_operator())
    assert [c.name for c in got] == ["engage"]
    assert '"accepted"' in capsys.readouterr().out
