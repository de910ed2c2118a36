"""``MavsdkFlightLink``: the flight link over the in-process MAVSDK core (``mavsdk.asyncio``).

One ``Mavsdk`` instance per link, created on ``connect`` and destroyed on exit (also
after a failed attempt). Telemetry streams run as tasks that fold every item into a
``Telemetry`` snapshot stamped with the monotonic time of its last update, so that the
app can tell a live link from a dead one. Every MAVSDK error is converted to a
``FlightLinkError`` with ``raise ... from``.
"""

from __future__ import annotations

import asyncio
import contextlib
import ipaddress
import logging
import math
import threading
import time
from collections.abc import Callable
from types import TracebackType
from typing import Any

from mavsdk.asyncio import Autopilot, ComponentType, Configuration, Mavsdk, MavsdkError
from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
from mavsdk.plugins.action import Action
from mavsdk.plugins.offboard import Offboard, VelocityBodyYawspeed

from follow.config import FlightConfig
from follow.core.types import Telemetry, VelocityCommand
from follow.flight_link.ardupilot import ArduPilotHealth
from follow.flight_link.blocking import DaemonExecutor
from follow.flight_link.errors import (
    FlightLinkClosedError,
    FlightLinkCommandError,
    FlightLinkConflictError,
    FlightLinkConnectError,
    FlightLinkHealthError,
    FlightLinkNotAllowedError,
    FlightLinkOffboardError,
    FlightLinkPortInUseError,
)
from follow.flight_link.gimbal import GimbalLink
from follow.flight_link.sources import SourceWatch
from follow.flight_link.streams import TelemetryStreams
from follow.flight_link.telemetry_fold import TelemetryFold
from follow.flight_link.udp_transport import PortInUseError, UdpTransport, udp_listen_address
from follow.safety.mode_authority import ModeAuthority, ModeCommand

__all__ = ["MavsdkFlightLink", "route_mavsdk_logs"]

_log = logging.getLogger(__name__)


_EXIT_STEP_TIMEOUT_S = 3.0
# A source that sent nothing for this long is gone (an autopilot streams telemetry at tens
# of Hz): a rebooted one, back from a new port, is then no second autopilot.
_SOURCE_STALE_S = 1.5
_CONFLICT_WATCH_S = 2.5  # listened for a second autopilot before flight: two heartbeats


_logs_routed = False
_EXPECTED_RAW_NOTICE = "No raw connection available"


def route_mavsdk_logs() -> None:
    """Send the MAVSDK core's log lines to the ``mavsdk`` logger instead of stdout (once)."""
    global _logs_routed
    if _logs_routed:
        return
    from mavsdk.logging import LogLevel, log_subscribe

    logger = logging.getLogger("mavsdk")
    levels = {
        LogLevel.DEBUG: logging.DEBUG,
        LogLevel.INFO: logging.INFO,
        LogLevel.WARN: logging.WARNING,
        LogLevel.ERROR: logging.ERROR,
    }

    def forward(level: LogLevel, message: str, file: str | None, line: int) -> bool:
        if message.startswith(_EXPECTED_RAW_NOTICE):  # the link subscribes, then connects
            logger.debug("%s", message)
            return True
        logger.log(levels.get(level, logging.INFO), "%s", message)
        return True

    log_subscribe(forward)
    _logs_routed = True


def _result_name(exc: BaseException) -> str:
    result = getattr(exc, "result", None)
    return str(getattr(result, "name", type(exc).__name__))


def _missing_for_flight(t: Telemetry, health_missing: list[str] | None = None) -> list[str]:
    """What the health gate still waits for, in words (``health_missing``: the autopilot's
    own health report judged, where the link reads it; else MAVSDK's health checks)."""
    missing = []
    if health_missing:
        missing.extend(health_missing)
    elif not t.health_ok:
        missing.append("sensor and position health (MAVSDK health checks)")
    if not t.home_valid:
        missing.append("home position")
    if t.t_position_s <= 0.0:
        missing.append("local position")
    if t.t_attitude_s <= 0.0:
        missing.append("attitude")
    return missing


