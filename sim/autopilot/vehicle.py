"""``SimVehicle``: the PX4-like autopilot and its multicopter, running in threads.

Three threads: physics (fixed rate, absolute deadlines), telemetry streams (a
:class:`PeriodicScheduler`) and receive (``select`` over the links). One lock guards the
commander, the multicopter and the gimbal; every critical section is short.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import select
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

from pymavlink.dialects.v20 import common as mavlink

from follow.core import FlightMode, Pose
from sim.autopilot.ardupilot import ARDUCOPTER_PARAMS, ArduCopterCommander
from sim.autopilot.commander import Commander
from sim.autopilot.config import DEFAULT_STREAM_RATES_HZ, AutopilotConfig
from sim.autopilot.gimbal import Gimbal, GimbalAttitude, GimbalConfig, GimbalControl
from sim.autopilot.handlers import MessageHandler
from sim.autopilot.link import MavlinkUdpLink
from sim.autopilot.modes import LandedState, Px4Mode
from sim.autopilot.params import DEFAULT_PARAMS, GIMBAL_PARAMS, ParamStore
from sim.autopilot.scheduler import PeriodicScheduler, RateStats
from sim.autopilot.telemetry import (
    GIMBAL_DEVICE_COMPID,
    GIMBAL_DEVICE_STREAMS,
    ComponentMessage,
    GimbalSnapshot,
    Snapshot,
    build_message,
)
from sim.dynamics import DynamicsConfig, Multicopter, WindConfig

__all__ = [
    "SetpointRecord",
    "SimVehicle",
    "SimVehicleError",
    "VehicleTruth",
    "gimbal_config_from_scenario",
]

_LOG = logging.getLogger(__name__)
_MAX_CATCH_UP_STEPS = 10
_SETPOINT_LOG_MAX = 200_000


class SimVehicleError(RuntimeError):
    """The sim vehicle could not start or was used wrongly."""


MODE_COMMANDS = frozenset({20, 21, 22, 176})  # MAV_CMD_NAV_RTL, NAV_LAND, NAV_TAKEOFF, DO_SET_MODE


class CommandRecord(NamedTuple):
    """One received COMMAND_LONG / COMMAND_INT and the vehicle's answer."""

    t_monotonic_s: float
    link: str
    source_system: int
    command: int
    param1: float
    param2: float
    param3: float
    result: int

    @property
    def mode_entered(self) -> str | None:
        """The mode this record says the vehicle entered (its ``link`` is ``mode:<NAME>``:
        the vehicle logs its own mode changes, failsafes included), else None."""
        return self.link[len("mode:") :] if self.link.startswith("mode:") else None

    @property
    def is_mode_command(self) -> bool:
        """A command that changes the flight mode (set mode, land, RTL, take-off)."""
        return self.command in MODE_COMMANDS


def read_command_log(path: str | Path) -> list[CommandRecord]:
    """The commands a vehicle wrote with ``command_log_path`` (a torn last line skipped)."""
    records = []
    for line in Path(path).read_text(encoding="utf-8").splitlines():
        parts = line.split(",")
        if len(parts) != 8:
            continue
        t, link, src, cmd, p1, p2, p3, result = parts
        records.append(
            CommandRecord(
                float(t), link, int(src), int(cmd), float(p1), float(p2), float(p3), int(result)
            )
        )
    return records


def read_setpoint_log(path: str | Path) -> list[SetpointRecord]:
    """The setpoints a vehicle wrote with ``setpoint_log_path`` (a torn last line skipped)."""
    records = []
    for line in Path(path).read_text(encoding="utf-8").splitlines():
        parts = line.split(",")
        if len(parts) != 6:
            continue
        t, frame, vx, vy, vz, yaw = parts
        records.append(
            SetpointRecord(float(t), int(frame), float(vx), float(vy), float(vz), float(yaw))
        )
    return records


class SetpointRecord(NamedTuple):
    """One received SET_POSITION_TARGET_LOCAL_NED, as sent (frame's own axes)."""

    t_monotonic_s: float
    frame: int
    vx: float
    vy: float
    vz: float
    yaw_rate_rad_s: float


