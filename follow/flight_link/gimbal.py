"""The vehicle's gimbal through MAVSDK's Gimbal plugin (MAVLink Gimbal Protocol v2).

The autopilot is the gimbal manager (PX4 with ``MNT_MODE_OUT`` = MAVLink v2, ArduPilot
4.3+; docs/gimbal.md). MAVSDK finds the gimbal from the manager's
GIMBAL_MANAGER_INFORMATION, reports its attitude (GIMBAL_DEVICE_ATTITUDE_STATUS) and who
controls it (GIMBAL_MANAGER_STATUS), takes and releases control
(MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE) and streams rates (one GIMBAL_MANAGER_SET_ATTITUDE
per call, rates only). The manager stops a rate that is not renewed (the sim within 1 s),
so a stopped app leaves the gimbal still. Nothing here needs pymavlink.

``GimbalLink`` folds the attitude (pitch from the horizon, yaw from the heading) and the
controller into the telemetry snapshot (``Telemetry.gimbal_*``), stamped with the
monotonic receive time. The plugin's subscriptions call back on MAVSDK's own thread;
the fold is thread-safe. Commands are MAVSDK's blocking calls, run in the link's
executor.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
from collections.abc import Callable
from concurrent.futures import Executor
from typing import Any

from mavsdk.asyncio import MavsdkError
from mavsdk.plugins.gimbal import ControlMode, Gimbal, GimbalMode, SendMode

from follow.core.types import GIMBAL_APP_CONTROLS, GimbalCommand
from follow.flight_link.errors import FlightLinkCommandError
from follow.flight_link.telemetry_fold import TelemetryFold

__all__ = ["GimbalLink", "controller_name"]

_log = logging.getLogger(__name__)


def controller_name(sysid: int, compid: int, own: tuple[int, int]) -> str:
    """How ``Telemetry.gimbal_controller`` names a primary controller: "" for nobody,
    ``GIMBAL_APP_CONTROLS`` for ``own`` (this app's ids), else "system S component C"."""
    if sysid == 0 and compid == 0:
        return ""
    if (sysid, compid) == own:
        return GIMBAL_APP_CONTROLS
    return f"system {sysid} component {compid}"


def _result_name(exc: BaseException) -> str:
    result = getattr(exc, "result", None)
    return getattr(result, "name", type(exc).__name__)


class GimbalLink:
    """One gimbal of one connected system (see the module docstring).

    ``gimbal_id`` None takes the only gimbal the vehicle lists; with more than one, none
    is taken and ``problem`` says so. ``own_ids`` are this app's MAVLink system and
    component ids, to tell its own control from another's.
    """

    def __init__(
        self,
        raw_system: Any,
        fold: TelemetryFold,
        gimbal_id: int | None,
        own_ids: tuple[int, int],
        executor: Executor,
        clock_s: Callable[[], float],
    ) -> None:
        self._plugin: Gimbal | None = Gimbal(raw_system)
        self._fold = fold
        self._wanted_id = gimbal_id
        self._own = own_ids
        self._executor = executor
        self._clock_s = clock_s
        self._lock = threading.Lock()
        self.gimbal_id: int | None = gimbal_id
        self.problem = ""
        self.in_control = False  # the app took control and has not released it
        self._handles: list[tuple[Callable[[Any], None], Any]] = []
        self.attitudes = 0
        plugin = self._plugin
        self._handles = [
            (plugin.unsubscribe_gimbal_list, plugin.subscribe_gimbal_list(self._on_list)),
            (plugin.unsubscribe_attitude, plugin.subscribe_attitude(self._on_attitude)),
            (
                plugin.unsubscribe_control_status,
                plugin.subscribe_control_status(self._on_control),
            ),
        ]

    # ---- what MAVSDK reports (its thread) ------------------------------------------------

    def _on_list(self, gimbals: Any, _user_data: Any = None) -> None:
        before = self.problem
        self._choose(list(getattr(gimbals, "gimbals", [])))
        if self.problem and self.problem != before:
            _log.error("gimbal not pointed: %s", self.problem)

    def _choose(self, items: list[Any]) -> None:
        """The gimbal to point among those the vehicle lists (``problem`` says why none)."""
        ids = [int(item.gimbal_id) for item in items]
        with self._lock:
            if self._wanted_id is not None:
                self.problem = (
                    ""
                    if self._wanted_id in ids
                    else (f"gimbal {self._wanted_id} not among the vehicle's gimbals {ids}")
                )
                return
            if len(ids) == 1:
                if self.gimbal_id != ids[0]:
                    _log.info("gimbal %d found (%s %s)", ids[0], items[0].vendor_name,
                              items[0].model_name)  # fmt: skip
                self.gimbal_id, self.problem = ids[0], ""
            elif len(ids) > 1:
                self.gimbal_id = None
                self.problem = f"the vehicle has {len(ids)} gimbals {ids}: set gimbal.gimbal_id"

    def _ours(self, gimbal_id: int) -> bool:
        with self._lock:
            return self.gimbal_id is not None and int(gimbal_id) == self.gimbal_id

    def _on_attitude(self, attitude: Any, _user_data: Any = None) -> None:
        if not self._ours(attitude.gimbal_id):
            return
        euler = attitude.euler_angle_forward
        self.attitudes += 1
        self._fold.on_gimbal_attitude(float(euler.pitch_deg), float(euler.yaw_deg), self._clock_s())

    def _on_control(self, status: Any, _user_data: Any = None) -> None:
        if not self._ours(status.gimbal_id):
            return
        name = controller_name(
            int(status.sysid_primary_control), int(status.compid_primary_control), self._own
        )
        self._fold.on_gimbal_controller(name)

    # ---- commands ------------------------------------------------------------------------

    async def _call(self, what: str, call: Callable[[Gimbal, int], Any]) -> None:
        plugin = self._plugin
        gimbal_id = self.gimbal_id
        if plugin is None:
            raise FlightLinkCommandError(what, "CLOSED", "the gimbal link is closed")
        if gimbal_id is None:
            raise FlightLinkCommandError(what, "NO_GIMBAL", self.problem or "no gimbal found")
        try:
            await asyncio.get_running_loop().run_in_executor(
                self._executor, call, plugin, gimbal_id
            )
        except MavsdkError as exc:
            raise FlightLinkCommandError(what, _result_name(exc), str(exc)) from exc

    async def take_control(self) -> None:
        """Take primary control of the gimbal."""
        await self._call("gimbal take_control", lambda p, i: p.take_control(i, ControlMode.PRIMARY))
        self.in_control = True

    async def send_rates(self, command: GimbalCommand) -> None:
        """Stream pitch and yaw rates (yaw following the vehicle's heading)."""
        if not command.is_finite:
            raise FlightLinkCommandError("gimbal rates", "NOT_FINITE", repr(command))
        pitch, yaw = float(command.pitch_rate_deg_s), float(command.yaw_rate_deg_s)
        await self._call(
            "gimbal rates",
            lambda p, i: p.set_angular_rates(
                i, 0.0, pitch, yaw, GimbalMode.YAW_FOLLOW, SendMode.STREAM
            ),
        )

    async def release_control(self) -> None:
        """Zero rates, then release control (only where the app took it)."""
        if not self.in_control:
            return
        self.in_control = False
        try:
            await self.send_rates(GimbalCommand.zero())
        finally:
            await self._call("gimbal release_control", lambda p, i: p.release_control(i))

    async def close(self, release_timeout_s: float | None) -> None:
        """Release control if held (within ``release_timeout_s``; None: the vehicle is
        gone, do not try), end the subscriptions and destroy the plugin (before the
        ``Mavsdk`` instance goes)."""
        if self.in_control and release_timeout_s is not None:
            with contextlib.suppress(Exception):
                await asyncio.wait_for(self.release_control(), release_timeout_s)
        self.in_control = False
        plugin, self._plugin = self._plugin, None
        if plugin is None:
            return
        for unsubscribe, handle in self._handles:
            with contextlib.suppress(Exception):
                unsubscribe(handle)
        self._handles = []
        plugin.destroy()
