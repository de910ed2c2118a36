"""``FollowApp``: the asyncio process that follows a target: its lifecycle and wiring.

Resources are opened in this order and closed in reverse (an ``AsyncExitStack``): the
sim vehicle (sim only), the flight link, the frame source, the tracking worker, the
recorder, the frame pump, the watchdog, the ground station's camera link, the MQTT link
and the operator page (``follow.operator_ui``). The loops then run in one
``asyncio.TaskGroup``:

- the control loop (``follow.app.control_loop``): one ``FollowStep`` tick at
  ``flight.setpoint_hz``, against the flight link, the tracking thread and the recorder;
- the command loop: MQTT commands answered ``accepted`` or ``rejected`` with a reason
  (the page and the ground station hand theirs to the same ``CommandHandler``, which
  hands them to the operator facade, ``follow.app.operator``);
- the state publisher, the preview publisher and the status line.

Frames never touch the event loop: the frame pump thread hands them to the tracking
worker thread (newest wins) and to the recorder and the annotated video. The watchdog
thread stops the vehicle if the control loop misses its deadline. Shutdown (duration,
SIGINT, SIGTERM) disengages, then holds or lands as configured, every wait bounded.
"""

from __future__ import annotations

import asyncio
import contextlib
import gc
import logging
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from follow.app import publishing
from follow.app.adapters import AppView
from follow.app.control_loop import ControlLoop
from follow.app.demo_operator import auto_select
from follow.app.faults import FaultLog
from follow.app.flight_phases import Shutdown, take_off
from follow.app.frames import FramePump
from follow.app.link_actions import ActionRunner
from follow.app.operator import OperatorFacade
from follow.app.priority import GIL_SWITCH_INTERVAL_S
from follow.app.tracking import TrackingWorker
from follow.app.watchdog import Watchdog, emergency_stop
from follow.app.wiring import open_operator_links, open_recorder, open_sim_vehicle
from follow.commands.handler import CommandHandler, command_loop
from follow.config import AppConfig, SiamAPNTrackerConfig, config_digest
from follow.control.controller import FollowController
from follow.core.types import FollowState, Frame
from follow.estimation.estimator import TargetEstimator
from follow.estimation.gimbal_attitude import GimbalAttitude, gimbal_mount
from follow.flight_link import MavsdkFlightLink
from follow.flight_link.blocking import DaemonExecutor
from follow.outputs import summary
from follow.outputs.metrics import RunMetrics
from follow.outputs.report import AnnotatedVideoWriter, annotate_frame
from follow.pipeline.step import FollowStep
from follow.safety.deadman import DeadManSwitch
from follow.safety.supervisor import SafetySupervisor
from follow.sources import FrameSource, make_source, pose_from_telemetry
from follow.tracking.backends import build_frame_tracker, lost_score_of, weights_identity

__all__ = ["AppOptions", "FollowApp"]

