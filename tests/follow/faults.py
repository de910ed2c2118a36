"""The fault matrix: faults injected into closed-loop sim flights (real MAVSDK core, the sim
vehicle as its own process, a real mosquitto), each judged the same way.

Used by tests/follow/test_fault_matrix.py (one test per fault) and bench/fault_matrix.py
(every fault, one table). A flight: the demo selects and engages the sim's person; after
1 s of following the fault is injected; then, from the fault:

- ``stop_s``: when the app last commanded motion (0 if it never did after the fault);
- ``safe_s``: when the app reached its safe state (HOLD, or for a recorder fault the
  published fault with the flight going on);
- the retained MQTT state read back from the broker (its state and reason);
- the recording read back, and whether it holds the ticks up to the fault.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pymavlink import mavutil

from follow.app.runtime import FollowApp
from follow.core.types import FlightMode, FollowState
from follow.mqtt import MqttSettings
from follow.mqtt.operator_client import read_status
from follow.recording import read_recording
from sim.autopilot import read_command_log, read_setpoint_log
from tests.follow.app_harness import (
    REPO_ROOT,
    app_config,
    free_udp_port,
    running_app,
    wait_until,
)
from tests.follow.mosquitto import MosquittoBroker

__all__ = ["FAULTS", "Fault", "FaultOutcome", "fly_with_fault"]

_FOLLOW_BEFORE_FAULT_S = 1.0
# Another's mode change is seen only in the autopilot's 1 Hz HEARTBEAT, which a real PX4
# showed about 0.5 s after the change (the sim models both): 0.5 to 1.5 s. Meanwhile the
# autopilot, in that mode, ignores offboard setpoints.
_MODE_SEEN_S = 1.6
_WATCH_AFTER_SAFE_S = 1.0
_SAFE_TIMEOUT_S = 8.0


@dataclass(frozen=True)
class FaultOutcome:
    """What one faulted flight showed (times in seconds from the fault)."""

    fault: str
    expected: str
    stop_s: float | None
    safe_s: float | None
    state_published: str | None
    reason_published: str
    recording_ticks_before_fault: int
    recording_damaged_lines: int
    motion_after_safe: int
    notes: str = ""
    exit_s: float | None = None  # a `follow run` process: its exit, from the signal (s)
    recording_expected: bool = True  # False where the app refused before recording

    @property
    def recording_intact(self) -> bool:
        """The recording holds the flight up to the fault."""
        return self.recording_ticks_before_fault > 0

    def row(self) -> list[str]:
        """One line of the matrix table."""
        recording = (
            "-" if not self.recording_expected else ("yes" if self.recording_intact else "NO")
        )
        return [
            self.fault,
            self.expected,
            "-" if self.stop_s is None else f"{self.stop_s:.2f}",
            "-" if self.safe_s is None else f"{self.safe_s:.2f}",
            "-" if self.exit_s is None else f"{self.exit_s:.2f}",
            f"{self.state_published} ({self.reason_published})",
            recording,
            str(self.motion_after_safe),
        ]


@dataclass
class FaultContext:
    """What an injection may touch: the running app, its config, the broker, the relay."""

    app: FollowApp
    broker: MosquittoBroker
    tmp: Path
    gcs_port: int | None = None
    relay: UdpRelay | None = None
    t_fault: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)


Inject = Callable[[FaultContext], Awaitable[None]]


@dataclass(frozen=True)
class Fault:
    """One fault: how to inject it, what is safe, and how long the app may take."""

    name: str
    expected: str
    inject: Inject
    overrides: tuple[str, ...] = ()
    safe: Callable[[FaultContext], bool] = lambda ctx: ctx.app.state == FollowState.HOLD
    restore: Inject | None = None
    max_safe_s: float = 1.0
    max_stop_s: float = 1.0  # motion commanded at most this long after the fault
    flight_goes_on: bool = False
    needs_relay: bool = False
    needs_gcs: bool = False
    safe_at_vehicle: bool = False  # judged by the vehicle's own setpoint log (the loop hangs)
    process_signal: int | None = None  # sent to a `follow run` process instead
    to_group: bool = False  # the signal to the process group, as a terminal's Ctrl-C
    vehicle_gone: bool = False  # the sim vehicle killed first, its link lost, then the signal
    before_flight: bool = False  # the fault exists before `follow run` starts
    max_exit_s: float | None = None  # a `follow run` process exits within this of the signal


# ---- a UDP relay between the vehicle and the app, which can drop everything ------------


class UdpRelay:
    """Forwards MAVLink between the sim vehicle and the app; ``drop_for(s)`` blackholes
    both directions for a while (a radio link fading out)."""

    def __init__(self, app_port: int) -> None:
        self.app_port = app_port
        self.vehicle_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.vehicle_side.bind(("127.0.0.1", 0))
        self.port = int(self.vehicle_side.getsockname()[1])  # the vehicle sends here
        self.app_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.app_side.bind(("127.0.0.1", 0))
        self._vehicle_addr: tuple[str, int] | None = None
        self._drop_until = 0.0
        self.dropped = 0
        self._stop = threading.Event()
        self._threads = [
            threading.Thread(target=self._pump, args=(True,), daemon=True),
            threading.Thread(target=self._pump, args=(False,), daemon=True),
        ]

    def drop_for(self, seconds: float) -> None:
        """Drop every packet, both ways, for ``seconds``."""
        self._drop_until = time.monotonic() + seconds

    def _pump(self, from_vehicle: bool) -> None:
        src = self.vehicle_side if from_vehicle else self.app_side
        src.settimeout(0.2)
        while not self._stop.is_set():
            try:
                data, addr = src.recvfrom(65536)
            except TimeoutError:
                continue
            except OSError:
                return
            if from_vehicle:
                self._vehicle_addr = addr
            if time.monotonic() < self._drop_until:
                self.dropped += 1
                continue
            with contextlib.suppress(OSError):
                if from_vehicle:
                    self.app_side.sendto(data, ("127.0.0.1", self.app_port))
                elif self._vehicle_addr is not None:
                    self.vehicle_side.sendto(data, self._vehicle_addr)

    def __enter__(self) -> UdpRelay:
        for t in self._threads:
            t.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(2.0)
        self.vehicle_side.close()
        self.app_side.close()


# ---- the injections ----------------------------------------------------------------------


def _vehicle_pid(ctx: FaultContext) -> int:
    process = ctx.app.vehicle_process
    assert process is not None and process.pid is not None, "the sim vehicle is not a child"
    return int(process.pid)


async def _sigstop_vehicle(ctx: FaultContext) -> None:
    os.kill(_vehicle_pid(ctx), signal.SIGSTOP)


async def _sigcont_vehicle(ctx: FaultContext) -> None:
    os.kill(_vehicle_pid(ctx), signal.SIGCONT)


async def _drop_udp(ctx: FaultContext) -> None:
    assert ctx.relay is not None
    ctx.relay.drop_for(2.0)


async def _restart_vehicle(ctx: FaultContext) -> None:
    await asyncio.to_thread(ctx.app.vehicle_process.restart)


async def _stop_broker(ctx: FaultContext) -> None:
    await asyncio.to_thread(ctx.broker.stop)


async def _start_broker(ctx: FaultContext) -> None:
    await asyncio.to_thread(ctx.broker.start)


def _camera(fault: str | None) -> Inject:
    async def inject(ctx: FaultContext) -> None:
        ctx.app.source.inject_fault(fault)  # type: ignore[union-attr]

    return inject


def _tracker(kind: str) -> Inject:
    async def inject(ctx: FaultContext) -> None:
        assert ctx.app.worker is not None
        tracker = ctx.app.worker._tracker
        real_update = tracker.update

        def faulty(frame: Any) -> Any:
            if kind == "raises":
                raise RuntimeError("injected tracker failure")
            result = real_update(frame)
            box = (
                (math.nan, math.nan, math.nan, math.nan)
                if kind == "nan"
                else (-5e6, 3e9, 1e-9, 7e8)
            )
            return dataclasses.replace(result, box_xywh=box)

        tracker.update = faulty

    return inject


async def _pilot_hold(ctx: FaultContext) -> None:
    assert ctx.gcs_port is not None
    pilot = mavutil.mavlink_connection(f"udpin:127.0.0.1:{ctx.gcs_port}", source_system=255)
    try:
        await asyncio.to_thread(pilot.wait_heartbeat, timeout=10)
        ctx.t_fault = time.monotonic()
        pilot.mav.command_long_send(1, 1, 176, 0, 1 | 128, 4, 3, 0, 0, 0, 0)  # AUTO.LOITER
    finally:
        ctx.extra["gcs"] = pilot  # closed by _close_gcs


def _set_vehicle_param(ctx: FaultContext, name: str, value: float, is_int: bool) -> None:
    """PARAM_SET from a ground station on the vehicle's GCS link (ints as PX4 packs them)."""
    from sim.autopilot.params import encode_param_value

    assert ctx.gcs_port is not None
    gcs = ctx.extra.get("gcs")
    if gcs is None:
        gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{ctx.gcs_port}", source_system=255)
        gcs.wait_heartbeat(timeout=10)
        ctx.extra["gcs"] = gcs
    kind = mavutil.mavlink.MAV_PARAM_TYPE_INT32 if is_int else mavutil.mavlink.MAV_PARAM_TYPE_REAL32
    for _ in range(3):  # UDP: say it thrice, the vehicle answers each with PARAM_VALUE
        gcs.mav.param_set_send(1, 1, name.encode(), encode_param_value(value, is_int), kind)


