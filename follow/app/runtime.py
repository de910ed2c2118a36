"""``FollowApp``: the asyncio process that follows a target.

Resources are opened in this order and closed in reverse (an ``AsyncExitStack``): the
sim vehicle (sim only), the flight link, the frame source, the tracking worker, the
watchdog, the recorder, the ground station's camera link, the MQTT link and the operator
page (``follow.operator_ui``). The loops then run in one ``asyncio.TaskGroup``:

- the control loop (``flight.setpoint_hz``): telemetry, tracker results, the estimator,
  the controller and the safety supervisor, then one setpoint (zero unless FOLLOWING);
- the command loop: MQTT commands answered ``accepted`` or ``rejected`` with a reason
  (the page and the ground station hand theirs to the same ``CommandHandler``);
- the state publisher, the preview publisher and the status line.

Frames never touch the event loop: the frame pump thread hands them to the tracking
worker thread (newest wins) and to the recorder and the annotated video. The watchdog
thread stops the vehicle if the control loop misses its deadline. Shutdown (duration,
SIGINT, SIGTERM) disengages, then holds or lands as configured.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import gc
import logging
import math
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from follow.app import publishing
from follow.app.demo_operator import auto_select
from follow.app.frames import FramePump
from follow.app.live import LiveState
from follow.app.priority import GIL_SWITCH_INTERVAL_S
from follow.app.tracking import TrackingWorker
from follow.app.watchdog import Watchdog
from follow.commands.handler import CommandHandler, command_loop, frame_within, validate_set_params
from follow.config import AppConfig, ConfigError, config_digest
from follow.control.controller import FollowController
from follow.core.frame_time import monotonic_of
from follow.core.types import (
    FlightMode,
    FollowState,
    Frame,
    TargetEstimate,
    Telemetry,
    TrackUpdate,
    VelocityCommand,
)
from follow.estimation.estimator import TargetEstimator
from follow.estimation.speed_ratio import SpeedRatioEstimator
from follow.flight_link import FlightLinkError, MavsdkFlightLink
from follow.flight_link.blocking import DaemonExecutor
from follow.mqtt.commands import CancelCommand, SelectCommand, SelectionKind
from follow.outputs import summary
from follow.outputs.metrics import RunMetrics
from follow.outputs.report import (
    AnnotatedVideoWriter,
    annotate_frame,
)
from follow.pipeline.search import lost_target_pixel
from follow.safety import actions as act
from follow.safety.deadman import DeadManSwitch
from follow.safety.supervisor import SafetySupervisor
from follow.sources import FrameSource, make_source, pose_from_telemetry
from follow.tracking.backends import build_frame_tracker, weights_identity

__all__ = ["AppOptions", "FollowApp"]

_log = logging.getLogger(__name__)

_MAX_FAULTS = 100  # the newest faults kept (fault_count counts them all)
_FINAL_PUBLISH_S = 2.0


@dataclass(frozen=True)
class AppOptions:
    """How one run is launched (the command line's part, beside the config)."""

    out_dir: Path | None = None
    duration_s: float | None = None
    wait_select: bool = False
    auto_engage: bool = True
    status_line: bool = False
    write_video: bool = True
    install_signal_handlers: bool = True


class FollowApp:
    """One follow-me process; ``await app.run()`` returns the run summary."""

    def __init__(
        self,
        config: AppConfig,
        options: AppOptions | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.config = config
        self.options = options or AppOptions()
        self.clock = clock
        self.supervisor = SafetySupervisor(config.effective_safety())
        self.controller = FollowController(config.controller, config.safety)
        self.speed_ratio = SpeedRatioEstimator(initial_ratio=config.controller.speed_ratio_initial)
        self.metrics = RunMetrics(
            follow_distance_m=config.controller.follow_distance_m,
            settle_s=config.controller.settle_s,
        )
        self.live = LiveState()
        self.stop_event = asyncio.Event()
        self.ready = asyncio.Event()
        self.vehicle: Any = None  # sim.autopilot.SimVehicle when run in-process
        self.vehicle_process: Any = None  # SimVehicleProcess when the sim vehicle is a child
        self.scenario: Any = None
        self.link: MavsdkFlightLink | None = None
        self.source: FrameSource | None = None
        self.worker: TrackingWorker | None = None
        self.pump: FramePump | None = None
        self.mqtt: Any = None
        self.recorder: Any = None
        self.estimator: TargetEstimator | None = None
        self.watchdog: Watchdog | None = None
        self.deadman = DeadManSwitch(
            config.safety.watchdog_deadline_s, 1.0 / config.flight.setpoint_hz
        )
        self._world_t0_s: float | None = None
        self._video: AnnotatedVideoWriter | None = None
        self._start_s = clock()
        self._stop_reason = ""
        self._force_stop = threading.Event()  # a second signal: the shutdown waits no longer
        self._block_next_tick_s = 0.0
        self._event_loop: asyncio.AbstractEventLoop | None = None
        self.sampler = summary.TrajectorySampler(self.metrics)
        self.faults: collections.deque[str] = collections.deque(maxlen=_MAX_FAULTS)
        self.fault_count = 0
        self._policy_tasks: set[asyncio.Task[Any]] = set()
        self.commands = CommandHandler(self, self._record_exchange)
        self.ui: Any = None  # follow.operator_ui.OperatorServer when ui.enabled
        self._gcs_requests = 0
        self._recorder_fault = False
        self._conflict_reported = False
        self._fault_logged_s: dict[str, float] = {}

    # ---- test and operator hooks -----------------------------------------------------

    def block_control_loop(self, seconds: float) -> None:
        """Make the next control tick block the event loop (the dead-man's test)."""
        self._block_next_tick_s = seconds

    def request_stop(self, reason: str) -> None:
        """Ask the run to end (safe shutdown)."""
        if not self.stop_event.is_set():
            self._stop_reason = reason
            self.stop_event.set()

    def _on_signal(self, name: str) -> None:
        """The first SIGINT or SIGTERM stops the run safely; a second ends the shutdown's
        waits at once (the recording is still closed)."""
        if self.stop_event.is_set():
            if not self._force_stop.is_set():
                _log.warning("%s again: ending the shutdown now", name)
            self._force_stop.set()
            return
        self.request_stop(f"signal {name}")

    @property
    def state(self) -> FollowState:
        """The follow state."""
        return self.supervisor.state

    def world_time_s(self) -> float:
        """Time in the sim world (the target stands still until the app is ready)."""
        if self._world_t0_s is None:
            return 0.0
        return max(0.0, self.clock() - self._world_t0_s)

    # ---- the run ---------------------------------------------------------------------

    async def run(self) -> dict[str, Any]:
        """Open everything, follow until stopped, shut down safely; the summary."""
        self._event_loop = asyncio.get_running_loop()
        # Blocking calls (MAVSDK's among them) on daemon threads: one that never returns
        # must not keep the process from exiting after a signal.
        self._event_loop.set_default_executor(DaemonExecutor(max_workers=16, name="app-call"))
        switch_interval_s = sys.getswitchinterval()
        sys.setswitchinterval(min(switch_interval_s, GIL_SWITCH_INTERVAL_S))
        try:
            return await self._run()
        finally:
            sys.setswitchinterval(switch_interval_s)

    async def _run(self) -> dict[str, Any]:
        if self.options.install_signal_handlers:
            self._install_signal_handlers()
        async with contextlib.AsyncExitStack() as stack:
            await self._open(stack)
            # Everything loaded so far lives for the whole run: keep it out of the
            # collector's full passes, which would otherwise pause the control loop.
            gc.freeze()
            try:
                await self._prepare_flight()
                self._world_t0_s = self.clock()
                self.ready.set()
                async with asyncio.TaskGroup() as tg:
                    tg.create_task(self._control_loop(), name="control")
                    tg.create_task(self._stopper(), name="stopper")
                    if self.mqtt is not None:
                        tg.create_task(command_loop(self.commands, self.mqtt), name="commands")
                        tg.create_task(self.mqtt.run_state_publisher(self.state_dict))
                        tg.create_task(
                            publishing.preview_loop(self, self.mqtt, self.config.mqtt),
                            name="preview",
                        )
                    if self.options.status_line:
                        tg.create_task(publishing.status_loop(self), name="status")
                    if self.config.sim.select_target and not self.options.wait_select:
                        tg.create_task(
                            auto_select(
                                self, getattr(self.source, "truth_for", None),
                                self.options.auto_engage,
                            ),
                            name="auto-select",
                        )  # fmt: skip
            except* _Stop:
                pass
            finally:
                await self._shutdown_flight()
                await self._publish_final_state()
        return self._finish()

    async def _publish_final_state(self) -> None:
        """The state after the shutdown (its transitions), before the link says offline;
        given up after ``_FINAL_PUBLISH_S`` (a broker that stopped answering)."""
        if self.mqtt is None or not self.mqtt.connected:
            return
        try:
            await asyncio.wait_for(self.mqtt.publish_state(self.state_dict()), _FINAL_PUBLISH_S)
        except Exception as exc:  # a failing broker must not spoil the shutdown
            _log.warning("final state not published: %s", exc or type(exc).__name__)

    async def _open(self, stack: contextlib.AsyncExitStack) -> None:
        cfg = self.config
        needs_scenario = cfg.source.type == "sim" or cfg.sim.run_vehicle
        if needs_scenario:
            from sim.scenario import load_scenario

            self.scenario = load_scenario(cfg.sim.scenario)
        if cfg.sim.run_vehicle and cfg.sim.vehicle_in_process:
            from sim.autopilot import AutopilotConfig, SimVehicle

            vehicle = SimVehicle.from_scenario(
                self.scenario,
                params=dict(cfg.sim.vehicle_params),
                api_port=cfg.sim.api_port,
                gcs_port=cfg.sim.gcs_port,
                setpoint_log_path=cfg.sim.vehicle_setpoint_log,
                command_log_path=cfg.sim.vehicle_command_log,
                config=AutopilotConfig(
                    rc_present=cfg.sim.vehicle_rc_present, autopilot=cfg.sim.vehicle_autopilot
                ),
            )
            self.vehicle = stack.enter_context(vehicle)
        elif cfg.sim.run_vehicle:
            from follow.app.sim_vehicle_process import SimVehicleProcess

            self.vehicle_process = stack.enter_context(
                SimVehicleProcess(
                    cfg.sim.scenario,
                    cfg.sim.api_port,
                    cfg.sim.gcs_port,
                    cfg.sim.vehicle_setpoint_log,
                    cfg.sim.vehicle_command_log,
                    cfg.sim.vehicle_rc_present,
                    dict(cfg.sim.vehicle_params),
                    autopilot=cfg.sim.vehicle_autopilot,
                )
            )
        self.source = make_source(
            cfg.source, scenario=self.scenario, pose_provider=self._pose_for_camera
        )
        # Building the sim camera takes seconds (its ground map): overlap it with connecting.
        source_ready = asyncio.ensure_future(asyncio.to_thread(self.source.__enter__))
        stack.push_async_callback(_close_when_started, source_ready, self.source)
        self.link = MavsdkFlightLink(cfg.flight)
        await stack.enter_async_context(self.link)
        camera = self.scenario.camera_model() if cfg.camera.from_scenario else cfg.camera.model()
        self.estimator = TargetEstimator(camera, cfg.effective_estimator())
        await source_ready
        truth_of = getattr(self.source, "truth_for", None)
        self.sampler.truth_of = truth_of
        fps = float(getattr(self.source, "fps", 30.0) or 30.0)
        tracker = await asyncio.to_thread(build_frame_tracker, cfg.tracker, truth_of, fps)
        self.worker = TrackingWorker(tracker, clock=self.clock, nice=cfg.flight.worker_nice)
        self.worker.start()
        stack.callback(self.worker.stop)
        self._open_recorder(stack)
        consumers: list[Callable[[Frame], None]] = [self.worker.submit]
        if self.recorder is not None and self.config.recorder.video:
            consumers.append(self.recorder.record_frame)
        if self.options.out_dir is not None and self.options.write_video:
            self._video = AnnotatedVideoWriter(self.options.out_dir / "follow.mp4", fps)
            consumers.append(self._write_annotated)
            stack.callback(self._video.close)
        self.pump = FramePump(self.source, consumers, clock=self.clock, nice=cfg.flight.worker_nice)
        self.pump.start()
        stack.callback(self.pump.stop)
        self.watchdog = Watchdog(self.deadman, self._on_watchdog_trip, clock=self.clock)
        self.watchdog.start()
        stack.callback(self.watchdog.stop)
        if cfg.gcs_camera.enabled:
            from follow.gcs.camera import GcsCameraLink

            camera = GcsCameraLink(
                cfg.gcs_camera,
                on_select=self._from_thread(self._gcs_select),
                on_cancel=self._from_thread(self._gcs_cancel),
                status=self._gcs_status,
                image_size_px=self._frame_size,
            )
            stack.enter_context(camera)
        if cfg.mqtt.enabled:
            from follow.mqtt import MqttLink

            self.mqtt = MqttLink.from_config(
                cfg.mqtt,
                cfg.vehicle_id,
                validate_set=self.validate_set,
                on_connection_change=self._on_broker_change,
                frame_size_px=self._frame_size,
            )
            await stack.enter_async_context(self.mqtt)
        if cfg.ui.enabled:
            from follow.operator_ui import OperatorServer

            self.ui = OperatorServer(
                cfg.ui,
                self,
                self.commands,
                vehicle_id=cfg.vehicle_id,
                stale_command_s=cfg.mqtt.stale_command_s,
            )
            await stack.enter_async_context(self.ui)

    def _open_recorder(self, stack: contextlib.ExitStack | contextlib.AsyncExitStack) -> None:
        cfg = self.config.recorder
        if not cfg.enabled:
            return
        from follow.app.recording_bridge import recorder_config_from_app
        from follow.recording import Recorder

        root = self.options.out_dir / "recordings" if self.options.out_dir else cfg.out_dir
        weights = getattr(self.config.tracker, "weights", None)
        if self.config.tracker.type == "siamapn":
            from tracker.weights import resolve_weights

            weights = resolve_weights(weights)  # unset: the shipped file; random: none
        self.recorder = Recorder(
            recorder_config_from_app(self.config),
            root,
            config_snapshot=self.config,
            weights_path=weights,
            clock=self.clock,
        )
        stack.callback(self.recorder.close)

    def _pose_for_camera(self) -> Any:
        tel = self.live.telemetry if self.link is None else self.link.telemetry()
        if not tel.connected:
            return None
        return pose_from_telemetry(tel), self.world_time_s()

    def _frame_size(self) -> tuple[int, int] | None:
        frame = self.pump.latest if self.pump else None
        return None if frame is None else (frame.width_px, frame.height_px)

    # ---- take-off and landing ---------------------------------------------------------

    async def _prepare_flight(self) -> None:
        assert self.link is not None
        flight = self.config.flight
        tel = self.link.telemetry()
        if tel.in_air:
            return
        if not (flight.allow_arm and flight.allow_takeoff):
            _log.info("vehicle on the ground; arming and take-off not allowed by the config")
            return
        _log.info("arming and taking off to %.1f m", flight.takeoff_alt_m)
        await self.link.arm()
        await self.link.takeoff(flight.takeoff_alt_m)
        deadline = self.clock() + 60.0
        while self.clock() < deadline:
            tel = self.link.telemetry()
            if tel.in_air and tel.height_m >= flight.takeoff_alt_m - 0.5:
                break
            await asyncio.sleep(0.1)
        else:
            raise FlightLinkError(f"take-off did not reach {flight.takeoff_alt_m} m in 60 s")
        # Let the autopilot settle (PX4 into Hold; ArduCopter stays in GUIDED) before
        # following starts.
        link = self.link
        settled = FlightMode.OFFBOARD if link.autopilot == "ardupilot" else FlightMode.HOLD
        with contextlib.suppress(TimeoutError):
            await self._wait_for(
                lambda: link.telemetry().flight_mode == settled, self.clock() + 5.0
            )

    async def _shutdown_flight(self) -> None:
        """Disengage, then hold or land as configured; never raises.

        Every wait is bounded by ``flight.shutdown_timeout_s`` and ends at once when the
        vehicle is gone (silent for ``safety.telemetry_timeout_s``) or on a second signal.
        """
        now = self.clock()
        deadline_s = now + self.config.flight.shutdown_timeout_s
        why = f"shutdown: {self._stop_reason}" if self._stop_reason else "shutdown"
        decision = self.supervisor.disengage(now, why)
        self.record_operator("disengage", now, reason="shutdown")
        try:
            await self._bounded(self._execute(list(decision.actions)), deadline_s)
            self._drain_transitions()
            link = self.link
            assert link is not None
            tel = link.telemetry()
            if self._vehicle_gone():
                _log.info("shutdown: the vehicle is gone (silent %.1f s): nothing to command",
                          link.silent_s())  # fmt: skip
                return
            if not tel.connected or not tel.in_air:
                return
            if not link.may_command_mode:  # the pilot's, a ground station's or a failsafe's
                _log.info("vehicle in %s, a mode the app did not set: no mode commanded at "
                          "shutdown", tel.flight_mode.value)  # fmt: skip
                return
            if self.config.flight.land_on_exit and self.config.flight.allow_takeoff:
                _log.info("landing")
                await self._bounded(link.land(), deadline_s)
                await self._wait_for(lambda: not link.telemetry().in_air, deadline_s)
            elif tel.flight_mode == FlightMode.OFFBOARD:
                await self._bounded(link.hold(), deadline_s)
        except (FlightLinkError, TimeoutError, AssertionError) as exc:
            self._fault("shutdown", str(exc))

    def _vehicle_gone(self) -> bool:
        """The vehicle sent nothing for ``safety.telemetry_timeout_s`` (or the link is down)."""
        link = self.link
        if link is None:
            return True
        timeout_s = self.config.safety.telemetry_timeout_s
        return link.silent_s() > timeout_s or not link.telemetry().connected

    def _shutdown_over(self) -> str | None:
        """Why the shutdown's waits should end now, or None."""
        if self._force_stop.is_set():
            return "a second signal"
        if self._vehicle_gone():
            return "the vehicle is gone"
        return None

    async def _bounded(self, step: Any, deadline_s: float) -> Any:
        """Await one shutdown step until ``deadline_s``, the vehicle's loss or a second
        signal, whichever comes first (TimeoutError then)."""
        task = asyncio.ensure_future(step)
        try:
            while not task.done():
                over = self._shutdown_over()
                remaining = deadline_s - self.clock()
                if over is not None or remaining <= 0:
                    task.cancel()
                    raise TimeoutError(f"shutdown step abandoned: {over or 'timeout'}")
                await asyncio.wait({task}, timeout=min(0.1, remaining))
            return task.result()
        finally:
            if not task.done():
                task.cancel()

    async def _wait_for(self, predicate: Callable[[], bool], deadline_s: float) -> None:
        """Wait until ``predicate`` holds; TimeoutError at ``deadline_s``, when the vehicle
        is gone or on a second signal, saying which."""
        start = self.clock()
        while not predicate():
            over = self._shutdown_over()
            if over is not None:
                raise TimeoutError(f"stopped waiting after {self.clock() - start:.1f} s: {over}")
            if self.clock() > deadline_s:
                raise TimeoutError(f"condition not met in {deadline_s - start:.1f} s")
            await asyncio.sleep(0.05)

    # ---- the control loop ------------------------------------------------------------

    async def _control_loop(self) -> None:
        assert self.link is not None and self.worker is not None and self.estimator is not None
        period_s = 1.0 / self.config.flight.setpoint_hz
        next_s = self.clock()
        last_s = next_s
        while True:
            if self._block_next_tick_s > 0.0:
                blocked, self._block_next_tick_s = self._block_next_tick_s, 0.0
                time.sleep(blocked)  # deliberately blocks the event loop
            now = self.clock()
            try:
                await self._tick(now, now - last_s)
            except (FlightLinkError, ConfigError) as exc:
                self._fault("control", str(exc))
            except Exception as exc:  # nothing crashes the control loop
                _log.exception("control tick failed")
                self._fault("control", repr(exc))
            # No beat here: ``_tick`` beats the dead-man once its safety work is done, so a
            # tick that fails every cycle lets the watchdog stop the vehicle.
            last_s = now
            next_s += period_s
            delay = next_s - self.clock()
            if delay < -period_s:  # far behind: do not burst to catch up
                next_s = self.clock()
                delay = 0.0
            await asyncio.sleep(max(0.0, delay))

    async def _tick(self, now: float, dt_s: float) -> None:
        assert self.link is not None and self.worker is not None and self.estimator is not None
        sup, live = self.supervisor, self.live
        actions: list[act.Action] = []
        tel = self.link.telemetry()
        flying_ours = self.state == FollowState.FOLLOWING and live.sending
        flying_ours = flying_ours and self.link.offboard_active
        self.speed_ratio.observe(tel, live.telemetry, live.command, flying_ours)
        self.controller.set_vehicle_speed_ratio(self.speed_ratio.ratio)
        live.telemetry = tel
        if tel.link_conflict and not self._conflict_reported:
            self._conflict_reported = True  # published and recorded once; it stays
            self._fault("flight link", tel.link_conflict)
        actions += sup.on_telemetry(tel, now)
        frame = self.pump.latest if self.pump else None
        if frame is not None and frame.t_capture_s > live.last_frame_s:
            live.last_frame_s = frame.t_capture_s
            sup.on_frame(frame.t_capture_s)
        update = self.worker.results.take()
        consumed: TrackUpdate | None = None
        estimate: TargetEstimate | None = None
        if update is not None and update.generation == self.worker.generation:
            consumed = update
            live.track = update
            actions += sup.on_track(update, now)
            size = frame_size_of(frame, self.scenario)
            estimate = self.estimator.update(update, size, tel, update.t_capture_s)
            actions += sup.on_estimate(estimate, now)
            if estimate is not None:
                live.estimate = estimate
                live.estimate_frame_s = update.t_capture_s
        actions += sup.tick(now)
        await self._execute(actions)
        self._search_for_lost_target(now, tel, frame)
        fresh = (
            live.estimate is not None
            and now - live.estimate.t_s <= self.config.safety.estimate_timeout_s
        )
        raw = self.controller.step(live.estimate if fresh else None, dt_s)
        command = sup.filter(raw, tel, now)
        live.raw_command, live.command = raw, command
        if sup.commanding and not self.deadman.armed and live.sending:
            self.deadman.arm(now)
        if live.sending and self.link.offboard_active:
            await self.link.send(command)
            sent_s = self.clock()
            self.metrics.on_setpoint(sent_s, live.estimate_frame_s if fresh else None)
            if self.recorder is not None:
                self.recorder.record_setpoint(command, sent_s)
        # The safety work of this tick is done (checks, filter, setpoint): only now may the
        # dead-man be fed. What follows (recording, figures) cannot hold the vehicle up.
        self.deadman.beat(self.clock())
        for failure in self.worker.pop_failures():
            self._fault("tracker", failure)
        if self.recorder is not None and self.recorder.stopped and not self._recorder_fault:
            self._recorder_fault = True  # the flight goes on; the operator must know
            stats = self.recorder.stats()
            self._fault("recorder", f"recording stopped ({stats.stop_reason}): {stats.stop_detail}")
        if self.recorder is not None:
            self.recorder.record_telemetry(tel, t_s=now)
            self._record_tick(now, dt_s, tel, consumed, estimate, frame)
        estimated = live.estimate.range_m if live.estimate else None
        self.sampler.sample(now - self._start_s, self.state, tel, frame, estimated)
        self._drain_transitions()

    def _search_for_lost_target(self, now: float, tel: Telemetry, frame: Frame | None) -> None:
        """While LOST, send the tracker where the lost target is heading
        (``safety.regain_search``; ``SafetySupervisor.search_point``)."""
        assert self.worker is not None and self.estimator is not None
        if frame is None or not self.worker.can_recentre:
            return
        size = frame.width_px, frame.height_px
        pixel = lost_target_pixel(self.supervisor, self.estimator, now, tel, size)
        if pixel is not None and self.worker.recentre(pixel):
            self.supervisor.search_moved()
            self.estimator.restart()

    async def _execute(self, actions: list[act.Action]) -> None:
        """Carry out the supervisor's actions, in order, through the flight link."""
        assert self.link is not None
        pending = list(actions)
        while pending:
            action = pending.pop(0)
            try:
                if isinstance(action, act.SendZero):
                    if self.link.offboard_active:
                        await self.link.send(VelocityCommand.zero())
                elif isinstance(action, act.StartOffboard):
                    self.controller.reset()
                    await self.link.start_offboard(VelocityCommand.zero())
                    if self.supervisor.commanding:
                        self.live.sending = True
                        self.deadman.arm(self.clock())
                    else:  # stopped while offboard was starting (a takeover, a breach)
                        await self._withdraw_offboard()
                elif isinstance(action, act.StopSetpoints):
                    self._stop_sending()
                    if self.link.offboard_active:  # zero, so MAVSDK's resend is zero too
                        await self.link.stop_setpoints()
                elif isinstance(action, act.StopOffboard):
                    self._stop_sending()
                    if self.link.offboard_active:
                        await self.link.stop_offboard()
                elif isinstance(action, act.Hold):
                    await self.link.hold()
                elif isinstance(action, act.Land):
                    await self.link.land()
                elif isinstance(action, act.ReturnToLaunch):
                    await self.link.return_to_launch()
            except FlightLinkError as exc:
                self._fault(type(action).__name__, str(exc))
                if isinstance(action, act.StartOffboard):
                    self._stop_sending()
                    pending += self.supervisor.on_offboard_failed(self.clock(), str(exc))

    async def _withdraw_offboard(self) -> None:
        """Offboard came up after the supervisor stopped: hold where the app owns the mode,
        else only zero the setpoint and command nothing."""
        assert self.link is not None
        if self.link.may_command_mode:
            await self.link.stop_offboard()
        else:
            await self.link.stop_setpoints()

    def _stop_sending(self) -> None:
        self.live.sending = False
        self.deadman.disarm()
        self.controller.reset()

    def _on_watchdog_trip(self, lateness_s: float) -> None:
        """From the watchdog thread: stop the vehicle without the event loop, then hand
        the outcome to the loop. This thread touches only the flight link (whose
        emergency stop is thread-safe); every shared field changes on the loop."""
        outcome, error = "no flight link", None
        if self.link is not None:
            try:
                outcome = self.link.emergency_stop()
            except Exception as exc:  # the state machine must learn of the trip regardless
                outcome, error = "failed", f"{type(exc).__name__}: {exc}"
        _log.error("dead-man's switch: %s (loop %.2f s late)", outcome, lateness_s)
        loop = self._event_loop
        if loop is not None and not loop.is_closed():
            with contextlib.suppress(RuntimeError):  # the loop closed meanwhile
                loop.call_soon_threadsafe(self._after_watchdog_trip, lateness_s, outcome, error)

    def _after_watchdog_trip(self, lateness_s: float, outcome: str, error: str | None) -> None:
        """On the loop: HOLD and a published fault, whatever the emergency stop did."""
        now = self.clock()
        self.live.sending = False
        self._fault("watchdog", f"control loop {lateness_s:.2f} s late; emergency stop: {outcome}")
        if error is not None:
            self._fault("watchdog", f"emergency stop failed: {error}")
        self.record_operator("watchdog_trip", now)
        actions = self.supervisor.on_watchdog_trip(now)
        self.controller.reset()
        self._drain_transitions()
        if error is not None and actions:  # the stop did not go through: try the loop's way
            task = asyncio.get_running_loop().create_task(self._execute(actions))
            self._policy_tasks.add(task)
            task.add_done_callback(self._policy_tasks.discard)

    # ---- operator commands -----------------------------------------------------------

    def select_box(
        self, box_xywh_px: tuple[float, float, float, float], frame: Frame | None = None
    ) -> tuple[bool, str, Any]:
        """Select a target on ``frame`` (default: the newest); (accepted, reason, future)."""
        assert self.worker is not None and self.pump is not None
        frame = frame or self.pump.latest
        if frame is None:
            return False, "no camera frame yet", None
        x, y, w, h = box_xywh_px
        if not (w >= 4.0 and h >= 4.0):
            return False, f"selected box {w:.0f}x{h:.0f} px is smaller than 4x4 px", None
        if x + w <= 0 or y + h <= 0 or x >= frame.width_px or y >= frame.height_px:
            return False, "selected box lies outside the image", None
        now = self.clock()
        decision = self.supervisor.select(now)
        if not decision.accepted:
            return False, decision.reason, None
        assert self.estimator is not None
        self.estimator.reset()
        self.controller.reset()
        self.live.estimate = None
        future = self.worker.select(frame, box_xywh_px)
        self.record_operator("select", now, frame_index=frame.index, box_xywh_px=box_xywh_px)
        self._drain_transitions()
        return True, decision.reason, future

    async def select_and_wait(
        self, box_xywh_px: tuple[float, float, float, float], frame: Frame | None = None
    ) -> tuple[bool, str]:
        """Select, then wait for the tracker to accept the box."""
        ok, reason, future = self.select_box(box_xywh_px, frame)
        if not ok:
            return False, reason
        try:
            await asyncio.wait_for(asyncio.wrap_future(future), 10.0)
        except Exception as exc:  # the tracker refused the box: back to IDLE
            now = self.clock()
            self.supervisor.cancel(now)
            self.record_operator("cancel", now, reason="tracker refused the selection")
            self._drain_transitions()
            return False, f"tracker refused the selection: {exc}"
        return True, reason

    def cancel(self) -> tuple[bool, str, list[act.Action]]:
        """Forget the target."""
        assert self.worker is not None
        self.worker.cancel()
        now = self.clock()
        decision = self.supervisor.cancel(now)
        self.record_operator("cancel", now)
        self.live.estimate = None
        return decision.accepted, decision.reason, list(decision.actions)

    async def cancel_and_stop(self) -> tuple[bool, str]:
        """Forget the target and carry out the stop (an operator's cancel)."""
        accepted, reason, actions = self.cancel()
        await self._execute(actions)
        self._drain_transitions()
        return accepted, reason

    async def engage(self) -> tuple[bool, str]:
        """Start following, or say why not."""
        now = self.clock()
        decision = self.supervisor.engage(now)
        self.record_operator("engage", now, accepted=decision.accepted, reason=decision.reason)
        await self._execute(list(decision.actions))
        self._drain_transitions()
        return decision.accepted, decision.reason

    async def disengage(self) -> tuple[bool, str]:
        """Stop following (keep tracking)."""
        now = self.clock()
        decision = self.supervisor.disengage(now)
        self.record_operator("disengage", now)
        await self._execute(list(decision.actions))
        self._drain_transitions()
        return decision.accepted, decision.reason

    async def hold(self, reason: str) -> tuple[bool, str]:
        """Stop following and hold the vehicle on the app's own policy (recorded)."""
        now = self.clock()
        decision = self.supervisor.hold(now, reason)
        self.record_operator("hold", now, reason=reason)
        await self._execute(list(decision.actions))
        self._drain_transitions()
        return decision.accepted, decision.reason

    # ---- the ground station's camera protocol (follow.gcs.camera) --------------------

    def _from_thread(self, coro_fn: Callable[..., Any]) -> Callable[..., tuple[bool, str]]:
        """A blocking call for another thread that runs ``coro_fn`` on the app's loop."""

        def call(*args: Any) -> tuple[bool, str]:
            loop = self._event_loop
            if loop is None or loop.is_closed():
                return False, "the app is not running"
            future = asyncio.run_coroutine_threadsafe(coro_fn(*args), loop)
            try:
                result: tuple[bool, str] = future.result(timeout=15.0)
            except Exception as exc:  # a timeout or a failure: refused, with the reason
                return False, f"{type(exc).__name__}: {exc}"
            return result

        return call

    def _gcs_request_id(self) -> str:
        self._gcs_requests += 1
        return f"gcs-{self._gcs_requests}"

    async def _gcs_select(self, box_norm: tuple[float, float, float, float]) -> tuple[bool, str]:
        command = SelectCommand(self._gcs_request_id(), SelectionKind.BOX, box_norm, True)
        return await self.commands.apply(command, "gcs")

    async def _gcs_cancel(self) -> tuple[bool, str]:
        return await self.commands.apply(CancelCommand(self._gcs_request_id()), "gcs")

    def _gcs_status(self) -> Any:
        from follow.gcs.camera import TrackingStatus

        track, frame = self.live.track, self.latest_frame()
        tracking = self.state in (FollowState.TRACKING, FollowState.FOLLOWING)
        if not tracking or track is None or frame is None or track.lost:
            return TrackingStatus(active=False)
        x, y, w, h = track.box_xywh
        fw, fh = frame.width_px, frame.height_px
        return TrackingStatus(active=True, box_norm=(x / fw, y / fh, w / fw, h / fh))

    # ---- what operators' commands and pages use ----------------------------------------

    def validate_set(self, params: dict[str, Any]) -> str | None:
        """Why ``set`` with ``params`` would be refused, or None (nothing is applied)."""
        return validate_set_params(self.controller, params)

    def frame_at_ts(self, frame_ts: float) -> Frame | None:
        """The kept frame an operator named by its ``frame_ts`` (None: no longer kept)."""
        if self.pump is None:
            return None
        t_capture_s = monotonic_of(frame_ts)
        return frame_within(self.pump.frame_near(t_capture_s), t_capture_s)

    def engage_blocker(self) -> str | None:
        """Why engaging would be refused now, or None."""
        return self.supervisor.engage_blocker(self.clock())

    def frame_jpeg(self, frame: Frame, width_px: int, jpeg_quality: int) -> bytes | None:
        """``frame`` annotated (box, score, state, command) as a JPEG."""
        return publishing.annotated_jpeg(self, frame, width_px, jpeg_quality)

    def param_inputs(self) -> list[Any]:
        """The controller parameters an operator page offers, with their bounds."""
        from follow.operator_ui.params import param_inputs

        return list(param_inputs(self.controller.config, self.controller.safety))

    def _record_exchange(self, via: str, direction: str, topic: str, payload: Any) -> None:
        if self.recorder is not None:
            self.recorder.record_event(via, direction=direction, topic=topic, payload=payload)

    def _on_broker_change(self, connected: bool) -> None:
        _log.info("MQTT broker %s", "connected" if connected else "lost")
        if connected or self.config.mqtt.on_broker_lost != "hold":
            return
        if self.supervisor.state in (FollowState.FOLLOWING, FollowState.LOST):
            task = asyncio.get_running_loop().create_task(self.hold("MQTT broker lost"))
            self._policy_tasks.add(task)
            task.add_done_callback(self._policy_tasks.discard)

    # ---- publishing, status and outputs ----------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        """The published state (see ``follow.app.publishing.state_dict``)."""
        return {
            **publishing.state_dict(
                self.supervisor.snapshot(self.clock()),
                self.live,
                self.worker.stats() if self.worker else None,
                self.faults,
                self.fault_count,
            ),
            "last_refusal": self.commands.last_refusal,
        }

    def latest_frame(self) -> Frame | None:
        """The newest camera frame (None before the first)."""
        return self.pump.latest if self.pump else None

    async def _stopper(self) -> None:
        duration = self.options.duration_s
        if duration is not None:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self.stop_event.wait(), duration)
            self.request_stop(f"duration {duration:g} s reached")
        else:
            await self.stop_event.wait()
        _log.info("stopping: %s", self._stop_reason)
        raise _Stop()

    def _install_signal_handlers(self) -> None:
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            with contextlib.suppress(NotImplementedError, RuntimeError):
                loop.add_signal_handler(sig, self._on_signal, sig.name)

    def _write_annotated(self, frame: Frame) -> None:
        if self._video is None:
            return
        track = self.live.track
        self._video.write(
            annotate_frame(
                frame.image_bgr, self.state, track.box_xywh if track else None,
                track.score if track else None, self.live.command, self.world_time_s(),
            )
        )  # fmt: skip

    def _record_tick(
        self,
        now: float,
        dt_s: float,
        tel: Telemetry,
        update: TrackUpdate | None,
        estimate: TargetEstimate | None,
        frame: Frame | None,
    ) -> None:
        """One control tick as the replay needs it (docs/replay.md): ``camera_*`` name the
        newest camera frame the tick saw (the supervisor's stall clock and the box scale)."""
        assert self.recorder is not None
        self.recorder.record_result(
            update.frame_index if update is not None else -1,
            track=update,
            estimate=estimate,
            command=self.live.raw_command,
            safe_command=self.live.command,
            state=self.state,
            t_s=now,
            dt_s=dt_s,
            telemetry=tel,
            sending=self.live.sending and self.link is not None and self.link.offboard_active,
            camera_frame_index=frame.index if frame is not None else None,
            camera_t_capture_s=frame.t_capture_s if frame is not None else None,
            camera_size_px=[frame.width_px, frame.height_px] if frame is not None else None,
        )

    def record_operator(self, action: str, t_s: float | None = None, **fields: Any) -> None:
        """Record an operator action at ``t_s``, the time given to the supervisor."""
        if self.recorder is not None:
            t = self.clock() if t_s is None else t_s
            self.recorder.record_event("operator", t, action=action, **fields)

    def _drain_transitions(self) -> None:
        for tr in self.supervisor.pop_transitions():
            self.metrics.on_state(tr.t_s - self._start_s, tr.to_state)
            if self.recorder is not None:
                self.recorder.record_transition(tr.from_state, tr.to_state, tr.reason, tr.t_s)
            _log.info("state %s -> %s (%s)", tr.from_state.value, tr.to_state.value, tr.reason)

    def _fault(self, where: str, detail: str) -> None:
        """Log, publish (the state's ``faults``) and record a fault; on the loop only.

        Every fault is counted, published and recorded; the log gets at most one line a
        second from each source (a tracker failing on every frame must not flood it).
        """
        now = time.monotonic()
        if now - self._fault_logged_s.get(where, -math.inf) >= 1.0:
            self._fault_logged_s[where] = now
            _log.error("%s: %s", where, detail)
        self.faults.append(f"{where}: {detail}")
        self.fault_count += 1
        if self.recorder is not None:
            self.recorder.record_fault(where, detail)

    def _finish(self) -> dict[str, Any]:
        """Reduce the run to its summary and write the outputs."""
        end = self.clock() - self._start_s
        stats = self.worker.stats() if self.worker else None
        facts = {
            "duration_s": round(end, 2),
            "stop_reason": self._stop_reason,
            "config_digest": config_digest(self.config),
            "config_version": self.config.version,
            "tracker": weights_identity(self.config.tracker),
            "tracker_fps": stats.fps if stats else None,
            "tracker_infer_ms_p50": stats.infer_ms_p50 if stats else None,
            "frames_pumped": self.pump.frames if self.pump else 0,
            "frames_skipped_by_tracker": stats.frames_skipped if stats else 0,
            "watchdog_trips": self.deadman.trips,
            "vehicle_speed_ratio": round(self.speed_ratio.ratio, 3),
            "speed_ratio_evidence_s": round(self.speed_ratio.evidence_s, 1),
            "faults": list(self.faults),
            "fault_count": self.fault_count,
            "transitions": [
                {
                    "t_s": round(tr.t_s - self._start_s, 3),
                    "from": tr.from_state.value,
                    "to": tr.to_state.value,
                    "reason": tr.reason,
                }
                for tr in self.supervisor.transitions
            ],
        }
        if self.recorder is not None:
            facts["recording"] = str(self.recorder.flight_dir)
        return summary.finish_summary(self.metrics, end, facts, self.options.out_dir)


async def _close_when_started(started: asyncio.Future[Any], source: FrameSource) -> None:
    """Close a source whose start ran in a thread, once that start has finished."""
    with contextlib.suppress(Exception):
        await started
    source.__exit__(None, None, None)


class _Stop(Exception):
    """Ends the task group for a safe shutdown."""


def frame_size_of(frame: Frame | None, scenario: Any) -> tuple[int, int]:
    """(width, height) of the frames the boxes refer to."""
    if frame is not None:
        return frame.width_px, frame.height_px
    cam = scenario.camera
    return int(cam.width_px), int(cam.height_px)