@dataclass(frozen=True)
class VehicleTruth:
    """The true state of the sim vehicle (what no real telemetry would tell exactly)."""

    t_s: float  # simulated time since start
    t_monotonic_s: float
    pose: Pose
    velocity_ned_m_s: tuple[float, float, float]
    mode: FlightMode  # as MAVSDK reports the autopilot's mode
    px4_mode: Px4Mode  # the behaviour flying it (PX4's mode; ArduCopter's mapped onto it)
    reported_mode: Any  # the personality's mode the heartbeat shows now (lags ``mode``)
    armed: bool
    in_air: bool
    landed_state: LandedState
    home_ned_m: tuple[float, float, float]
    battery_remaining_frac: float
    mode_changes: tuple[tuple[float, Any], ...]  # (monotonic time, personality's mode)
    autopilot_mode: str = ""  # the personality's mode by name (HOLD, GUIDED, BRAKE ...)
    gimbal: GimbalAttitude | None = None  # the gimbal's actual attitude; None: no gimbal
    gimbal_control: GimbalControl | None = None  # who controls it (None: no gimbal)


def gimbal_config_from_scenario(scenario: Any) -> GimbalConfig | None:
    """The gimbal a scenario's ``gimbal`` section describes (enabled), None without one.

    Its limits, slew, lag and attitude rate; it starts at the camera's pitch
    (``camera.pitch_down_deg`` below level), looking ahead.
    """
    spec = getattr(scenario, "gimbal", None)
    if spec is None:
        return None
    return GimbalConfig(
        enabled=True,
        pitch_min_deg=float(spec.pitch_min_deg),
        pitch_max_deg=float(spec.pitch_max_deg),
        yaw_min_deg=-float(spec.yaw_limit_deg),
        yaw_max_deg=float(spec.yaw_limit_deg),
        slew_rate_deg_s=float(spec.slew_rate_deg_s),
        lag_time_constant_s=float(spec.lag_time_constant_s),
        attitude_status_rate_hz=float(spec.attitude_rate_hz),
        start_pitch_deg=-float(scenario.camera.pitch_down_deg),
    )