async def _attitude_nan(ctx: FaultContext) -> None:
    await asyncio.to_thread(_set_vehicle_param, ctx, "SIM_ATT_NAN", 1, True)
    ctx.t_fault = time.monotonic()


async def _attitude_ok(ctx: FaultContext) -> None:
    await asyncio.to_thread(_set_vehicle_param, ctx, "SIM_ATT_NAN", 0, True)
    await _close_gcs(ctx)


async def _gimbal_silent(ctx: FaultContext) -> None:
    """The gimbal device stops moving and reporting (the sim's SIM_GIMBAL_FAIL)."""
    await asyncio.to_thread(_set_vehicle_param, ctx, "SIM_GIMBAL_FAIL", 1, True)
    ctx.t_fault = time.monotonic()


async def _gimbal_back(ctx: FaultContext) -> None:
    await asyncio.to_thread(_set_vehicle_param, ctx, "SIM_GIMBAL_FAIL", 0, True)
    await _close_gcs(ctx)


async def _drain_battery(ctx: FaultContext) -> None:
    """Drain the pack in seconds; the fault begins when the vehicle's failsafe acts."""
    await asyncio.to_thread(_set_vehicle_param, ctx, "SIM_BAT_MIN_PCT", 6.0, False)
    await asyncio.to_thread(_set_vehicle_param, ctx, "SIM_BAT_DRAIN", 5.0, False)
    log = ctx.extra["command_log"]

    def failsafe_at() -> float | None:
        if not Path(log).exists():
            return None
        for c in read_command_log(log):
            if c.mode_entered in ("RTL", "LAND") and c.t_monotonic_s > ctx.t_fault:
                return c.t_monotonic_s
        return None

    await wait_until(lambda: failsafe_at() is not None, 20.0, "the battery failsafe")
    t = failsafe_at()
    assert t is not None
    ctx.t_fault = t


