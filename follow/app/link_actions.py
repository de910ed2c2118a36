"""The pipeline's actions carried out through the flight link, in order.

``FollowStep`` decides and models each action's effect on what the app sends; this runner
makes the link calls. A call that fails is a published fault, and the step says what
follows (a failed offboard start: hold). Offboard that comes up after the supervisor has
stopped meanwhile (a takeover or a breach while it started) is withdrawn at once.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from follow.core.types import VelocityCommand
from follow.flight_link import FlightLinkCommandError, FlightLinkError, MavsdkFlightLink
from follow.pipeline.step import FollowStep
from follow.safety import actions as act
from follow.safety.deadman import DeadManSwitch

__all__ = ["ActionRunner"]


class ActionRunner:
    """Runs actions against ``link`` for ``step``; ``fault(where, detail)`` reports."""

    def __init__(
        self,
        link: MavsdkFlightLink,
        step: FollowStep,
        deadman: DeadManSwitch,
        clock: Callable[[], float],
        fault: Callable[[str, str], None],
    ) -> None:
        self.link = link
        self.step = step
        self.deadman = deadman
        self.clock = clock
        self.fault = fault

    async def run(self, actions: Sequence[act.Action]) -> None:
        """Carry out ``actions`` (and whatever a failure leads to), in order."""
        pending = list(actions)
        while pending:
            action = pending.pop(0)
            try:
                await self._one(action)
            except FlightLinkError as exc:
                self.fault(type(action).__name__, str(exc))
                pending += self.step.action_failed(action, self.clock(), str(exc))

    async def _one(self, action: act.Action) -> None:
        link = self.link
        if isinstance(action, act.SendZero):
            if link.offboard_active:
                await link.send(VelocityCommand.zero())
        elif isinstance(action, act.StartOffboard):
            await link.start_offboard(VelocityCommand.zero())
            if self.step.supervisor.commanding:
                self.deadman.arm(self.clock())
            else:  # stopped while offboard was starting (a takeover, a breach)
                await self._withdraw()
        elif isinstance(action, act.StopSetpoints):
            self.deadman.disarm()
            if link.offboard_active:  # zero, so MAVSDK's resend is zero too
                await link.stop_setpoints()
        elif isinstance(action, act.StopOffboard):
            self.deadman.disarm()
            if link.offboard_active:
                await link.stop_offboard()
        elif isinstance(action, act.Hold):
            await link.hold()
        elif isinstance(action, act.Land):
            await link.land()
        elif isinstance(action, act.ReturnToLaunch):
            await link.return_to_launch()
        elif isinstance(action, act.PointGimbal):
            if link.gimbal is None:
                raise FlightLinkCommandError("gimbal take_control", "NO_GIMBAL", "no gimbal link")
            await link.gimbal.take_control()
        elif isinstance(action, act.ReleaseGimbal) and link.gimbal is not None:
            await link.gimbal.release_control()

    async def _withdraw(self) -> None:
        """Hold where the app owns the mode, else only zero the setpoint, command nothing."""
        self.step.offboard_withdrawn()
        self.deadman.disarm()
        if self.link.may_command_mode:
            await self.link.stop_offboard()
        else:
            await self.link.stop_setpoints()
