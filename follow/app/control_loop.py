"""The live control loop: every ``flight.setpoint_hz``, one ``FollowStep`` tick against
the real world.

Each tick reads the flight link's telemetry, the frame pump's newest frame and the
tracking worker's newest result, hands them to the step, carries its actions out through
the flight link (:class:`follow.app.link_actions.ActionRunner`), sends the step's command
while the app streams, sends the tracker to search where the step says, feeds the
dead-man once that safety work is done, sends the gimbal's rates while the app holds the
gimbal, and only then records the tick and samples the run's figures. Nothing of the
decision is here: it is the step's, and the replay runs the same step on the recording.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Callable
from typing import Any

from follow.app.frames import FramePump
from follow.app.link_actions import ActionRunner
from follow.app.tracking import TrackingWorker
from follow.config import ConfigError
from follow.core.types import Frame, Telemetry
from follow.flight_link import FlightLinkError, MavsdkFlightLink
from follow.outputs.metrics import RunMetrics
from follow.outputs.summary import TrajectorySampler
from follow.pipeline.step import FollowStep, TickInput, TickOutput
from follow.safety.deadman import DeadManSwitch

__all__ = ["ControlLoop", "frame_size_of"]

_log = logging.getLogger(__name__)


def frame_size_of(frame: Frame | None, scenario: Any) -> tuple[int, int]:
    """(width, height) of the frames the boxes refer to (the scenario camera's before the
    first frame)."""
    if frame is not None:
        return frame.width_px, frame.height_px
    cam = scenario.camera
    return int(cam.width_px), int(cam.height_px)


class ControlLoop:
    """Runs the step at the setpoint rate; the parts it drives are handed in."""

    def __init__(
        self,
        step: FollowStep,
        link: MavsdkFlightLink,
        worker: TrackingWorker,
        pump: FramePump | None,
        runner: ActionRunner,
        deadman: DeadManSwitch,
        metrics: RunMetrics,
        sampler: TrajectorySampler,
        *,
        period_s: float,
        clock: Callable[[], float],
        scenario: Any,
        recorder: Callable[[], Any],
        fault: Callable[[str, str], None],
        on_transitions: Callable[[], None],
        start_s: float,
    ) -> None:
        self.step = step
        self.link = link
        self.worker = worker
        self.pump = pump
        self.runner = runner
        self.deadman = deadman
        self.metrics = metrics
        self.sampler = sampler
        self.period_s = period_s
        self.clock = clock
        self.scenario = scenario
        self._recorder = recorder
        self._fault = fault
        self._on_transitions = on_transitions
        self._start_s = start_s
        self._block_next_tick_s = 0.0
        self._recorder_fault = False
        self._conflict_reported = False
        self._gimbal_failing = False

    def block_next_tick(self, seconds: float) -> None:
        """Make the next tick block the event loop (the dead-man's test)."""
        self._block_next_tick_s = seconds

    async def run(self) -> None:
        """Tick until cancelled; nothing a tick raises ends the loop."""
        next_s = self.clock()
        last_s = next_s
        while True:
            if self._block_next_tick_s > 0.0:
                blocked, self._block_next_tick_s = self._block_next_tick_s, 0.0
                time.sleep(blocked)  # deliberately blocks the event loop
            now = self.clock()
            try:
                await self.tick(now, now - last_s)
            except (FlightLinkError, ConfigError) as exc:
                self._fault("control", str(exc))
            except Exception as exc:  # nothing crashes the control loop
                _log.exception("control tick failed")
                self._fault("control", repr(exc))
            # No beat here: ``tick`` beats the dead-man once its safety work is done, so a
            # tick that fails every cycle lets the watchdog stop the vehicle.
            last_s = now
            next_s += self.period_s
            delay = next_s - self.clock()
            if delay < -self.period_s:  # far behind: do not burst to catch up
                next_s = self.clock()
                delay = 0.0
            await asyncio.sleep(max(0.0, delay))

    async def tick(self, now: float, dt_s: float) -> TickOutput:
        """One tick: read, step, act, send, feed the dead-man, then record."""
        step, link, worker = self.step, self.link, self.worker
        tel = link.telemetry()
        if tel.link_conflict and not self._conflict_reported:
            self._conflict_reported = True  # published and recorded once; it stays
            self._fault("flight link", tel.link_conflict)
        frame = self.pump.latest if self.pump else None
        update = worker.results.take()
        if update is not None and update.generation != worker.generation:
            update = None  # a result for a target the operator has since replaced
        inputs = TickInput(
            t_s=now,
            dt_s=dt_s,
            telemetry=tel,
            frame_t_capture_s=frame.t_capture_s if frame is not None else None,
            frame_size_px=frame_size_of(frame, self.scenario),
            track=update,
            can_search=frame is not None and worker.can_recentre and worker.active,
        )
        out = step.tick(inputs)
        await self.runner.run(out.actions)
        if out.search_pixel is not None:
            worker.recentre(out.search_pixel)
        streaming = step.sending and link.offboard_active
        if step.supervisor.commanding and not self.deadman.armed and streaming:
            self.deadman.arm(now)
        if step.sending and link.offboard_active:
            await link.send(out.safe_command)
            sent_s = self.clock()
            fresh = step.estimate_is_fresh(now)
            self.metrics.on_setpoint(sent_s, step.estimate_frame_s if fresh else None)
            recorder = self._recorder()
            if recorder is not None:
                recorder.record_setpoint(out.safe_command, sent_s)
        # The safety work of this tick is done (checks, filter, setpoint): only now may the
        # dead-man be fed. What follows (recording, figures) cannot hold the vehicle up.
        self.deadman.beat(self.clock())
        if out.gimbal_command is not None:
            await self._send_gimbal(out)
        for failure in worker.pop_failures():
            self._fault("tracker", failure)
        self._record(inputs, out, tel, frame)
        estimated = step.estimate.range_m if step.estimate else None
        self.metrics.set_follow_distance(
            now - self._start_s, step.controller.config.follow_distance_m
        )
        self.sampler.sample(now - self._start_s, step.state, tel, frame, estimated)
        self._on_transitions()
        return out

    async def _send_gimbal(self, out: TickOutput) -> None:
        """The step's gimbal rates, while the app holds the gimbal; a failed send is a
        fault once per run of failures (the gimbal's watch judges what follows)."""
        gimbal = self.link.gimbal
        if gimbal is None or not gimbal.in_control or out.gimbal_command is None:
            return
        try:
            await gimbal.send_rates(out.gimbal_command)
        except FlightLinkError as exc:
            if not self._gimbal_failing:
                self._fault("gimbal", str(exc))
            self._gimbal_failing = True
            return
        self._gimbal_failing = False
        recorder = self._recorder()
        if recorder is not None:
            recorder.record_setpoint(out.gimbal_command, self.clock())

    def _record(
        self, inputs: TickInput, out: TickOutput, tel: Telemetry, frame: Frame | None
    ) -> None:
        """One tick as the replay needs it (docs/replay.md): ``camera_*`` name the newest
        camera frame the tick saw (the supervisor's stall clock and the box scale)."""
        recorder = self._recorder()
        if recorder is None:
            return
        if recorder.stopped and not self._recorder_fault:
            self._recorder_fault = True  # the flight goes on; the operator must know
            stats = recorder.stats()
            self._fault("recorder", f"recording stopped ({stats.stop_reason}): {stats.stop_detail}")
        recorder.record_telemetry(tel, t_s=inputs.t_s)
        update = inputs.track
        recorder.record_result(
            update.frame_index if update is not None else -1,
            track=update,
            estimate=out.estimate,
            command=out.command,
            safe_command=out.safe_command,
            state=out.state,
            t_s=inputs.t_s,
            dt_s=inputs.dt_s,
            telemetry=tel,
            sending=self.step.sending and self.link.offboard_active,
            camera_frame_index=frame.index if frame is not None else None,
            camera_t_capture_s=inputs.frame_t_capture_s,
            camera_size_px=list(inputs.frame_size_px) if frame is not None else None,
            can_search=inputs.can_search,
            gimbal_command=out.gimbal_command,
        )