async def _close_gcs(ctx: FaultContext) -> None:
    gcs = ctx.extra.pop("gcs", None)
    if gcs is not None:
        gcs.close()


_FENCE_M = 6.0
_GIMBAL_SCENARIO = REPO_ROOT / "configs" / "scenarios" / "walking_person_gimbal.yaml"


async def _cross_fence(ctx: FaultContext) -> None:
    def outside() -> bool:
        tel = ctx.app.link.telemetry()  # type: ignore[union-attr]
        return math.hypot(tel.north_m, tel.east_m) > _FENCE_M

    await wait_until(outside, 30.0, "the vehicle at the geofence", poll_s=0.005)
    ctx.t_fault = time.monotonic()


async def _hang_loop(ctx: FaultContext) -> None:
    ctx.app.block_control_loop(1.5)


async def _disk_full(ctx: FaultContext) -> None:
    """Every file of the recording now writes to /dev/full (ENOSPC), as a full disk."""
    recorder = ctx.app.recorder
    assert recorder is not None
    folder = str(recorder.flight_dir)
    full = os.open("/dev/full", os.O_WRONLY)
    try:
        for name in os.listdir("/proc/self/fd"):
            with contextlib.suppress(OSError):
                if os.readlink(f"/proc/self/fd/{name}").startswith(folder):
                    os.dup2(full, int(name))
    finally:
        os.close(full)


