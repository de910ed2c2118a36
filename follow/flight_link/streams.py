"""The flight link's telemetry streams: MAVSDK's subscriptions folded into one snapshot.

Each stream runs as a task that folds every item into ``TelemetryFold``; a stream that
ends or fails is subscribed again with back-off, so position cannot freeze silently while
heartbeats keep the link connected. On ArduPilot the mode, the armed flag and health come
from its own messages (MAVSDK's ``mavlink_direct``), and every stream the app reads is
asked for (ArduCopter streams nothing unasked). Rates are asked for only where a stream
comes slower than ``flight.telemetry_hz``.
"""

from __future__ import annotations

import asyncio
import json
import logging
from collections.abc import AsyncIterator, Callable
from typing import Any

from mavsdk.asyncio import MavsdkError
from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

from follow.config import FlightConfig
from follow.flight_link.ardupilot import COPTER_MODE_NAMES, ArduPilotHealth, flight_mode_from_copter
from follow.flight_link.telemetry_fold import TelemetryFold, flight_mode_from_mavsdk

__all__ = ["TelemetryStreams"]

_log = logging.getLogger(__name__)

_RATE_PROBE_S = 1.0  # how long the stream rates are measured before asking for more
_RESUBSCRIBE_S = (0.2, 0.5, 1.0, 2.0)  # back-off between re-subscriptions of an ended stream
_ARDUPILOT_MESSAGES = ("HEARTBEAT", "SYS_STATUS", "EKF_STATUS_REPORT", "GPS_RAW_INT")
_ARDUPILOT_HEALTH_HZ = 2.0
_ARDUPILOT_HOME_HZ = 0.5  # HOME_POSITION, as PX4 streams it
_RE_REQUEST_S = 5.0  # the least time between two rounds of stream requests to ArduPilot


