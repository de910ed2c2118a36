"""The MQTT link: one vehicle's command, reply, state, availability and preview topics.

``MqttLink`` is an async context manager over aiomqtt with its own reconnect loop.
Entering it starts the loop and returns at once: the app runs without a broker and
learns of the connection through ``connected``, ``wait_connected`` and the
``on_connection_change`` callback, so that it can apply its lost-broker policy.
Commands that pass ``parse_command`` (and, for ``set``, the app's validator) arrive
through ``next_command``; the app answers each with ``accept`` or ``reject``. Bad
commands are answered by the link itself and never reach the app.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import random
import socket
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import aiomqtt
from paho.mqtt.subscribeoptions import SubscribeOptions

from follow.core.cancellation import raise_if_cancel_requested
from follow.core.frame_time import frame_ts_of, monotonic_of
from follow.mqtt.commands import (
    Command,
    CommandError,
    CommandErrorKind,
    SetCommand,
    parse_command,
)
from follow.mqtt.errors import MqttLinkError
from follow.mqtt.payloads import (
    availability_payload,
    preview_payload,
    reply_payload,
    state_payload,
)
from follow.mqtt.settings import MqttSettings, backoff_delay_s
from follow.mqtt.signing import CommandVerifier
from follow.mqtt.topics import Topics

if TYPE_CHECKING:
    from follow.config import MqttConfig

__all__ = ["LinkStats", "MqttLink", "SetValidator"]

_log = logging.getLogger(__name__)

SetValidator = Callable[[dict[str, Any]], str | None]
"""Checks names and bounds of runtime parameters; returns a reason to refuse, or None."""

_COMMAND_QUEUE_SIZE = 32


@dataclass
class LinkStats:
    """Counters of the link since it was entered."""

    connects: int = 0
    disconnects: int = 0
    commands_accepted_by_bus: int = 0
    commands_rejected_by_bus: int = 0
    publishes_dropped: int = 0
    previews_skipped: int = 0


class MqttLink:
    """The vehicle's MQTT link; see the module docstring."""

    def __init__(
        self,
        settings: MqttSettings,
        *,
        validate_set: SetValidator | None = None,
        on_connection_change: Callable[[bool], None] | None = None,
        frame_size_px: Callable[[], tuple[int, int] | None] | None = None,
        clock_s: Callable[[], float] = time.time,
        seed: int | None = None,
    ) -> None:
        self.settings = settings
        self.topics = Topics(settings.prefix, settings.vehicle_id)
        self.stats = LinkStats()
        self._validate_set = validate_set
        self._on_connection_change = on_connection_change
        self._frame_size_px = frame_size_px
        self._clock_s = clock_s
        self._rng = random.Random(seed)
        self._client_id = settings.client_id or (
            f"siamfollow-{settings.vehicle_id}-{uuid.uuid4().hex[:8]}"
        )
        self._client: aiomqtt.Client | None = None
        self._connected = asyncio.Event()
        self._disconnected = asyncio.Event()
        self._disconnected.set()
        self._commands: asyncio.Queue[Command] = asyncio.Queue(_COMMAND_QUEUE_SIZE)
        self._task: asyncio.Task[None] | None = None
        self._last_preview_s = -float("inf")
        self._last_state: bytes | None = None
        key = settings.command_key
        self._verifier = (
            CommandVerifier(key, settings.command_max_age_s) if key is not None else None
        )

    @classmethod
    def from_config(cls, config: MqttConfig, vehicle_id: str, **kwargs: Any) -> MqttLink:
        """A link built from the app's ``mqtt`` section (keyword arguments as ``__init__``)."""
        return cls(MqttSettings.from_config(config, vehicle_id), **kwargs)

    # ---- lifecycle -------------------------------------------------------------

    async def __aenter__(self) -> MqttLink:
        if self._task is not None:
            raise MqttLinkError("MqttLink is not re-entrant")
        self._task = asyncio.create_task(self._run(), name=f"mqtt-link-{self._client_id}")
        return self

    async def __aexit__(self, *exc_info: object) -> None:
        client = self._client
        if client is not None and self.connected:
            with contextlib.suppress(aiomqtt.MqttError, asyncio.TimeoutError):
                await client.publish(
                    self.topics.availability,
                    availability_payload(False, self._clock_s()),
                    qos=1,
                    retain=True,
                    timeout=2.0,
                )
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
            self._task = None

    @property
    def connected(self) -> bool:
        """True while a broker session is up (subscribed, availability published)."""
        return self._connected.is_set()

    async def wait_connected(self, timeout_s: float | None = None) -> bool:
        """Wait until connected; False on timeout."""
        try:
            await asyncio.wait_for(self._connected.wait(), timeout_s)
        except TimeoutError:
            return False
        return True

    async def wait_disconnected(self, timeout_s: float | None = None) -> bool:
        """Wait until the session is down; False on timeout."""
        try:
            await asyncio.wait_for(self._disconnected.wait(), timeout_s)
        except TimeoutError:
            return False
        return True

    # ---- clocks ------------------------------------------------------------------

    def frame_ts_of(self, t_monotonic_s: float) -> float:
        """A frame's capture time (monotonic) as a ``frame_ts`` on the link's clock."""
        return frame_ts_of(t_monotonic_s, self._clock_s)

    def monotonic_of(self, frame_ts: float) -> float:
        """A ``frame_ts`` from an operator back on the monotonic clock."""
        return monotonic_of(frame_ts, self._clock_s)

    # ---- commands and replies --------------------------------------------------

    async def next_command(self, timeout_s: float | None = None) -> Command | None:
        """The next validated command, in arrival order; None on timeout."""
        try:
            async with asyncio.timeout(timeout_s):
                return await self._commands.get()
        except TimeoutError:
            return None

    def pending_commands(self) -> int:
        """How many validated commands wait for the app."""
        return self._commands.qsize()

    async def accept(self, command: Command) -> bool:
        """Reply ``accepted`` to a command; False if the reply could not be sent."""
        return await self._publish_reply(command.request_id, command.name, True, None, None)

    async def reject(self, command: Command, reason: str) -> bool:
        """Reply ``rejected`` with ``reason``; False if the reply could not be sent."""
        return await self._publish_reply(command.request_id, command.name, False, reason, None)

    # ---- outgoing --------------------------------------------------------------

    async def publish_state(self, state: dict[str, Any]) -> bool:
        """Publish the retained state (the app's dict plus ``v`` and ``ts``)."""
        payload = state_payload(state, self._clock_s())
        self._last_state = payload
        return await self._publish(self.topics.state, payload, qos=0, retain=True)

    async def run_state_publisher(self, get_state: Callable[[], dict[str, Any]]) -> None:
        """Publish ``get_state()`` at ``settings.state_hz`` until cancelled."""
        period_s = 1.0 / self.settings.state_hz
        next_s = time.monotonic()
        while True:
            await self.publish_state(get_state())
            raise_if_cancel_requested()  # a cancel lost in aiomqtt's wait_for
            next_s += period_s
            now = time.monotonic()
            if next_s < now:  # fell behind (loaded machine): do not burst to catch up
                next_s = now + period_s
            await asyncio.sleep(next_s - now)

    async def publish_preview(
        self, jpeg: bytes, frame_ts: float, width_px: int, height_px: int
    ) -> bool:
        """Publish a preview JPEG unless one went out less than ``1/preview_hz`` ago.

        ``frame_ts`` is on the link's clock (see ``frame_ts_of``): operators send it back
        in ``cmd/select`` and the staleness check compares it with that clock.
        """
        if self.settings.preview_hz <= 0:
            return False
        now = time.monotonic()
        if now - self._last_preview_s < 1.0 / self.settings.preview_hz:
            self.stats.previews_skipped += 1
            return False
        self._last_preview_s = now
        payload = preview_payload(jpeg, frame_ts, width_px, height_px, self._clock_s())
        return await self._publish(self.topics.preview, payload, qos=0, retain=False)

    # ---- internals -------------------------------------------------------------

    def _make_client(self) -> aiomqtt.Client:
        s = self.settings
        tls = None
        if s.use_tls:
            tls = aiomqtt.TLSParameters(ca_certs=s.tls_ca, certfile=s.tls_cert, keyfile=s.tls_key)
        return aiomqtt.Client(
            s.host,
            s.port,
            username=s.username,
            password=s.password,
            identifier=self._client_id,
            protocol=aiomqtt.ProtocolVersion.V5,
            will=aiomqtt.Will(
                self.topics.availability, availability_payload(False), qos=1, retain=True
            ),
            keepalive=s.keepalive_s,
            timeout=s.connect_timeout_s,
            tls_params=tls,
            tls_insecure=s.tls_insecure if s.use_tls else None,
            max_queued_incoming_messages=256,
            # small messages both ways: without this, Nagle plus delayed ACKs add ~40 ms
            socket_options=((socket.IPPROTO_TCP, socket.TCP_NODELAY, 1),),
        )

    async def _run(self) -> None:
        attempt = 0
        while True:
            client = self._make_client()
            try:
                async with client:
                    # retainAsPublished: a retained command keeps its flag, so it is refused
                    # whether it was stored on the broker or published while we listen.
                    await client.subscribe(
                        self.topics.commands_filter,
                        options=SubscribeOptions(qos=1, retainAsPublished=True),
                    )
                    await client.publish(
                        self.topics.availability,
                        availability_payload(True, self._clock_s()),
                        qos=1,
                        retain=True,
                    )
                    if self._last_state is not None:
                        await client.publish(self.topics.state, self._last_state, retain=True)
                    self._client = client
                    attempt = 0
                    self._set_connected(True)
                    async for message in client.messages:
                        await self._handle(message)
            except aiomqtt.MqttError as exc:
                _log.warning("MQTT %s:%d: %s", self.settings.host, self.settings.port, exc)
            except Exception:  # a bug must not end the link for good: log, back off, retry
                _log.exception("MQTT link failed unexpectedly; reconnecting")
            finally:
                self._client = None
                self._set_connected(False)
            delay_s = backoff_delay_s(self.settings, attempt, self._rng)
            attempt += 1
            await asyncio.sleep(delay_s)

    def _set_connected(self, up: bool) -> None:
        if up == self.connected:
            return
        if up:
            self.stats.connects += 1
            self._connected.set()
            self._disconnected.clear()
        else:
            self.stats.disconnects += 1
            self._connected.clear()
            self._disconnected.set()
        _log.info("MQTT link %s", "connected" if up else "disconnected")
        if self._on_connection_change is not None:
            try:
                self._on_connection_change(up)
            except Exception:  # the app's callback must not break the link
                _log.exception("connection-change callback failed")

    async def _handle(self, message: aiomqtt.Message) -> None:
        suffix = self.topics.command_suffix(str(message.topic))
        if suffix is None:
            return
        payload = message.payload if isinstance(message.payload, bytes) else b""
        if message.retain and not payload:
            return  # an operator clearing a retained command: nothing to answer
        frame_size = self._frame_size_px() if self._frame_size_px is not None else None
        now_s = self._clock_s()
        verifier, topic = self._verifier, str(message.topic)
        result = parse_command(
            suffix,
            payload,
            bool(message.retain),
            now_s,
            max_payload_bytes=self.settings.max_payload_bytes,
            stale_command_s=self.settings.stale_command_s,
            frame_size_px=frame_size,
            authenticate=None if verifier is None else lambda b: verifier.check(topic, b, now_s),
        )
        if isinstance(result, SetCommand) and self._validate_set is not None:
            try:
                reason = self._validate_set(result.as_dict())
            except Exception as exc:  # the app's callback: refuse the command, keep going
                _log.exception("set validator failed")
                reason = f"parameters could not be checked: {exc}"
            if reason is not None:
                result = CommandError(
                    CommandErrorKind.REJECTED_PARAM, reason, result.name, result.request_id
                )
        if isinstance(result, CommandError):
            self.stats.commands_rejected_by_bus += 1
            _log.info("refused %s command: %s", result.command or suffix, result.reason)
            if result.should_reply:
                await self._publish_reply(
                    result.request_id, result.command, False, result.reason, result.kind.value
                )
            return
        try:
            self._commands.put_nowait(result)
        except asyncio.QueueFull:
            self.stats.commands_rejected_by_bus += 1
            await self._publish_reply(
                result.request_id, result.name, False, "busy: too many commands pending", "busy"
            )
            return
        self.stats.commands_accepted_by_bus += 1

    async def _publish_reply(
        self,
        request_id: str | None,
        command: str | None,
        accepted: bool,
        reason: str | None,
        error: str | None,
    ) -> bool:
        payload = reply_payload(request_id, command, accepted, reason, self._clock_s(), error)
        return await self._publish(self.topics.reply, payload, qos=1, retain=False)

    async def _publish(self, topic: str, payload: bytes, *, qos: int, retain: bool) -> bool:
        client = self._client
        if client is None:
            self.stats.publishes_dropped += 1
            return False
        try:
            await client.publish(topic, payload, qos=qos, retain=retain, timeout=2.0)
        except aiomqtt.MqttError as exc:
            self.stats.publishes_dropped += 1
            _log.debug("publish to %s failed: %s", topic, exc)
            return False
        return True