def _start_sim_vehicle(port: int) -> subprocess.Popen[bytes]:
    """Another ``follow sim-vehicle`` sending to ``port``: a SITL left running."""
    env = {**os.environ, "PYTHONPATH": str(REPO_ROOT)}
    return subprocess.Popen(
        [sys.executable, "-m", "follow", "sim-vehicle", "--api-port", str(port),
         "--gcs-port", "0", "--exit-with-parent", str(os.getpid())],
        cwd=REPO_ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        start_new_session=True,
    )  # fmt: skip


async def _second_autopilot(ctx: FaultContext) -> None:
    """A second sim vehicle starts sending to the app's port; the fault begins with its
    first datagram there."""
    link = ctx.app.link
    assert link is not None and link.transport is not None
    port = link.transport.address[1]
    known = set(link.transport.first_heard())
    ctx.extra["intruder"] = _start_sim_vehicle(port)

    def intruder_heard() -> float | None:
        new = {a: t for a, t in link.transport.first_heard().items() if a not in known}  # type: ignore[union-attr]
        return min(new.values()) if new else None

    await wait_until(lambda: intruder_heard() is not None, 30.0, "the second autopilot")
    t = intruder_heard()
    assert t is not None
    ctx.t_fault = t


async def _stop_second_autopilot(ctx: FaultContext) -> None:
    proc = ctx.extra.pop("intruder", None)
    if proc is not None:
        proc.kill()
        await asyncio.to_thread(proc.wait, 10.0)


async def _no_inject(ctx: FaultContext) -> None:
    """The fault is a signal to a whole ``follow run`` process (``Fault.process_signal``)."""


def _recorder_fault_published(ctx: FaultContext) -> bool:
    return any(f.startswith("recorder:") for f in ctx.app.faults)