class TelemetryStreams:
    """The subscriptions of one connected system, folded into ``fold``."""

    def __init__(
        self,
        telemetry: TelemetryAsync | None,
        system: Any,
        direct: MavlinkDirectAsync | None,
        fold: TelemetryFold,
        ardupilot_health: ArduPilotHealth,
        observe_mode: Callable[[Any], None],
        config: FlightConfig,
        clock_s: Callable[[], float],
        updated: asyncio.Event,
    ) -> None:
        self._telemetry = telemetry
        self._system = system
        self._direct = direct
        self._fold = fold
        self._ardupilot_health = ardupilot_health
        self._observe_mode = observe_mode
        self.config = config
        self._clock_s = clock_s
        self._updated = updated
        self.autopilot = ""
        self.restarts = 0

    def start(self, autopilot: str) -> list[asyncio.Task[None]]:
        """Subscribe every stream (one task each) and the rate requests; the tasks."""
        self.autopilot = autopilot
        tasks: list[asyncio.Task[None]] = []
        t = self._telemetry
        assert t is not None
        f = self._fold
        streams: list[tuple[str, Callable[[], AsyncIterator[Any]], Callable[[Any, float], None]]]
        streams = [
            (
                "position_velocity_ned",
                t.subscribe_position_velocity_ned,
                f.on_position_velocity_ned,
            ),
            ("attitude_euler", t.subscribe_attitude_euler, f.on_attitude_euler),
            ("position", t.subscribe_position, f.on_position),
            ("altitude", t.subscribe_altitude, f.on_altitude),
            ("home", t.subscribe_home, f.on_home),
            ("battery", t.subscribe_battery, f.on_battery),
            ("flight_mode", t.subscribe_flight_mode, self._on_flight_mode),
            ("in_air", t.subscribe_in_air, f.on_in_air),
            ("armed", t.subscribe_armed, f.on_armed),
            ("health", t.subscribe_health, f.on_health),
            ("connected", self._system.is_connected_state, f.on_connected),
        ]
        if self._direct is not None:  # ArduPilot: mode, armed and health from its messages
            skip = {"flight_mode", "armed", "health"}
            streams = [s for s in streams if s[0] not in skip]
            direct = self._direct

            def messages(name: str) -> Callable[[], AsyncIterator[Any]]:
                return lambda: direct.subscribe_message(name)

            for message in _ARDUPILOT_MESSAGES:
                streams.append((message, messages(message), self._on_ardupilot_message))
        f.on_connected(True, self._clock_s())
        for name, subscribe, handler in streams:
            tasks.append(
                asyncio.create_task(self._pump(name, subscribe, handler), name=f"telemetry-{name}")
            )
        tasks.append(asyncio.create_task(self._request_rates(), name="telemetry-rates"))
        return tasks

    def _on_flight_mode(self, item: Any, now_s: float) -> None:
        self._fold.on_flight_mode(item, now_s)
        self._observe_mode(flight_mode_from_mavsdk(item))

    def _on_ardupilot_message(self, item: Any, now_s: float) -> None:
        """One ArduPilot message from MAVSDK's mavlink_direct (fields as JSON)."""
        if int(getattr(item, "component_id", 1)) != 1:
            return  # another component's heartbeat (a camera, a gimbal)
        try:
            fields = json.loads(item.fields_json)
        except (TypeError, ValueError):
            _log.debug("undecodable %s from the autopilot", getattr(item, "message_name", "?"))
            return
        name = str(item.message_name)
        health = self._ardupilot_health
        health.on_message(name, fields)
        if name == "HEARTBEAT":
            custom = int(fields.get("custom_mode", -1))
            mode = flight_mode_from_copter(custom)
            self._fold.on_copter_heartbeat(
                mode, COPTER_MODE_NAMES.get(custom, str(custom)), health.armed, now_s
            )
            self._observe_mode(mode)
        self._fold.on_autopilot_health(health.ok, now_s)

    async def _pump(
        self,
        name: str,
        subscribe: Callable[[], AsyncIterator[Any]],
        handler: Callable[[Any, float], None],
    ) -> None:
        """Fold one stream's items; a stream that ends or fails is subscribed again
        (with back-off) until the link closes, which cancels this task."""
        failures = 0
        while True:
            try:
                async for item in subscribe():
                    handler(item, self._clock_s())
                    self._updated.set()
                    failures = 0
                why = "ended"
            except MavsdkError as exc:
                why = f"failed: {exc}"
            delay_s = _RESUBSCRIBE_S[min(failures, len(_RESUBSCRIBE_S) - 1)]
            failures += 1
            self.restarts += 1
            level = logging.WARNING if failures <= 3 else logging.DEBUG  # no log flood
            _log.log(
                level, "telemetry stream %s %s; subscribing again in %.1f s", name, why, delay_s
            )
            await asyncio.sleep(delay_s)

    async def _request_rates(self) -> None:
        """Ask for position and attitude at ``telemetry_hz`` where they come slower.

        Best effort: PX4 pushes both anyway (30 and 100 Hz on an onboard link). The rates
        are measured over the first second and only a slower stream is asked for: a
        rate request in flight when the vehicle goes away was seen to block MAVSDK's
        call (and the process's exit) for minutes, so none is sent that is not needed.
        """
        t = self._telemetry
        assert t is not None
        hz = float(self.config.telemetry_hz)
        if self.autopilot == "ardupilot":
            await self._request_ardupilot_rates(t, hz)
            return
        before = self._fold.stream_counts()
        await asyncio.sleep(_RATE_PROBE_S)
        after = self._fold.stream_counts()
        if self._clock_s() - self._fold.last_update_s > _RATE_PROBE_S / 2:
            _log.debug("vehicle silent at the end of the rate probe: no rate request")
            return
        for label, stream, request in (
            ("position_velocity_ned", "position", t.set_rate_position_velocity_ned),
            ("attitude_euler", "attitude", t.set_rate_attitude_euler),
        ):
            seen_hz = (after.get(stream, 0) - before.get(stream, 0)) / _RATE_PROBE_S
            if seen_hz >= 0.9 * hz:
                _log.debug("%s at %.0f Hz: no rate request", label, seen_hz)
                continue
            try:
                await request(hz)
            except MavsdkError as exc:
                _log.info("rate request %s at %.0f Hz refused: %s", label, hz, exc)

    async def _request_ardupilot_rates(self, t: TelemetryAsync, hz: float) -> None:
        """ArduCopter streams only HEARTBEAT until asked (its SRx_ rates default to 0):
        ask for every stream the app reads (MAVSDK sends SET_MESSAGE_INTERVAL), and ask
        again when local position stops while heartbeats still come (a rebooted autopilot
        forgets the rates; a request can be lost), at most every ``_RE_REQUEST_S``."""
        await self._ask_ardupilot_rates(t, hz)
        last_count, last_change_s, asked_s = -1, self._clock_s(), self._clock_s()
        while True:
            await asyncio.sleep(1.0)
            now = self._clock_s()
            count = self._fold.stream_counts().get("position", 0)
            if count != last_count:
                last_count, last_change_s = count, now
                continue
            heartbeats_fresh = now - self._fold.last_update_s < 1.5
            if (
                heartbeats_fresh
                and now - last_change_s > 2.0
                and now - asked_s > _RE_REQUEST_S
                and self._fold.snapshot().connected
            ):
                _log.warning("no local position from the autopilot for %.0f s: asking for "
                             "its streams again", now - last_change_s)  # fmt: skip
                asked_s = now
                await self._ask_ardupilot_rates(t, hz)

    async def _ask_ardupilot_rates(self, t: TelemetryAsync, hz: float) -> None:
        for label, request, rate_hz in (
            ("position_velocity_ned", t.set_rate_position_velocity_ned, hz),
            ("attitude_euler", t.set_rate_attitude_euler, hz),
            ("position", t.set_rate_position, 10.0),
            ("in_air", t.set_rate_in_air, 5.0),
            ("battery", t.set_rate_battery, 1.0),
            ("health", t.set_rate_health, _ARDUPILOT_HEALTH_HZ),  # SYS_STATUS and EKF
            ("gps_info", t.set_rate_gps_info, _ARDUPILOT_HEALTH_HZ),  # GPS_RAW_INT
            # ArduPilot sends HOME_POSITION once, when home is set: a link that connects
            # later (the companion restarted in flight) would never see it.
            ("home", t.set_rate_home, _ARDUPILOT_HOME_HZ),
        ):
            try:
                await request(rate_hz)
            except MavsdkError as exc:
                _log.warning("rate request %s at %.0f Hz refused: %s", label, rate_hz, exc)