_log = logging.getLogger(__name__)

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
        config = _with_resolved_lost_score(config)
        self.config = config
        self.options = options or AppOptions()
        self.clock = clock
        self.step = FollowStep(config, lost_score=lost_score_of(config.tracker))
        self.metrics = RunMetrics(
            follow_distance_m=config.controller.follow_distance_m,
            settle_s=config.controller.settle_s,
        )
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
        self.watchdog: Watchdog | None = None
        self.deadman = DeadManSwitch(
            config.safety.watchdog_deadline_s, 1.0 / config.flight.setpoint_hz
        )
        self.view = AppView(self.step, lambda: self.pump, self.state_dict, self.world_time_s)
        self.operator: OperatorFacade | None = None
        self.commands: CommandHandler | None = None
        self.loop: ControlLoop | None = None
        self.ui: Any = None  # follow.operator_ui.OperatorServer when ui.enabled
        self._runner: ActionRunner | None = None
        self._world_t0_s: float | None = None
        self._video: AnnotatedVideoWriter | None = None
        self._start_s = clock()
        self._stop_reason = ""
        self._force_stop = threading.Event()  # a second signal: the shutdown waits no longer
        self._event_loop: asyncio.AbstractEventLoop | None = None
        self.sampler = summary.TrajectorySampler(self.metrics)
        self.fault_log = FaultLog(lambda: self.recorder)
        self._policy_tasks: set[asyncio.Task[Any]] = set()

    # ---- the pipeline's parts, for tests and tools ----------------------------------

    @property
    def state(self) -> FollowState:
        """The follow state."""
        return self.step.state

    @property
    def supervisor(self) -> SafetySupervisor:
        """The safety supervisor (the step's)."""
        return self.step.supervisor

    @property
    def controller(self) -> FollowController:
        """The controller (the step's)."""
        return self.step.controller

    @property
    def estimator(self) -> TargetEstimator | None:
        """The target estimator (the step's; None before the camera is known)."""
        return self.step.estimator

    def block_control_loop(self, seconds: float) -> None:
        """Make the next control tick block the event loop (the dead-man's test)."""
        if self.loop is not None:
            self.loop.block_next_tick(seconds)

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
                    self._start_loops(tg)
            except* _Stop:
                pass
            finally:
                await self._shutdown_flight()
                await self._publish_final_state()
        return self._finish()

    def _start_loops(self, tg: asyncio.TaskGroup) -> None:
        assert self.loop is not None and self.operator is not None and self.commands
        tg.create_task(self.loop.run(), name="control")
        tg.create_task(self._stopper(), name="stopper")
        if self.mqtt is not None:
            tg.create_task(command_loop(self.commands, self.mqtt), name="commands")
            tg.create_task(self.mqtt.run_state_publisher(self.state_dict))
            tg.create_task(
                publishing.preview_loop(self.view, self.mqtt, self.config.mqtt), name="preview"
            )
        if self.options.status_line:
            tg.create_task(publishing.status_loop(self.view), name="status")
        if self.config.sim.select_target and not self.options.wait_select:
            truth_of = getattr(self.source, "truth_for", None)
            changes = self.scenario.operator.changes if self.scenario is not None else ()
            tg.create_task(
                auto_select(self.operator, truth_of, self.options.auto_engage, changes),
                name="auto-select",
            )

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
        if cfg.source.type == "sim" or cfg.sim.run_vehicle:
            from sim.scenario import load_scenario

            self.scenario = load_scenario(cfg.sim.scenario)
        self.vehicle, self.vehicle_process = open_sim_vehicle(cfg, self.scenario, stack)
        self.source = make_source(
            cfg.source, scenario=self.scenario, pose_provider=self._pose_for_camera
        )
        # Building the sim camera takes seconds (its ground map): overlap it with connecting.
        source_ready = asyncio.ensure_future(asyncio.to_thread(self.source.__enter__))
        stack.push_async_callback(_close_when_started, source_ready, self.source)
        self.link = MavsdkFlightLink(
            cfg.flight, gimbal=cfg.gimbal.enabled, gimbal_id=cfg.gimbal.gimbal_id
        )
        await stack.enter_async_context(self.link)
        camera = self.scenario.camera_model() if cfg.camera.from_scenario else cfg.camera.model()
        self.step.use_camera(camera)
        await source_ready
        truth_of = getattr(self.source, "truth_for", None)
        self.sampler.truth_of = truth_of
        fps = float(getattr(self.source, "fps", 30.0) or 30.0)
        tracker = await asyncio.to_thread(build_frame_tracker, cfg.tracker, truth_of, fps)
        self.worker = TrackingWorker(tracker, clock=self.clock, nice=cfg.flight.worker_nice)
        self.worker.start()
        stack.callback(self.worker.stop)
        self.recorder = open_recorder(self.config, self.options.out_dir, self.clock, stack)
        self._open_frames(stack, fps)
        self._wire_pipeline()
        self.watchdog = Watchdog(self.deadman, self._on_watchdog_trip, clock=self.clock)
        self.watchdog.start()
        stack.callback(self.watchdog.stop)
        assert self.commands is not None
        self.mqtt, self.ui = await open_operator_links(
            cfg, self.commands, self.view, lambda: self._event_loop, self._on_broker_change, stack
        )

    def _open_frames(self, stack: contextlib.AsyncExitStack, fps: float) -> None:
        assert self.worker is not None and self.source is not None
        consumers: list[Callable[[Frame], None]] = [self.worker.submit]
        if self.recorder is not None and self.config.recorder.video:
            consumers.append(self.recorder.record_frame)
        if self.options.out_dir is not None and self.options.write_video:
            self._video = AnnotatedVideoWriter(self.options.out_dir / "follow.mp4", fps)
            consumers.append(self._write_annotated)
            stack.callback(self._video.close)
        nice = self.config.flight.worker_nice
        self.pump = FramePump(self.source, consumers, clock=self.clock, nice=nice)
        self.pump.start()
        stack.callback(self.pump.stop)

    def _wire_pipeline(self) -> None:
        """The live loop, the action runner and the operator facade, around the step."""
        assert self.link is not None and self.worker is not None
        self._runner = ActionRunner(self.link, self.step, self.deadman, self.clock, self._fault)
        self.loop = ControlLoop(
            self.step, self.link, self.worker, self.pump, self._runner, self.deadman,
            self.metrics, self.sampler, period_s=1.0 / self.config.flight.setpoint_hz,
            clock=self.clock, scenario=self.scenario, recorder=lambda: self.recorder,
            fault=self._fault, on_transitions=self._drain_transitions, start_s=self._start_s,
        )  # fmt: skip
        self.operator = OperatorFacade(
            self.step, self.worker, self._runner, self.view.latest_frame,
            self.view.frame_at_ts, self.record_operator, self._drain_transitions, self.clock,
        )  # fmt: skip
        self.commands = CommandHandler(self.operator, self._record_exchange)

    def _pose_for_camera(self) -> Any:
        """The sim camera's pose now, from telemetry: the vehicle's, and the gimbal's
        reported attitude where the link watches one."""
        tel = self.step.telemetry if self.link is None else self.link.telemetry()
        if not tel.connected:
            return None
        mount = None
        if tel.t_gimbal_s > 0.0 and self.scenario is not None:
            attitude = GimbalAttitude(tel.t_gimbal_s, tel.gimbal_pitch_deg, tel.gimbal_yaw_deg)
            mount = gimbal_mount(self.scenario.camera_model().mount, attitude)
        return pose_from_telemetry(tel), self.world_time_s(), mount

    # ---- take-off and landing (follow.app.flight_phases) ------------------------------

    async def _prepare_flight(self) -> None:
        assert self.link is not None
        await take_off(self.link, self.config.flight, self.clock)

    async def _shutdown_flight(self) -> None:
        """Disengage, then hold or land as configured; never raises, every wait bounded."""
        assert self.link is not None
        why = f"shutdown: {self._stop_reason}" if self._stop_reason else "shutdown"
        shutdown = Shutdown(self.link, self.config, self.clock, self._force_stop, self._fault)
        disengage = self.operator.disengage(why=why, reason="shutdown") if self.operator else None
        await shutdown.run(disengage, self._drain_transitions)

    # ---- the watchdog ------------------------------------------------------------------

    def _on_watchdog_trip(self, lateness_s: float) -> None:
        """From the watchdog thread: stop the vehicle without the event loop, then hand
        the outcome to the loop (``follow.app.watchdog.emergency_stop``)."""
        outcome, error = emergency_stop(self.link, lateness_s)
        loop = self._event_loop
        if loop is not None and not loop.is_closed():
            with contextlib.suppress(RuntimeError):  # the loop closed meanwhile
                loop.call_soon_threadsafe(self._after_watchdog_trip, lateness_s, outcome, error)

    def _after_watchdog_trip(self, lateness_s: float, outcome: str, error: str | None) -> None:
        """On the loop: HOLD and a published fault, whatever the emergency stop did."""
        self._fault("watchdog", f"control loop {lateness_s:.2f} s late; emergency stop: {outcome}")
        if error is not None:
            self._fault("watchdog", f"emergency stop failed: {error}")
        assert self.operator is not None
        trip = self.operator.operate("watchdog_trip")
        self._drain_transitions()
        if error is not None and trip.actions and self._runner is not None:
            self._spawn(self._runner.run(trip.actions))  # the stop failed: the loop's way

    def _spawn(self, work: Any) -> None:
        """Run ``work`` beside the loops, kept until it ends (the app's own policies)."""
        task = asyncio.get_running_loop().create_task(work)
        self._policy_tasks.add(task)
        task.add_done_callback(self._policy_tasks.discard)

    def _on_broker_change(self, connected: bool) -> None:
        _log.info("MQTT broker %s", "connected" if connected else "lost")
        if connected or self.config.mqtt.on_broker_lost != "hold":
            return
        if self.step.state in (FollowState.FOLLOWING, FollowState.LOST) and self.operator:
            self._spawn(self.operator.hold("MQTT broker lost"))

    # ---- publishing, recording and outputs -----------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        """The published state (see ``follow.app.publishing.state_dict``)."""
        return {
            **publishing.state_dict(
                self.step.supervisor.snapshot(self.clock()),
                self.step,
                self.worker.stats() if self.worker else None,
                self.fault_log.newest,
                self.fault_log.count,
            ),
            "last_refusal": self.commands.last_refusal if self.commands else "",
        }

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
        track = self.step.track
        self._video.write(
            annotate_frame(
                frame.image_bgr, self.state, track.box_xywh if track else None,
                track.score if track else None, self.step.command, self.world_time_s(),
            )
        )  # fmt: skip

    def record_operator(self, action: str, t_s: float | None = None, **fields: Any) -> None:
        """Record an operator action at ``t_s``, the time given to the pipeline."""
        if self.recorder is not None:
            t = self.clock() if t_s is None else t_s
            self.recorder.record_event("operator", t, action=action, **fields)

    def _record_exchange(self, via: str, direction: str, topic: str, payload: Any) -> None:
        if self.recorder is not None:
            self.recorder.record_event(via, direction=direction, topic=topic, payload=payload)

    def _drain_transitions(self) -> None:
        for tr in self.step.supervisor.pop_transitions():
            self.metrics.on_state(tr.t_s - self._start_s, tr.to_state)
            if self.recorder is not None:
                self.recorder.record_transition(tr.from_state, tr.to_state, tr.reason, tr.t_s)
            _log.info("state %s -> %s (%s)", tr.from_state.value, tr.to_state.value, tr.reason)

    def _fault(self, where: str, detail: str) -> None:
        """A fault: logged, published, recorded (``follow.app.faults``); on the loop only."""
        self.fault_log.add(where, detail)

    @property
    def faults(self) -> Any:
        """The newest faults, as published."""
        return self.fault_log.newest

    @property
    def fault_count(self) -> int:
        """How many faults the run had."""
        return self.fault_log.count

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
            "vehicle_speed_ratio": round(self.step.speed_ratio.ratio, 3),
            "speed_ratio_evidence_s": round(self.step.speed_ratio.evidence_s, 1),
            "faults": list(self.fault_log.newest),
            "fault_count": self.fault_log.count,
            "transitions": [
                {
                    "t_s": round(tr.t_s - self._start_s, 3),
                    "from": tr.from_state.value,
                    "to": tr.to_state.value,
                    "reason": tr.reason,
                }
                for tr in self.step.supervisor.transitions
            ],
        }
        if self.recorder is not None:
            facts["recording"] = str(self.recorder.flight_dir)
        return summary.finish_summary(self.metrics, end, facts, self.options.out_dir)


def _with_resolved_lost_score(config: AppConfig) -> AppConfig:
    """``config`` with a SiamAPN ``tracker.lost_score`` left unset replaced by the value
    calibrated with the weights: the recording's config then says which threshold flew,
    and its replay uses it whatever weights are shipped later."""
    tracker = config.tracker
    if not isinstance(tracker, SiamAPNTrackerConfig) or tracker.lost_score is not None:
        return config
    resolved = tracker.model_copy(update={"lost_score": lost_score_of(tracker)})
    return config.model_copy(update={"tracker": resolved})


async def _close_when_started(started: asyncio.Future[Any], source: FrameSource) -> None:
    """Close a source whose start ran in a thread, once that start has finished."""
    with contextlib.suppress(Exception):
        await started
    source.__exit__(None, None, None)


class _Stop(Exception):
    """Ends the task group for a safe shutdown."""
