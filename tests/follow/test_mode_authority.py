"""Who owns the flight mode, with mode reports that lag the app's commands."""

from __future__ import annotations

from follow.core.types import FlightMode
from follow.safety.mode_authority import ModeAuthority, ModeCommand


def test_a_late_offboard_report_after_the_apps_own_stop_does_not_yield() -> None:
    # The dead-man stopped offboard while the event loop was held up: the link still read
    # HOLD (OFFBOARD's heartbeat was queued), and OFFBOARD arrived after the stop. The
    # app had set both modes; reading the late one as a pilot's made the app yield, and
    # the operator's next engage ended at once as a takeover.
    modes = ModeAuthority()
    modes.grant(ModeCommand.OFFBOARD, FlightMode.HOLD)
    assert modes.commanded(ModeCommand.HOLD, FlightMode.HOLD)
    assert modes.pending == ModeCommand.HOLD  # the HOLD read at the stop predates OFFBOARD
    assert not modes.observe(FlightMode.OFFBOARD)
    assert modes.pending == ModeCommand.HOLD
    assert not modes.observe(FlightMode.HOLD)
    assert modes.pending is None and modes.may_command
    assert modes.observe(FlightMode.OFFBOARD)  # after the Hold was seen: not the app's
    assert modes.yielded_to == FlightMode.OFFBOARD and not modes.may_command


def test_someone_elses_mode_yields_at_once_while_a_command_is_unseen() -> None:
    modes = ModeAuthority()
    modes.grant(ModeCommand.OFFBOARD, FlightMode.HOLD)
    assert modes.commanded(ModeCommand.HOLD, FlightMode.HOLD)
    assert modes.observe(FlightMode.POSCTL)  # a pilot's stick mode
    assert not modes.may_command
    assert not modes.commanded(ModeCommand.LAND, FlightMode.POSCTL)


def test_the_mode_read_at_the_command_is_tolerated_until_the_command_shows() -> None:
    modes = ModeAuthority()
    modes.grant(ModeCommand.OFFBOARD, FlightMode.HOLD)
    assert modes.pending == ModeCommand.OFFBOARD
    assert not modes.observe(FlightMode.HOLD)  # the switch takes a heartbeat or two
    assert not modes.observe(FlightMode.OFFBOARD)
    assert modes.pending is None
    assert modes.observe(FlightMode.HOLD)  # after OFFBOARD: someone else's Hold


def test_a_command_from_a_seen_mode_is_confirmed_at_once() -> None:
    modes = ModeAuthority()
    modes.use_ardupilot()
    modes.grant(ModeCommand.TAKEOFF, FlightMode.STABILIZED)
    assert not modes.observe(FlightMode.OFFBOARD)  # GUIDED, the take-off's own mode
    modes.grant(ModeCommand.OFFBOARD, FlightMode.OFFBOARD)  # engage from GUIDED
    assert modes.pending is None
    assert modes.observe(FlightMode.LOITER)