FAULTS: dict[str, Fault] = {
    f.name: f
    for f in (
        Fault(
            "link lost (vehicle SIGSTOP)", "HOLD: telemetry stale",
            _sigstop_vehicle, restore=_sigcont_vehicle,
        ),
        Fault(
            "UDP dropped 2 s", "HOLD: telemetry stale", _drop_udp, needs_relay=True,
        ),
        Fault(
            "vehicle restarted", "HOLD: link lost; never re-arms", _restart_vehicle,
        ),
        Fault(
            "broker stopped", "HOLD (mqtt.on_broker_lost: hold)", _stop_broker,
            overrides=("mqtt.on_broker_lost=hold",), restore=_start_broker,
        ),
        Fault(
            "camera stalls", "zero at once; HOLD after camera_stall_hold_s",
            _camera("stall"), restore=_camera(None), max_safe_s=2.6,
        ),
        Fault(
            "camera blank frames", "LOST, zero; HOLD after lost_hold_s",
            _camera("blank"), restore=_camera(None), max_safe_s=3.6,
        ),
        Fault(
            "camera corrupt frames", "LOST, zero; HOLD after lost_hold_s",
            _camera("corrupt"), restore=_camera(None), max_safe_s=3.6,
        ),
        Fault(
            "tracker raises", "LOST, zero; fault published; HOLD after lost_hold_s",
            _tracker("raises"), max_safe_s=3.6,
        ),
        Fault(
            "tracker NaN boxes", "LOST, zero; HOLD after lost_hold_s",
            _tracker("nan"), max_safe_s=3.6,
        ),
        Fault(
            "tracker absurd boxes", "LOST, zero; HOLD after lost_hold_s",
            _tracker("absurd"), max_safe_s=3.6,
        ),
        Fault(
            "attitude NaN in telemetry", "zero at once; HOLD: telemetry invalid",
            _attitude_nan, restore=_attitude_ok, needs_gcs=True,
        ),
        Fault(
            "battery low (vehicle failsafe)", "the autopilot's RTL; app yields (HOLD)",
            _drain_battery, restore=_close_gcs, needs_gcs=True, max_safe_s=_MODE_SEEN_S,
            max_stop_s=_MODE_SEEN_S,
            # The app's own low-battery hold (20 % by default) comes before PX4's critical
            # level (7 %): lowered here, so that the autopilot's failsafe acts first.
            overrides=("safety.min_battery_pct=3",),
        ),
        Fault(
            "pilot mode change", "HOLD: yields, no mode commanded", _pilot_hold,
            restore=_close_gcs, needs_gcs=True, max_safe_s=_MODE_SEEN_S,
            max_stop_s=_MODE_SEEN_S,
        ),
        Fault(
            "gimbal stops reporting", "zero, HOLD: gimbal stopped reporting; control "
            "released", _gimbal_silent, restore=_gimbal_back, needs_gcs=True,
            overrides=("gimbal.enabled=true", f"sim.scenario={_GIMBAL_SCENARIO}"),
        ),
        Fault(
            "geofence breach", "HOLD", _cross_fence,
            overrides=(f"safety.geofence_radius_m={_FENCE_M}",),
        ),
        Fault(
            "event loop hangs 1.5 s", "dead-man: zero, Hold at the vehicle", _hang_loop,
            safe=lambda ctx: ctx.app.deadman.trips > 0, safe_at_vehicle=True,
        ),
        Fault(
            "SIGTERM to follow run", "disengage, Hold; exit 0; recording complete", _no_inject,
            process_signal=signal.SIGTERM,
        ),
        Fault(
            "SIGKILL to follow run", "autopilot's offboard-loss failsafe; recording replays",
            _no_inject, process_signal=signal.SIGKILL, max_safe_s=1.6,
        ),
        Fault(
            "SIGINT to the process group", "the app alone gets it: Hold; exit 0; recording "
            "complete", _no_inject, process_signal=signal.SIGINT, to_group=True,
            max_exit_s=60.0,
        ),
        Fault(
            "SIGTERM with the vehicle gone", "exit within 5 s; recording complete",
            _no_inject, process_signal=signal.SIGTERM, vehicle_gone=True, max_exit_s=5.0,
        ),
        Fault(
            "second autopilot in flight", "zero, HOLD: second autopilot on the link",
            _second_autopilot, restore=_stop_second_autopilot,
        ),
        Fault(
            "second autopilot before engage", "refused in one line, exit 2; no take-off",
            _no_inject, before_flight=True, max_safe_s=30.0,
        ),
        Fault(
            "recorder disk full", "flight goes on; fault published", _disk_full,
            safe=_recorder_fault_published, flight_goes_on=True,
        ),
    )
}  # fmt: skip


# ---- one flight ------------------------------------------------------------------------------


async def _retained_state(broker: MosquittoBroker) -> dict[str, Any] | None:
    settings = MqttSettings(port=broker.port, prefix="siamfollow", vehicle_id="sim1")
    found = await read_status(settings, timeout_s=3.0)
    state = found.get("state")
    return state if isinstance(state, dict) else None


def _moving(result: dict[str, Any]) -> bool:
    """A tick that commanded motion: the vehicle's, or the gimbal's."""
    cmd = result.get("safe_command") or {}
    gimbal = result.get("gimbal_command") or {}
    vehicle = bool(result.get("sending")) and any(
        abs(float(cmd.get(k) or 0.0)) > 1e-6
        for k in ("forward_m_s", "right_m_s", "down_m_s", "yaw_rate_deg_s")
    )
    return vehicle or any(abs(float(v or 0.0)) > 1e-6 for v in gimbal.values())


def _vehicle_moving(record: Any) -> bool:
    return math.hypot(record.vx, record.vy, record.vz) + abs(record.yaw_rate_rad_s) > 1e-6


