"""The shipped broker configs (configs/mosquitto/) with a real mosquitto: no anonymous or
wrong-password client can command; the operator can; the ACL keeps each role to its
topics; the TLS variant works with a CA made here."""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from typing import Any

import aiomqtt
import pytest

from follow.mqtt import MqttLink, MqttLinkError, MqttSettings
from follow.mqtt.operator_client import send_command
from tests.follow.app_harness import REPO_ROOT
from tests.follow.mosquitto import MosquittoBroker, TlsFiles

pytestmark = [pytest.mark.integration, pytest.mark.timeout(120)]

CONFS = REPO_ROOT / "configs" / "mosquitto"
USERS = {"vehicle": "v-secret", "operator": "o-secret"}


def _settings(broker: MosquittoBroker, user: str | None, password: str | None, **kw: Any):
    return MqttSettings(port=broker.port, prefix="siamfollow", vehicle_id="d1",
                        username=user, password=password, **kw)  # fmt: skip


async def _command_round(
    vehicle: MqttSettings, operator: MqttSettings
) -> tuple[dict[str, Any] | None, list[Any]]:
    """The operator engages once; the vehicle accepts whatever reaches it."""
    got: list[Any] = []
    async with MqttLink(vehicle) as link:
        assert await link.wait_connected(10.0)
        send = asyncio.create_task(send_command(operator, "engage", {}, timeout_s=3.0))
        deadline = time.monotonic() + 5.0
        while not send.done() and time.monotonic() < deadline:
            cmd = await link.next_command(0.05)
            if cmd is not None:
                got.append(cmd)
                await link.accept(cmd)
        return await send, got


@pytest.fixture
def shipped(mosquitto_factory: Callable[..., MosquittoBroker]) -> MosquittoBroker:
    return mosquitto_factory(users=USERS, shipped_conf=CONFS / "siamfollow.conf")


def test_the_operator_commands_the_vehicle(shipped: MosquittoBroker) -> None:
    vehicle = _settings(shipped, "vehicle", USERS["vehicle"])
    operator = _settings(shipped, "operator", USERS["operator"])
    reply, got = asyncio.run(_command_round(vehicle, operator))
    assert [c.name for c in got] == ["engage"]
    assert reply is not None and reply["status"] == "accepted"


@pytest.mark.parametrize(("user", "password"), [(None, None), ("operator", "wrong")])
def test_anonymous_and_wrong_password_cannot_command(
    shipped: MosquittoBroker, user: str | None, password: str | None
) -> None:
    with pytest.raises(MqttLinkError):
        asyncio.run(send_command(_settings(shipped, user, password), "engage", {}, timeout_s=3.0))


def test_the_acl_keeps_each_role_to_its_topics(shipped: MosquittoBroker) -> None:
    async def scenario() -> dict[str, list[str]]:
        seen: dict[str, list[str]] = {"operator": [], "vehicle": []}

        async def watch(user: str, topics: list[str]) -> None:
            async with aiomqtt.Client("127.0.0.1", shipped.port, username=user,
                                      password=USERS[user]) as c:  # fmt: skip
                for t in topics:
                    await c.subscribe(t, qos=1)
                async for m in c.messages:
                    seen[user].append(str(m.topic))

        watchers = [
            asyncio.create_task(watch("operator", ["siamfollow/d1/state"])),
            asyncio.create_task(watch("vehicle", ["siamfollow/d1/cmd/#"])),
        ]
        await asyncio.sleep(0.5)
        op = aiomqtt.Client("127.0.0.1", shipped.port, username="operator",
                            password=USERS["operator"])  # fmt: skip
        veh = aiomqtt.Client("127.0.0.1", shipped.port, username="vehicle",
                             password=USERS["vehicle"])  # fmt: skip
        async with op, veh:
            await op.publish("siamfollow/d1/state", b'{"state": "FOLLOWING"}', qos=1)  # fake
            await veh.publish("siamfollow/d1/cmd/engage", b"{}", qos=1)  # self-command
            await op.publish("siamfollow/d1/cmd/engage", b"{}", qos=1)  # allowed
            await veh.publish("siamfollow/d1/state", b'{"state": "IDLE"}', qos=1)  # allowed
            await asyncio.sleep(1.0)
        for w in watchers:
            w.cancel()
        return seen

    seen = asyncio.run(scenario())
    assert seen["operator"] == ["siamfollow/d1/state"]  # only the vehicle's own state
    assert seen["vehicle"] == ["siamfollow/d1/cmd/engage"]  # only the operator's command


def test_the_tls_variant_with_a_ca_made_here(
    mosquitto_factory: Callable[..., MosquittoBroker], test_pki: TlsFiles
) -> None:
    broker = mosquitto_factory(
        users=USERS, tls=test_pki, shipped_conf=CONFS / "siamfollow-tls.conf"
    )
    vehicle = _settings(broker, "vehicle", USERS["vehicle"], tls_ca=str(test_pki.ca))
    operator = _settings(broker, "operator", USERS["operator"], tls_ca=str(test_pki.ca))
    reply, got = asyncio.run(_command_round(vehicle, operator))
    assert reply is not None and reply["status"] == "accepted" and len(got) == 1
    with pytest.raises(MqttLinkError):  # plain MQTT to the TLS port fails
        plain = _settings(broker, "operator", USERS["operator"])
        asyncio.run(send_command(plain, "engage", {}, timeout_s=2.0))