class SimVehicle:
    """A PX4-SITL-like vehicle in-process. Use as a context manager.

    Like PX4 SITL it sends from its own UDP socket to ``host:api_port`` (MAVSDK listens
    with ``udpin://127.0.0.1:<api_port>``) and answers whoever talks to it; with
    ``gcs_port`` a second, ground-station link does the same on that port. With
    ``config.gimbal.enabled`` it carries a gimbal (component 154) that it manages.
    """

    def __init__(
        self,
        api_port: int = 14540,
        gcs_port: int | None = None,
        host: str = "127.0.0.1",
        dynamics: DynamicsConfig | None = None,
        wind: WindConfig | None = None,
        params: Mapping[str, float] | None = None,
        seed: int = 0,
        start_north_m: float = 0.0,
        start_east_m: float = 0.0,
        start_yaw_deg: float = 0.0,
        config: AutopilotConfig | None = None,
        setpoint_log_path: str | Path | None = None,
        command_log_path: str | Path | None = None,
    ) -> None:
        self.config = config or AutopilotConfig()
        self._command_file = (
            open(command_log_path, "a", buffering=1, encoding="utf-8")  # noqa: SIM115
            if command_log_path is not None
            else None
        )
        self._command_log: list[CommandRecord] = []
        self._logged_mode: Any = None  # mode changes go to the command log as "mode:<NAME>"
        self._setpoint_file = (
            open(setpoint_log_path, "a", buffering=1, encoding="utf-8")  # noqa: SIM115
            if setpoint_log_path is not None
            else None
        )
        ardupilot = self.config.autopilot == "ardupilot"
        has_gimbal = self.config.gimbal.enabled
        self.params = ParamStore(
            params,
            specs=(ARDUCOPTER_PARAMS if ardupilot else DEFAULT_PARAMS)
            + (GIMBAL_PARAMS if has_gimbal else ()),
        )
        self.uid = 0x5157_0000 + (seed & 0xFFFF)
        self._multicopter = Multicopter(
            dynamics,
            wind,
            seed=seed,
            start_north_m=start_north_m,
            start_east_m=start_east_m,
            start_yaw_rad=math.radians(start_yaw_deg),
        )
        commander_class = ArduCopterCommander if ardupilot else Commander
        self.commander = commander_class(self._multicopter, self.params, self.config)
        self.gimbal = (
            Gimbal(self.config.gimbal, self._multicopter.state().yaw_rad) if has_gimbal else None
        )
        self.gimbal_control = GimbalControl()  # the gimbal manager's: nobody at start
        self._device_encoders: dict[str, Any] = {}  # per link: the gimbal device's encoder
        self._home_sent: tuple[float, float, float] | None = None
        self.lock = threading.RLock()
        self._host = host
        self._ports = {"api": api_port} | ({"gcs": gcs_port} if gcs_port else {})
        self.links: dict[str, MavlinkUdpLink] = {}
        self.handler = MessageHandler(self)
        self.scheduler = PeriodicScheduler()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._setpoints: list[SetpointRecord] = []
        self._setpoint_lock = threading.Lock()
        self._t0_monotonic = 0.0
        self.physics_overruns = 0
        for name in DEFAULT_STREAM_RATES_HZ:
            self.scheduler.add(name, self.config.stream_rate_hz(name), self._stream_sender(name))
        if has_gimbal:
            g = self.config.gimbal
            for name, rate in (
                ("GIMBAL_MANAGER_STATUS", g.manager_status_rate_hz),
                ("GIMBAL_DEVICE_ATTITUDE_STATUS", g.attitude_status_rate_hz),
                ("GIMBAL_DEVICE_HEARTBEAT", 1.0),
            ):
                self.scheduler.add(name, rate, self._stream_sender(name))

    @classmethod
    def from_scenario(
        cls,
        scenario: Any,
        params: Mapping[str, float] | None = None,
        gimbal: bool | GimbalConfig | None = None,
        **kwargs: Any,
    ) -> SimVehicle:
        """A vehicle at a scenario's start pose, in its wind, seeded by its seed.

        ``scenario`` is a ``sim.scenario.Scenario``; its ``vehicle.takeoff_alt_m`` becomes
        MIS_TAKEOFF_ALT unless ``params`` sets it. The vehicle carries the gimbal of the
        scenario's ``gimbal`` section where it has one; ``gimbal`` True carries one anyway
        (the defaults without a section), a ``GimbalConfig`` that one, False none. Other
        keyword arguments go to the constructor (ports, dynamics, config).
        """
        v, w = scenario.vehicle, scenario.wind
        from_file = gimbal_config_from_scenario(scenario)
        if gimbal is False:
            chosen: GimbalConfig | None = GimbalConfig()
        elif isinstance(gimbal, GimbalConfig):
            chosen = dataclasses.replace(gimbal, enabled=True)
        elif gimbal:
            chosen = from_file or GimbalConfig(enabled=True)
        else:
            chosen = from_file
        if chosen is not None:
            kwargs["config"] = dataclasses.replace(
                kwargs.get("config") or AutopilotConfig(), gimbal=chosen
            )
        config = kwargs.get("config")
        takeoff = (
            {}
            if config is not None and config.autopilot == "ardupilot"
            else {"MIS_TAKEOFF_ALT": float(v.takeoff_alt_m)}
        )
        merged = takeoff | dict(params or {})
        kwargs.setdefault("seed", int(scenario.seed))
        return cls(
            params=merged,
            wind=WindConfig(
                mean_north_m_s=w.mean_north_m_s,
                mean_east_m_s=w.mean_east_m_s,
                gust_std_m_s=w.gust_std_m_s,
                gust_tau_s=w.gust_tau_s,
            ),
            start_north_m=v.start_north_m,
            start_east_m=v.start_east_m,
            start_yaw_deg=v.start_yaw_deg,
            **kwargs,
        )

    # -- lifecycle ------------------------------------------------------------------------

    def __enter__(self) -> SimVehicle:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def start(self) -> None:
        """Open the links and start the threads."""
        if self._threads:
            raise SimVehicleError("SimVehicle already started")
        try:
            for name, port in self._ports.items():
                self.links[name] = MavlinkUdpLink(name, self._host, port)
                self._device_encoders[name] = mavlink.MAVLink(
                    None, srcSystem=1, srcComponent=GIMBAL_DEVICE_COMPID
                )
        except OSError as exc:
            self._close_links()
            raise SimVehicleError(f"cannot open MAVLink UDP socket: {exc}") from exc
        self._t0_monotonic = time.monotonic()
        self._stop.clear()
        for target, name in (
            (self._physics_loop, "sim-physics"),
            (self._receive_loop, "sim-mavlink-rx"),
            (lambda: self.scheduler.run(self._stop), "sim-mavlink-tx"),
        ):
            thread = threading.Thread(target=target, name=name, daemon=True)
            thread.start()
            self._threads.append(thread)
        _LOG.info("sim vehicle sending to %s", ", ".join(self.describe_links()))

    def stop(self) -> None:
        """Stop the threads and close the links (idempotent)."""
        self._stop.set()
        for thread in self._threads:
            thread.join(timeout=2.0)
        self._threads = []
        self._close_links()
        with self._setpoint_lock:
            if self._setpoint_file is not None:
                self._setpoint_file.close()
                self._setpoint_file = None
            if self._command_file is not None:
                self._command_file.close()
                self._command_file = None

    def _close_links(self) -> None:
        for link in self.links.values():
            link.close()
        self.links = {}

    def describe_links(self) -> list[str]:
        """One line per link: its name, local port and where it sends."""
        return [
            f"{name} {link.default_remote[0]}:{link.default_remote[1]} "
            f"(from local port {link.local_port})"
            for name, link in self.links.items()
        ]

    # -- truth for tests ------------------------------------------------------------------

    def truth(self) -> VehicleTruth:
        """The true state now."""
        with self.lock:
            c = self.commander
            s = self._multicopter.state()
            now = time.monotonic()
            mode_changes = tuple(
                (now - (s.t_s - t) / self.config.speed_factor, m) for t, m in c.mode_log
            )
            return VehicleTruth(
                t_s=s.t_s,
                t_monotonic_s=now,
                pose=s.pose,
                velocity_ned_m_s=(s.vel_north_m_s, s.vel_east_m_s, s.vel_down_m_s),
                mode=c.wire_mode.flight_mode,
                px4_mode=c.mode,
                reported_mode=c.reported_mode(),
                armed=c.armed,
                in_air=c.in_air,
                landed_state=c.landed_state,
                home_ned_m=c.home_ned_m,
                battery_remaining_frac=c.battery_state().remaining_frac,
                mode_changes=mode_changes,
                autopilot_mode=c.wire_mode.name,
                gimbal=self.gimbal.attitude() if self.gimbal is not None else None,
                gimbal_control=self.gimbal_control if self.gimbal is not None else None,
            )

    def setpoint_log(self) -> list[SetpointRecord]:
        """Every SET_POSITION_TARGET_LOCAL_NED received, oldest first."""
        with self._setpoint_lock:
            return list(self._setpoints)

    def last_setpoint(self) -> SetpointRecord | None:
        """The newest received setpoint, or None."""
        with self._setpoint_lock:
            return self._setpoints[-1] if self._setpoints else None

    def stream_stats(self) -> list[RateStats]:
        """Achieved send rates of the telemetry streams."""
        return self.scheduler.stats()

    def wait_for(
        self, predicate: Callable[[VehicleTruth], bool], timeout_s: float, poll_s: float = 0.01
    ) -> VehicleTruth | None:
        """Poll ``truth()`` until ``predicate`` holds; the matching truth or None on timeout."""
        deadline = time.monotonic() + timeout_s
        while True:
            truth = self.truth()
            if predicate(truth):
                return truth
            if time.monotonic() >= deadline:
                return None
            time.sleep(poll_s)

    # -- internals used by the handler ----------------------------------------------------

    def record_command(
        self, link: str, source_system: int, command: int, params: list[float], result: int
    ) -> None:
        """Log one received command and its result."""
        p1, p2, p3 = (float(v) for v in params[:3])
        record = CommandRecord(time.monotonic(), link, source_system, command, p1, p2, p3, result)
        with self._setpoint_lock:
            self._command_log.append(record)
            if self._command_file is not None:
                self._command_file.write(",".join(str(v) for v in record) + "\n")

    @property
    def command_log(self) -> list[CommandRecord]:
        """Every command received so far."""
        with self._setpoint_lock:
            return list(self._command_log)

    def record_setpoint(self, msg: Any) -> None:
        """Log one received setpoint message."""
        record = SetpointRecord(
            float(getattr(msg, "arrival_monotonic_s", None) or time.monotonic()),
            int(msg.coordinate_frame),
            float(msg.vx),
            float(msg.vy),
            float(msg.vz),
            float(msg.yaw_rate),
        )
        with self._setpoint_lock:
            self._setpoints.append(record)
            if len(self._setpoints) > _SETPOINT_LOG_MAX:
                del self._setpoints[: _SETPOINT_LOG_MAX // 2]
            if self._setpoint_file is not None:
                self._setpoint_file.write(",".join(repr(v) for v in record) + "\n")

    def gimbal_device_message(self, message: Any, link_name: str) -> ComponentMessage:
        """``message`` as the gimbal device (component 154) sends it on that link."""
        return ComponentMessage(message, self._device_encoders[link_name])

    def gimbal_failed(self) -> bool:
        """SIM_GIMBAL_FAIL is set: the gimbal device neither moves nor talks."""
        return self.gimbal is not None and self.params.get_int("SIM_GIMBAL_FAIL") == 1

    def _gimbal_snapshot(self) -> GimbalSnapshot | None:
        if self.gimbal is None:
            return None
        return GimbalSnapshot(
            config=self.config.gimbal,
            attitude=self.gimbal.attitude(),
            control=self.gimbal_control,
            failed=self.gimbal_failed(),
        )

    def snapshot(self) -> Snapshot:
        """What the telemetry streams report, taken under the lock."""
        with self.lock:
            c = self.commander
            return Snapshot(
                state=self._multicopter.state(),
                reported_mode=c.reported_mode(),
                armed=c.armed,
                landed_state=c.landed_state,
                health_ok=c.health_ok,
                home_ned_m=c.home_ned_m,
                battery=c.battery_state(),
                battery_cells=self.config.battery_cells,
                origin_lat_deg=self.config.home_lat_deg,
                origin_lon_deg=self.config.home_lon_deg,
                origin_alt_amsl_m=self.config.home_alt_amsl_m,
                attitude_nan=self.params.get_int("SIM_ATT_NAN") == 1,
                autopilot=self.config.autopilot,
                gimbal=self._gimbal_snapshot(),
            )

    def _stream_sender(self, name: str) -> Callable[[], None]:
        from_device = name in GIMBAL_DEVICE_STREAMS

        def send() -> None:
            snap = self.snapshot()
            message = build_message(name, snap)
            if message is None:
                return
            for link_name, link in list(self.links.items()):
                link.send(
                    self.gimbal_device_message(message, link_name) if from_device else message
                )
            if name == "HEARTBEAT" and snap.ardupilot and snap.health_ok:
                self._send_home_if_changed(snap)

        return send

    def _send_home_if_changed(self, snap: Snapshot) -> None:
        """ArduPilot streams no HOME_POSITION: it sends one when home is set or moves."""
        if snap.home_ned_m == self._home_sent:
            return
        self._home_sent = snap.home_ned_m
        message = build_message("HOME_POSITION", snap)
        for link in list(self.links.values()):
            link.send(message)

    def _physics_loop(self) -> None:
        period = 1.0 / self.config.physics_rate_hz
        dt_sim = period * self.config.speed_factor
        next_tick = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            steps = 0
            while next_tick <= now and steps < _MAX_CATCH_UP_STEPS:
                with self.lock:
                    self.commander.step(dt_sim)
                    mode = self.commander.wire_mode
                    if self.gimbal is not None:
                        self.gimbal.failed = self.gimbal_failed()
                        self.gimbal.step(dt_sim, self._multicopter.state().yaw_rad)
                if mode is not self._logged_mode:
                    self._logged_mode = mode
                    self.record_command(f"mode:{mode.name}", 0, 0, [0.0, 0.0, 0.0], 0)
                next_tick += period
                steps += 1
            if next_tick <= now:  # too far behind: drop the backlog rather than race
                self.physics_overruns += 1
                next_tick = now + period
            self._stop.wait(max(0.0, next_tick - time.monotonic()))

    def _receive_loop(self) -> None:
        while not self._stop.is_set():
            links = list(self.links.values())
            if not links:
                return
            try:
                ready, _, _ = select.select(links, [], [], 0.1)
            except (OSError, ValueError):
                return  # sockets closed during shutdown
            for link in ready:
                for msg in link.receive():
                    try:
                        self.handler.handle(msg, link)
                    except Exception:  # a bad message must never kill the link
                        _LOG.exception("error handling %s", msg.get_type())