async def fly_with_fault(fault: Fault, broker: MosquittoBroker, tmp: Path) -> FaultOutcome:
    """Fly the sim, inject ``fault`` after 1 s of following, judge the app's answer."""
    if fault.before_flight:
        return await asyncio.to_thread(_conflict_before_flight, fault, tmp)
    if fault.process_signal is not None:
        return await asyncio.to_thread(_signal_flight, fault, broker, tmp)
    rec_dir = tmp / "recordings"
    overrides = [
        "recorder.enabled=true", f"recorder.out_dir={rec_dir}", "recorder.video=false",
        "flight.takeoff_alt_m=5",  # engaged sooner (the follow height is climbed to after)
        *fault.overrides,
    ]  # fmt: skip
    gcs_port = free_udp_port() if fault.needs_gcs else None
    if gcs_port is not None:
        overrides.append(f"sim.gcs_port={gcs_port}")
    relay: UdpRelay | None = None
    if fault.needs_relay:
        app_port = free_udp_port()
        relay = UdpRelay(app_port)
        overrides += [f"sim.api_port={relay.port}", f"flight.url=udpin://127.0.0.1:{app_port}"]
    setpoint_log, command_log = tmp / "vehicle-setpoints.csv", tmp / "vehicle-commands.csv"
    config = app_config(
        *overrides, mqtt_port=broker.port, setpoint_log=setpoint_log, command_log=command_log
    )
    stack = contextlib.ExitStack()
    if relay is not None:
        stack.enter_context(relay)
    with stack:
        async with running_app(config) as (app, _task):
            ctx = FaultContext(app, broker, tmp, gcs_port, relay)
            ctx.extra["command_log"] = command_log
            await wait_until(lambda: app.state == FollowState.FOLLOWING, 40.0, "FOLLOWING")
            await asyncio.sleep(_FOLLOW_BEFORE_FAULT_S)
            ctx.t_fault = time.monotonic()
            await fault.inject(ctx)  # may move t_fault to when the fault really began
            safe_at: float | None
            try:
                safe_at = await wait_until(lambda: fault.safe(ctx), _SAFE_TIMEOUT_S, "safe")
            except AssertionError:
                safe_at = None
            await asyncio.sleep(_WATCH_AFTER_SAFE_S)
            if fault.restore is not None:
                await fault.restore(ctx)
                if fault.name == "broker stopped":
                    await app.mqtt.wait_connected(15.0)
                    await asyncio.sleep(1.0)
            state = await _retained_state(broker)
            t_fault = ctx.t_fault
            notes = ""
            if app.vehicle_process is not None and fault.name == "vehicle restarted":
                await asyncio.sleep(3.0)
                tel = app.link.telemetry()  # type: ignore[union-attr]
                notes = f"vehicle after restart: armed={tel.armed}, mode={tel.flight_mode.value}"
                if tel.armed or tel.flight_mode == FlightMode.OFFBOARD:
                    notes += " (RE-ARMED)"
    flights = sorted(rec_dir.glob("flight-*"))
    rec = read_recording(flights[-1])
    results = [r for r in rec.results if "t_s" in r]
    before = sum(1 for r in results if float(r["t_s"]) <= t_fault)
    moving_after = [float(r["t_s"]) for r in results if float(r["t_s"]) > t_fault and _moving(r)]
    stop_s = (max(moving_after) - t_fault) if moving_after else 0.0
    safe_s = None if safe_at is None else max(0.0, safe_at - t_fault)
    late = 0
    if safe_at is not None and not fault.flight_goes_on:
        late = sum(1 for t in moving_after if t > safe_at + 0.05)
    if fault.safe_at_vehicle:  # the app's loop was blocked: the vehicle's log tells
        received = [r for r in read_setpoint_log(setpoint_log) if r.t_monotonic_s > t_fault]
        zero = [r.t_monotonic_s for r in received if not _vehicle_moving(r)]
        safe_s = (zero[0] - t_fault) if zero else None
        late = sum(1 for r in received if zero and r.t_monotonic_s > zero[0] and _vehicle_moving(r))
    if fault.name.startswith(("battery", "pilot")):
        from_app = [
            c for c in read_command_log(command_log)
            if c.link == "api" and c.is_mode_command and c.t_monotonic_s > t_fault
        ]  # fmt: skip
        notes = (
            notes + "; " if notes else ""
        ) + f"modes commanded by the app after: {len(from_app)}"
    if fault.flight_goes_on:
        stop_s = None  # the flight goes on: motion is expected
    return FaultOutcome(
        fault=fault.name,
        expected=fault.expected,
        stop_s=stop_s,
        safe_s=safe_s,
        state_published=(state or {}).get("state"),
        reason_published=str((state or {}).get("reason", "")),
        recording_ticks_before_fault=before,
        recording_damaged_lines=rec.damaged_lines,
        motion_after_safe=late,
        notes=notes,
    )