class MavsdkFlightLink:
    """The ``FlightLink`` over MAVSDK; see the module docstring.

    ``require_health`` makes ``connect`` wait (``config.health_timeout_s``) until the
    vehicle reports gyro, accelerometer, magnetometer, local and global position and
    home OK. The autopilot is told from the heartbeat: on ArduPilot the link asks for
    every stream it uses (ArduCopter streams nothing unasked), judges health from
    SYS_STATUS, EKF_STATUS_REPORT and GPS_RAW_INT (``follow.flight_link.ardupilot``) and
    reads the mode from the heartbeat; MAVSDK maps offboard to GUIDED and hold to BRAKE.
    ``arm`` and ``takeoff`` refuse unless ``config.allow_arm`` / ``config.allow_takeoff``
    say so.

    Mode commands follow ``follow.safety.mode_authority``: take-off and starting offboard grant
    the link the mode; ``hold``, ``land``, ``return_to_launch`` and ``stop_offboard``
    are refused (``FlightLinkNotAllowedError``) once the vehicle is in a mode the link
    did not set, and ``close`` then stops the setpoints without stopping offboard.
    A telemetry stream that ends is subscribed again, so position cannot freeze
    silently while heartbeats keep the link connected.
    """

    def __init__(
        self,
        config: FlightConfig,
        *,
        require_health: bool = True,
        clock_s: Callable[[], float] = time.monotonic,
        gimbal: bool = False,
        gimbal_id: int | None = None,
    ) -> None:
        """``gimbal``: also watch and command the vehicle's gimbal (``self.gimbal``, a
        ``follow.flight_link.gimbal.GimbalLink``), ``gimbal_id`` or the only one."""
        self.config = config
        self._gimbal_wanted = (gimbal, gimbal_id)
        self.gimbal: GimbalLink | None = None
        self._own_ids = (0, 0)
        self.require_health = require_health
        self._clock_s = clock_s
        self._fold = TelemetryFold()
        self._updated = asyncio.Event()
        self._mavsdk: Mavsdk | None = None
        self._system: Any = None
        self._action: Action | None = None
        self._offboard: Offboard | None = None
        self._telemetry: TelemetryAsync | None = None
        self._direct: MavlinkDirectAsync | None = None
        self.autopilot = ""  # "px4", "ardupilot" or "other", once connected
        self._ardupilot_health = ArduPilotHealth()
        self._emergency_lock = threading.Lock()
        self._tasks: list[asyncio.Task[None]] = []
        self._offboard_active = False
        self.modes = ModeAuthority()
        self._sources: SourceWatch | None = None
        self._transport: UdpTransport | None = None
        self._calls = DaemonExecutor()
        self._streams: TelemetryStreams | None = None
        self.connect_attempts = 0
        self.mavsdk_instances_created = 0
        self.mavsdk_instances_destroyed = 0

    # ---- lifecycle -------------------------------------------------------------

    async def __aenter__(self) -> MavsdkFlightLink:
        await self.connect()
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        await self.close()

    @property
    def connected(self) -> bool:
        """Whether the link holds a discovered autopilot (until ``close``)."""
        return self._mavsdk is not None

    @property
    def offboard_active(self) -> bool:
        """Whether we started offboard and have not stopped it."""
        return self._offboard_active

    async def connect(self) -> None:
        """Discover the autopilot (timeout and retries), start telemetry, pass the health gate."""
        if self._mavsdk is not None:
            return
        cfg = self.config
        attempts = cfg.connect_retries + 1
        for attempt in range(attempts):
            if attempt:
                await asyncio.sleep(cfg.retry_backoff_s * 2 ** (attempt - 1))
            self.connect_attempts += 1
            mavsdk = self._new_mavsdk()
            try:
                await self._add_connection(mavsdk)
            except BaseException:
                self._destroy_mavsdk(mavsdk)
                raise
            try:
                system = await mavsdk.first_autopilot(timeout_s=cfg.connect_timeout_s)
            except BaseException:
                self._destroy_mavsdk(mavsdk)
                raise
            if system is not None:
                self._mavsdk, self._system = mavsdk, system
                break
            _log.warning(
                "no autopilot on %s within %.1f s (attempt %d of %d)",
                cfg.url,
                cfg.connect_timeout_s,
                attempt + 1,
                attempts,
            )
            self._destroy_mavsdk(mavsdk)
        else:
            raise FlightLinkConnectError(
                f"no autopilot on {cfg.url} after {attempts} attempt(s) "
                f"of {cfg.connect_timeout_s:g} s"
            )
        # Action and offboard use MAVSDK's blocking plugins, called in executor threads
        # here and directly by ``emergency_stop`` (which must work while the event loop
        # is stuck). One offboard plugin only: each instance streams its own setpoint.
        # The asyncio System offers no public handle to the system it wraps, hence the
        # one private attribute.
        raw_system = self._system._system
        self._action = Action(raw_system)
        self._offboard = Offboard(raw_system)
        self._telemetry = TelemetryAsync(self._system)
        kind = await self._system.autopilot_type()
        self.autopilot = {Autopilot.PX4: "px4", Autopilot.ARDUPILOT: "ardupilot"}.get(kind, "other")
        self._fold.on_autopilot(self.autopilot)
        _log.info("autopilot on %s: %s", cfg.url, self.autopilot)
        if self.autopilot == "ardupilot":
            self.modes.use_ardupilot()
            self._direct = MavlinkDirectAsync(self._system)
        self._streams = TelemetryStreams(
            self._telemetry, self._system, self._direct, self._fold, self._ardupilot_health,
            self._observe_mode, self.config, self._clock_s, self._updated,
        )  # fmt: skip
        self._tasks += self._streams.start(self.autopilot)
        if self._gimbal_wanted[0]:
            self.gimbal = GimbalLink(raw_system, self._fold, self._gimbal_wanted[1],
                                     self._own_ids, self._calls, self._clock_s)  # fmt: skip
        try:
            await self._watch_for_a_second_autopilot()
            if not self.require_health:
                return
            healthy = await self.wait_telemetry(
                lambda t: not self._missing_for_flight(t), cfg.health_timeout_s
            )
        except BaseException:  # cancelled while waiting, or a conflict: release everything
            await self.close()
            raise
        if not healthy:
            missing = ", ".join(self._missing_for_flight(self.telemetry()))
            await self.close()
            raise FlightLinkHealthError(
                f"autopilot on {cfg.url} not ready to fly within {cfg.health_timeout_s:g} s: "
                f"no {missing}"
            )

    async def _add_connection(self, mavsdk: Mavsdk) -> None:
        """Connect ``mavsdk`` to the URL: a listening UDP URL through the link's own
        transport (``follow.flight_link.udp_transport``), anything else through MAVSDK."""
        url = self.config.url
        listen = udp_listen_address(url)
        if listen is None:
            try:
                await mavsdk.add_any_connection(url)
            except MavsdkError as exc:
                raise FlightLinkConnectError(f"connection {url!r} refused: {exc}") from exc
            return
        try:
            ipaddress.ip_address(listen[0])
        except ValueError as exc:  # MAVSDK's rule for its UDP URLs, kept
            raise FlightLinkConnectError(
                f"connection {url!r} refused: the host must be an IP address, not {listen[0]!r}"
            ) from exc
        self._sources = SourceWatch(_SOURCE_STALE_S, on_conflict=self._on_conflict)
        transport = UdpTransport(listen, self._sources, self._clock_s)
        # The asyncio wrapper offers no raw-bytes calls: they are the blocking instance's.
        raw = mavsdk._mavsdk
        raw.subscribe_raw_bytes_to_be_sent(transport.send)
        try:
            await mavsdk.add_any_connection("raw://")
            transport.open(raw.pass_received_raw_bytes)
        except PortInUseError as exc:
            raise FlightLinkPortInUseError(f"{url}: {exc.strerror}") from exc
        except (MavsdkError, OSError) as exc:
            transport.close()
            raise FlightLinkConnectError(f"connection {url!r} refused: {exc}") from exc
        if self._transport is not None:
            self._transport.close()  # an earlier attempt's
        self._transport = transport

    def _on_conflict(self, conflict: str) -> None:
        """From the transport's thread: a second autopilot on the link."""
        self._fold.on_link_conflict(conflict)
        _log.error("flight link %s: %s", self.config.url, conflict)

    async def _watch_for_a_second_autopilot(self) -> None:
        """Listen until each source has had time for two HEARTBEATs (about 2.5 s after the
        first), so that a second autopilot already on the link is refused before flight."""
        sources = self._sources
        if sources is None:
            return
        deadline = sources.first_heartbeat_s() + _CONFLICT_WATCH_S
        while not sources.conflict and self._clock_s() < deadline:
            await asyncio.sleep(0.1)
        if sources.conflict:
            raise FlightLinkConflictError(f"{self.config.url}: {sources.conflict}")

    @property
    def transport(self) -> UdpTransport | None:
        """The link's own UDP transport (a listening UDP URL), else None."""
        return self._transport

    @property
    def conflict(self) -> str:
        """A second autopilot on the link, naming both sources; empty while there is none."""
        return self._sources.conflict if self._sources is not None else ""

    def silent_s(self) -> float:
        """Seconds since the autopilot last sent anything (its address's last datagram where
        the link owns the transport, else the last telemetry item); infinite before it was
        heard or once the link is closed."""
        if self._mavsdk is None:
            return math.inf
        transport = self._transport
        last = transport.last_heard_s() if transport is not None else self._fold.last_update_s
        return self._clock_s() - last if last > 0.0 else math.inf

    async def close(self) -> None:
        """Stop offboard if we left it on, end the streams, destroy the ``Mavsdk`` instance.

        Offboard left on gets a zero setpoint, then is stopped (Hold) while the vehicle
        is in the mode the link set; in any other mode no mode is commanded.
        """
        silent = self.silent_s() > _EXIT_STEP_TIMEOUT_S
        if self.gimbal is not None:  # zero rates and release, unless the vehicle is gone
            await self.gimbal.close(None if silent else _EXIT_STEP_TIMEOUT_S)
            self.gimbal = None
        if self._offboard_active and silent:
            _log.info("vehicle silent for %.1f s: no zero setpoint or Hold at close",
                      self.silent_s())  # fmt: skip
        elif self._offboard_active:
            with contextlib.suppress(Exception):
                await asyncio.wait_for(self.send(VelocityCommand.zero()), _EXIT_STEP_TIMEOUT_S)
            if self.modes.may_command:
                with contextlib.suppress(Exception):
                    await asyncio.wait_for(self.stop_offboard(), _EXIT_STEP_TIMEOUT_S)
            else:
                _log.info("vehicle in %s, a mode the app did not set: no mode commanded",
                          self.telemetry().flight_mode.value)  # fmt: skip
        self._offboard_active = False
        tasks, self._tasks = self._tasks, []
        for task in tasks:
            task.cancel()
        for task in tasks:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await task
        with self._emergency_lock:
            for plugin in (self._action, self._offboard, self._telemetry, self._direct):
                if plugin is not None:
                    plugin.destroy()
            self._action = self._offboard = self._telemetry = None
            self._direct = None
        self._system = None
        mavsdk, self._mavsdk = self._mavsdk, None
        if mavsdk is not None:
            self._destroy_mavsdk(mavsdk)
        self._fold.on_connected(False, self._clock_s())

    def _new_mavsdk(self) -> Mavsdk:
        route_mavsdk_logs()
        config = Configuration.create_with_component_type(ComponentType.COMPANION_COMPUTER)
        self._own_ids = (int(config.system_id), int(config.component_id))
        self.mavsdk_instances_created += 1
        return Mavsdk(config)

    def _destroy_mavsdk(self, mavsdk: Mavsdk) -> None:
        if self._mavsdk is None and self._transport is not None:  # no bytes to a dead core
            self._transport.close()
            self._transport = None
        mavsdk.destroy()
        self.mavsdk_instances_destroyed += 1

    # ---- telemetry -------------------------------------------------------------

    def _missing_for_flight(self, t: Telemetry) -> list[str]:
        """What the health gate still waits for on this autopilot, in words."""
        if self.autopilot == "ardupilot":
            return _missing_for_flight(t, self._ardupilot_health.missing())
        return _missing_for_flight(t)

    def health_missing(self) -> list[str]:
        """What the health gate would wait for now (empty when ready to fly)."""
        return self._missing_for_flight(self.telemetry())

    def telemetry(self) -> Telemetry:
        """The latest snapshot; ``t_s`` is the monotonic time of its last update."""
        return self._fold.snapshot()

    async def wait_telemetry(
        self, predicate: Callable[[Telemetry], bool], timeout_s: float
    ) -> bool:
        """Wait until ``predicate(telemetry())`` holds; False on timeout."""
        deadline = time.monotonic() + timeout_s
        while not predicate(self.telemetry()):
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return False
            self._updated.clear()
            with contextlib.suppress(TimeoutError):
                async with asyncio.timeout(min(remaining, 0.5)):
                    await self._updated.wait()
        return True

    def _observe_mode(self, mode: Any) -> None:
        if self.modes.observe(mode):
            _log.warning("vehicle in %s, a mode the app did not set: the app yields", mode.value)

    @property
    def stream_restarts(self) -> int:
        """How often a telemetry stream was subscribed again after it ended."""
        return self._streams.restarts if self._streams is not None else 0

    # ---- actions ---------------------------------------------------------------

    def _require(self, plugin: Any) -> Any:
        if plugin is None:
            raise FlightLinkClosedError("the flight link is not connected")
        return plugin

    async def _action_call(self, name: str, call: Callable[[Action], Any]) -> None:
        action = self._require(self._action)
        try:
            await asyncio.get_running_loop().run_in_executor(self._calls, call, action)
        except MavsdkError as exc:
            raise FlightLinkCommandError(name, _result_name(exc), str(exc)) from exc

    async def arm(self) -> None:
        """Arm; refused unless ``config.allow_arm``."""
        if not self.config.allow_arm:
            raise FlightLinkNotAllowedError(
                "arming is not allowed by the config (flight.allow_arm)"
            )
        await self._action_call("arm", lambda a: a.arm())

    async def takeoff(self, altitude_m: float | None = None) -> None:
        """Take off to ``altitude_m`` (default ``config.takeoff_alt_m``); needs allow_takeoff."""
        if not self.config.allow_takeoff:
            raise FlightLinkNotAllowedError(
                "takeoff is not allowed by the config (flight.allow_takeoff)"
            )
        alt = float(self.config.takeoff_alt_m if altitude_m is None else altitude_m)
        if not math.isfinite(alt) or alt <= 0:
            raise FlightLinkCommandError("takeoff", "BAD_ALTITUDE", f"{alt} m")
        await self._action_call("set_takeoff_altitude", lambda a: a.set_takeoff_altitude(alt))
        self.modes.grant(ModeCommand.TAKEOFF, self.telemetry().flight_mode)
        await self._action_call("takeoff", lambda a: a.takeoff())

    @property
    def may_command_mode(self) -> bool:
        """Whether the vehicle is in a mode this link set (see ``follow.safety.mode_authority``)."""
        return self.modes.may_command

    def _claim_mode(self, command: ModeCommand) -> None:
        """Record a mode command, or refuse it: the vehicle is in someone else's mode."""
        mode = self.telemetry().flight_mode
        if not self.modes.commanded(command, mode):
            raise FlightLinkNotAllowedError(
                f"{command.value} not commanded: the vehicle is in {mode.value}, "
                "a mode the app did not set"
            )

    async def land(self) -> None:
        """Land where the vehicle is (only from a mode this link set)."""
        self._claim_mode(ModeCommand.LAND)
        await self._action_call("land", lambda a: a.land())

    async def hold(self) -> None:
        """Hold position (PX4 Hold; ArduCopter BRAKE; only from a mode this link set)."""
        self._claim_mode(ModeCommand.HOLD)
        await self._action_call("hold", lambda a: a.hold())

    async def return_to_launch(self) -> None:
        """Return to launch (only from a mode this link set)."""
        self._claim_mode(ModeCommand.RTL)
        await self._action_call("return_to_launch", lambda a: a.return_to_launch())

    # ---- offboard --------------------------------------------------------------

    @staticmethod
    def _setpoint(command: VelocityCommand) -> VelocityBodyYawspeed:
        if not command.is_finite:
            raise FlightLinkOffboardError("send", "NOT_FINITE", repr(command))
        return VelocityBodyYawspeed(
            float(command.forward_m_s),
            float(command.right_m_s),
            float(command.down_m_s),
            float(command.yaw_rate_deg_s),
        )

    async def send(self, command: VelocityCommand) -> None:
        """Send one body-frame velocity setpoint (MAVSDK resends it at 20 Hz until replaced)."""
        offboard = self._require(self._offboard)
        setpoint = self._setpoint(command)
        try:
            await asyncio.get_running_loop().run_in_executor(
                self._calls, offboard.set_velocity_body, setpoint
            )
        except MavsdkError as exc:
            raise FlightLinkOffboardError("send", _result_name(exc), str(exc)) from exc

    async def start_offboard(self, initial: VelocityCommand) -> None:
        """Set ``initial`` first (PX4 needs a setpoint), then start offboard (an operator's
        engage: it grants the link the mode)."""
        await self.send(initial)
        offboard = self._require(self._offboard)
        self.modes.grant(ModeCommand.OFFBOARD, self.telemetry().flight_mode)
        try:
            await asyncio.get_running_loop().run_in_executor(self._calls, offboard.start)
        except MavsdkError as exc:
            raise FlightLinkOffboardError("start_offboard", _result_name(exc), str(exc)) from exc
        self._offboard_active = True

    def emergency_stop(self) -> str:
        """Stop the vehicle from any thread, without the event loop (the dead-man's path).

        Blocking (up to ~2 s per step): sets a zero setpoint, then stops offboard, which
        makes the autopilot hold; if offboard cannot be stopped, commands Hold directly.
        In a mode the link did not set, only the zero setpoint goes out.
        Returns what was done (``"offboard_stopped"``, ``"hold"``, ``"zero_only"``,
        ``"not_connected"``); raises ``FlightLinkCommandError`` if the vehicle refused
        everything.
        """
        with self._emergency_lock:
            offboard, action = self._offboard, self._action
            if offboard is None or action is None:
                return "not_connected"
            self._offboard_active = False
            zero = VelocityBodyYawspeed(0.0, 0.0, 0.0, 0.0)
            mode = self.telemetry().flight_mode
            if not self.modes.commanded(ModeCommand.HOLD, mode):
                try:
                    offboard.set_velocity_body(zero)
                except MavsdkError as exc:
                    raise FlightLinkCommandError(
                        "emergency_zero", _result_name(exc), str(exc)
                    ) from exc
                return "zero_only"
            try:
                offboard.set_velocity_body(zero)
                offboard.stop()
                return "offboard_stopped"
            except MavsdkError as exc:
                _log.warning("emergency stop: offboard stop failed (%s); commanding Hold", exc)
            try:
                action.hold()
            except MavsdkError as exc:
                raise FlightLinkCommandError("emergency_hold", _result_name(exc), str(exc)) from exc
            return "hold"

    async def stop_setpoints(self) -> None:
        """Stop our setpoints and command no mode: the pilot has taken the vehicle.

        Sends a zero setpoint (so whatever MAVSDK still resends is zero) and forgets
        offboard, so that ``close`` will not command Hold either. MAVSDK's own 20 Hz
        resend stops once the vehicle's heartbeat no longer shows OFFBOARD. Never calls
        ``offboard.stop()``, which would command Hold and fight the pilot.
        """
        self._offboard_active = False
        await self.send(VelocityCommand.zero())

    async def stop_offboard(self) -> None:
        """Stop offboard: MAVSDK stops streaming and commands Hold (only from a mode this
        link set; otherwise ``stop_setpoints`` is the way out)."""
        offboard = self._require(self._offboard)
        if not self.modes.may_command:
            await self.stop_setpoints()
        self._claim_mode(ModeCommand.HOLD)
        self._offboard_active = False
        try:
            await asyncio.get_running_loop().run_in_executor(self._calls, offboard.stop)
        except MavsdkError as exc:
            raise FlightLinkOffboardError("stop_offboard", _result_name(exc), str(exc)) from exc
