"""The operator's side of the MQTT link: send one command and wait for its reply; read state.

Used by the ``follow select|engage|disengage|cancel|status`` commands and by tests.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import socket
import time
import uuid
from typing import Any

import aiomqtt

from follow.mqtt.commands import SCHEMA_VERSION
from follow.mqtt.errors import MqttLinkError
from follow.mqtt.settings import MqttSettings
from follow.mqtt.signing import sign_body
from follow.mqtt.topics import Topics

__all__ = ["new_request_id", "read_status", "send_command"]


def new_request_id() -> str:
    """A fresh request id (letters and digits)."""
    return uuid.uuid4().hex[:16]


def _client(settings: MqttSettings, timeout_s: float) -> aiomqtt.Client:
    tls = None
    if settings.use_tls:
        tls = aiomqtt.TLSParameters(
            ca_certs=settings.tls_ca, certfile=settings.tls_cert, keyfile=settings.tls_key
        )
    return aiomqtt.Client(
        settings.host,
        settings.port,
        username=settings.username,
        password=settings.password,
        protocol=aiomqtt.ProtocolVersion.V5,
        timeout=timeout_s,
        tls_params=tls,
        tls_insecure=settings.tls_insecure if settings.use_tls else None,
        socket_options=((socket.IPPROTO_TCP, socket.TCP_NODELAY, 1),),
    )


async def send_command(
    settings: MqttSettings,
    command: str,
    fields: dict[str, Any],
    timeout_s: float = 5.0,
    request_id: str | None = None,
) -> dict[str, Any] | None:
    """Publish ``cmd/<command>`` with ``v`` and a ``request_id``; return its reply or None.

    Raises ``MqttLinkError`` when the broker cannot be reached.
    """
    topics = Topics(settings.prefix, settings.vehicle_id)
    rid = request_id or new_request_id()
    body: dict[str, Any] = {"v": SCHEMA_VERSION, "request_id": rid, **fields}
    if settings.command_key is not None:  # the vehicle requires signed commands
        body = sign_body(body, topics.command(command), settings.command_key, time.time())
    try:
        async with _client(settings, timeout_s) as client:
            await client.subscribe(topics.reply, qos=1)
            await client.publish(topics.command(command), json.dumps(body), qos=1)

            async def reply() -> dict[str, Any]:
                async for message in client.messages:
                    payload = message.payload
                    if not isinstance(payload, bytes):
                        continue
                    try:
                        data = json.loads(payload)
                    except ValueError:
                        continue
                    if isinstance(data, dict) and data.get("request_id") == rid:
                        return data
                raise MqttLinkError("disconnected while waiting for the reply")

            try:
                return await asyncio.wait_for(reply(), timeout_s)
            except TimeoutError:
                return None
    except aiomqtt.MqttError as exc:
        raise MqttLinkError(f"broker {settings.host}:{settings.port}: {exc}") from exc


async def read_status(settings: MqttSettings, timeout_s: float = 3.0) -> dict[str, Any]:
    """The retained ``availability`` and ``state`` (each None if the broker has none).

    Returns as soon as both arrived, else after ``timeout_s``.
    """
    topics = Topics(settings.prefix, settings.vehicle_id)
    found: dict[str, Any] = {"availability": None, "state": None}
    names = {topics.availability: "availability", topics.state: "state"}
    try:
        async with _client(settings, timeout_s) as client:
            for topic in names:
                await client.subscribe(topic, qos=1)

            async def collect() -> None:
                async for message in client.messages:
                    name = names.get(str(message.topic))
                    if name is None or not isinstance(message.payload, bytes):
                        continue
                    try:
                        found[name] = json.loads(message.payload)
                    except ValueError:
                        found[name] = {"unreadable": message.payload[:200].decode(errors="replace")}
                    if all(v is not None for v in found.values()):
                        return

            with contextlib.suppress(asyncio.TimeoutError):
                await asyncio.wait_for(collect(), timeout_s)
    except aiomqtt.MqttError as exc:
        raise MqttLinkError(f"broker {settings.host}:{settings.port}: {exc}") from exc
    return found