# ---- a signal to a whole `follow run` process -------------------------------------------


def _signal_flight(fault: Fault, broker: MosquittoBroker, tmp: Path) -> FaultOutcome:
    """``follow run`` as its own process (its sim vehicle a child of it); once it has
    followed for 1 s, send ``fault.process_signal``. Judged at the vehicle: its setpoint
    log and its own mode changes (command log), and the recording left behind."""
    from follow.replay import ReplaySettings, run_replay

    assert fault.process_signal is not None
    port = free_udp_port()
    # `follow run --out DIR` records under DIR/recordings.
    rec_dir, sp_log, cmd_log = tmp / "run" / "recordings", tmp / "sp.csv", tmp / "cmd.csv"
    env = {**os.environ, "PYTHONPATH": str(REPO_ROOT)}
    args = [
        sys.executable, "-m", "follow", "run", "--out", str(tmp / "run"), "--no-status",
        "--no-video", "--set", f"sim.api_port={port}",
        "--set", f"flight.url=udpin://127.0.0.1:{port}", "--set", "flight.land_on_exit=false",
        "--set", "tracker.type=oracle", "--set", "recorder.enabled=true",
        "--set", "recorder.video=false",
        "--set", "mqtt.enabled=true", "--set", f"mqtt.port={broker.port}",
        "--set", f"sim.vehicle_setpoint_log={sp_log}",
        "--set", f"sim.vehicle_command_log={cmd_log}",
    ]  # fmt: skip
    proc = subprocess.Popen(
        args, cwd=REPO_ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        start_new_session=True, text=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 90.0
        following_since: float | None = None
        while time.monotonic() < deadline and proc.poll() is None:
            state = asyncio.run(_retained_state(broker)) or {}
            if state.get("state") == "FOLLOWING":
                following_since = following_since or time.monotonic()
                if time.monotonic() - following_since >= _FOLLOW_BEFORE_FAULT_S:
                    break
            time.sleep(0.2)
        else:
            raise AssertionError(f"follow run did not follow: {proc.stderr.read()[-2000:]}")  # type: ignore[union-attr]
        if fault.vehicle_gone:  # the vehicle dies first; the app sees its link go
            for child in _children(proc.pid):
                os.kill(child, signal.SIGKILL)
            time.sleep(2.0)
        t_fault = time.monotonic()
        if fault.to_group:  # as a terminal's Ctrl-C: the whole foreground group
            os.killpg(proc.pid, fault.process_signal)
        else:
            proc.send_signal(fault.process_signal)
        exit_s: float | None = None
        try:
            proc.wait(timeout=90.0)
            exit_s = time.monotonic() - t_fault
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10.0)
        time.sleep(_WATCH_AFTER_SAFE_S + 1.0)  # the vehicle's own failsafe acts meanwhile
        found = asyncio.run(
            read_status(MqttSettings(port=broker.port, prefix="siamfollow", vehicle_id="sim1"))
        )
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)  # whatever is left: the sim vehicle
    received = [r for r in read_setpoint_log(sp_log) if r.t_monotonic_s > t_fault]
    moving = [r.t_monotonic_s for r in received if _vehicle_moving(r)]
    stop_s = (max(moving) - t_fault) if moving else 0.0
    modes = [
        (c.t_monotonic_s, c.mode_entered)
        for c in read_command_log(cmd_log)
        if c.mode_entered is not None and c.t_monotonic_s > t_fault
    ]
    safe = [t for t, mode in modes if mode != "OFFBOARD"]
    safe_s = (safe[0] - t_fault) if safe else None
    late = sum(1 for t in moving if safe and t > safe[0] + 0.05)
    flights = sorted(rec_dir.glob("flight-*"))
    rec = read_recording(flights[-1])
    results = [r for r in rec.results if "t_s" in r]
    before = sum(1 for r in results if float(r["t_s"]) <= t_fault)
    summary = run_replay(tmp / "replay", ReplaySettings(progress=False), source=flights[-1])
    availability = (found.get("availability") or {}).get("status")
    state = found.get("state") or {}
    notes = (
        f"exit {proc.returncode}; vehicle modes after: {[m for _, m in modes]}; "
        f"recording complete={rec.complete}; replayed {summary['ticks']} ticks; "
        f"damage {summary['input_damage']}"
    )
    published = (
        state.get("state")
        if availability == "online" or fault.process_signal in (signal.SIGTERM, signal.SIGINT)
        else f"availability {availability}"
    )
    if fault.vehicle_gone:  # nobody is left to hold: the app's own state tells
        safe_s = 0.0 if state.get("state") in ("HOLD", "TRACKING") else None
    return FaultOutcome(
        fault=fault.name,
        expected=fault.expected,
        stop_s=stop_s,
        safe_s=safe_s,
        state_published=published,
        reason_published=str(state.get("reason", "")),
        recording_ticks_before_fault=before if summary["ticks"] > 0 else 0,
        recording_damaged_lines=rec.damaged_lines,
        motion_after_safe=late,
        notes=notes,
        exit_s=exit_s,
    )


