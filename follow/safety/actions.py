"""What the safety supervisor asks the app to do, and the record of its transitions.

The supervisor (``follow.safety.supervisor``) is pure: it returns these values and the app executes
them, in order, through the flight link.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from follow.core.types import FollowState

__all__ = [
    "Action",
    "Decision",
    "Hold",
    "Land",
    "PointGimbal",
    "ReleaseGimbal",
    "ReturnToLaunch",
    "SendZero",
    "StartOffboard",
    "StopOffboard",
    "StopSetpoints",
    "Transition",
]


@dataclass(frozen=True)
class SendZero:
    """Send the zero velocity setpoint now (do not wait for the next loop tick)."""

    reason: str


@dataclass(frozen=True)
class StartOffboard:
    """Send a zero setpoint, then start offboard and the setpoint stream."""

    reason: str


@dataclass(frozen=True)
class StopOffboard:
    """Stop the setpoint stream and leave offboard ourselves."""

    reason: str


@dataclass(frozen=True)
class StopSetpoints:
    """Stop the setpoint stream and command NO mode: the pilot has the vehicle."""

    reason: str


@dataclass(frozen=True)
class Hold:
    """Command the autopilot's Hold (loiter) mode."""

    reason: str


@dataclass(frozen=True)
class Land:
    """Command a landing where the vehicle is."""

    reason: str


@dataclass(frozen=True)
class ReturnToLaunch:
    """Command a return to the launch point."""

    reason: str


@dataclass(frozen=True)
class PointGimbal:
    """Take control of the gimbal (Gimbal Protocol v2, primary) to point it."""

    reason: str


@dataclass(frozen=True)
class ReleaseGimbal:
    """Send the gimbal zero rates and release control of it."""

    reason: str


Action = (
    SendZero | StartOffboard | StopOffboard | StopSetpoints | Hold | Land | ReturnToLaunch
    | PointGimbal | ReleaseGimbal
)  # fmt: skip


@dataclass(frozen=True)
class Transition:
    """One state change: when (the supervisor's clock), from, to and why."""

    t_s: float
    from_state: FollowState
    to_state: FollowState
    reason: str


@dataclass(frozen=True)
class Decision:
    """The answer to an operator command: accepted or not, why, and what to do."""

    accepted: bool
    reason: str
    actions: tuple[Action, ...] = field(default=())