def _children(pid: int) -> list[int]:
    """The child processes of ``pid`` (Linux ``/proc``)."""
    found: list[int] = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        with contextlib.suppress(OSError):
            found += [int(c) for c in (task / "children").read_text().split()]
    return found


# ---- a second autopilot on the link before `follow run` starts ---------------------------


def _conflict_before_flight(fault: Fault, tmp: Path) -> FaultOutcome:
    """A sim vehicle already sends to the port (a SITL left running) when ``follow run``
    starts its own: the app must refuse in one line, exit 2, and never arm or take off."""
    port = free_udp_port()
    cmd_log = tmp / "cmd.csv"
    intruder = _start_sim_vehicle(port)
    env = {**os.environ, "PYTHONPATH": str(REPO_ROOT)}
    args = [
        sys.executable, "-m", "follow", "run", "--out", str(tmp / "run"), "--no-status",
        "--no-video", "--set", f"sim.api_port={port}",
        "--set", f"flight.url=udpin://127.0.0.1:{port}", "--set", "tracker.type=oracle",
        "--set", f"sim.vehicle_command_log={cmd_log}",
    ]  # fmt: skip
    try:
        time.sleep(3.0)  # the stand-in is up and sending
        t_start = time.monotonic()
        run = subprocess.run(
            args, cwd=REPO_ROOT, env=env, capture_output=True, text=True, timeout=120.0
        )
        exit_s = time.monotonic() - t_start
    finally:
        intruder.kill()
        intruder.wait(timeout=10.0)
    lines = [line for line in run.stderr.splitlines() if line.startswith("follow run:")]
    from_app = [c for c in read_command_log(cmd_log) if c.link == "api"] if cmd_log.exists() else []
    arm_or_takeoff = [c for c in from_app if c.command in (400, 22)]  # ARM_DISARM, NAV_TAKEOFF
    refused = run.returncode == 2 and len(lines) == 1 and "two autopilots" in lines[0]
    return FaultOutcome(
        fault=fault.name,
        expected=fault.expected,
        stop_s=0.0,
        safe_s=exit_s if refused else None,
        state_published=f"exit {run.returncode}",
        reason_published=lines[0] if lines else run.stderr.strip()[-300:],
        recording_ticks_before_fault=0,
        recording_damaged_lines=0,
        motion_after_safe=len(arm_or_takeoff),
        notes=f"arm or take-off commands from the app: {len(arm_or_takeoff)}",
        exit_s=exit_s,
        recording_expected=False,
    )
