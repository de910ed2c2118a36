"""The app as a MAVLink camera on a ground-station link: QGroundControl's click-to-track.

A camera component (``MAV_COMP_ID_CAMERA``, MAV_TYPE_CAMERA) on ``gcs_camera.url``,
beside the autopilot's own link, spoken with pymavlink in its own thread:

- HEARTBEAT at 1 Hz; CAMERA_INFORMATION (with the tracking-point and tracking-rectangle
  capability flags) on MAV_CMD_REQUEST_MESSAGE;
- MAV_CMD_CAMERA_TRACK_RECTANGLE and MAV_CMD_CAMERA_TRACK_POINT (normalised image
  coordinates) select the target, MAV_CMD_CAMERA_STOP_TRACKING cancels it: each is
  handed to the app's loop (``on_select`` / ``on_cancel``), which answers with the
  result, acknowledged to the ground station as ACCEPTED or DENIED;
- CAMERA_TRACKING_IMAGE_STATUS at the rate MAV_CMD_SET_MESSAGE_INTERVAL asks for, with
  the tracked rectangle.

Engaging stays an explicit operator action (MQTT or ``follow engage``): a click in the
video only selects.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mav

from follow.config import GcsCameraConfig

__all__ = ["GcsCameraLink", "TrackingStatus"]

_log = logging.getLogger(__name__)

NormBox = tuple[float, float, float, float]  # x, y, w, h as fractions of the image


@dataclass(frozen=True)
class TrackingStatus:
    """What the camera reports: whether it tracks, and the box as image fractions."""

    active: bool
    box_norm: NormBox | None = None


class GcsCameraLink:
    """The camera protocol in a thread (see the module docstring).

    ``on_select(box_norm)`` and ``on_cancel()`` run in this thread and return
    ``(accepted, reason)``; they must hand the work to the app's loop and wait for it.
    ``status()`` is read from this thread too.
    """

    def __init__(
        self,
        config: GcsCameraConfig,
        on_select: Callable[[NormBox], tuple[bool, str]],
        on_cancel: Callable[[], tuple[bool, str]],
        status: Callable[[], TrackingStatus],
        image_size_px: Callable[[], tuple[int, int] | None],
    ) -> None:
        self.config = config
        self._on_select = on_select
        self._on_cancel = on_cancel
        self._status = status
        self._image_size_px = image_size_px
        self._conn: Any = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="gcs-camera", daemon=True)
        self._status_interval_s = 0.0  # 0: not streamed until asked
        self._t0 = time.monotonic()
        self.commands_handled = 0

    def __enter__(self) -> GcsCameraLink:
        self._conn = mavutil.mavlink_connection(
            self.config.url,
            source_system=self.config.system_id,
            source_component=self.config.component_id,
        )
        # MAVLink 2 (the camera messages' extension fields) whatever the process's default.
        self._conn.mav = mav.MAVLink(
            self._conn, srcSystem=self.config.system_id, srcComponent=self.config.component_id
        )
        self._conn.mav.robust_parsing = True
        self._thread.start()
        _log.info("MAVLink camera on %s (component %d)", self.config.url, self.config.component_id)
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=3.0)
        if self._conn is not None:
            self._conn.close()

    # -- the thread ---------------------------------------------------------------------

    def _run(self) -> None:
        next_heartbeat = next_status = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            try:
                if now >= next_heartbeat:
                    self._send_heartbeat()
                    next_heartbeat = now + 1.0
                if self._status_interval_s > 0 and now >= next_status:
                    self._send_status()
                    next_status = now + self._status_interval_s
                msg = self._conn.recv_match(blocking=True, timeout=0.02)
                if msg is not None and msg.get_type() in ("COMMAND_LONG", "COMMAND_INT"):
                    self._command(msg)
            except Exception:  # a bad packet or a send error must not end the camera
                _log.exception("MAVLink camera: message handling failed")
                time.sleep(0.1)

    def _send_heartbeat(self) -> None:
        self._conn.mav.heartbeat_send(
            mav.MAV_TYPE_CAMERA, mav.MAV_AUTOPILOT_INVALID, 0, 0, mav.MAV_STATE_ACTIVE
        )

    def _boot_ms(self) -> int:
        return int((time.monotonic() - self._t0) * 1000) & 0xFFFFFFFF

    def _send_information(self) -> None:
        size = self._image_size_px() or (0, 0)
        flags = (
            mav.CAMERA_CAP_FLAGS_HAS_TRACKING_POINT | mav.CAMERA_CAP_FLAGS_HAS_TRACKING_RECTANGLE
        )
        self._conn.mav.camera_information_send(
            self._boot_ms(),
            list(b"siamfollow".ljust(32, b"\0")),
            list(b"SiamAPN tracker".ljust(32, b"\0")),
            0,
            math.nan,
            math.nan,
            math.nan,
            int(size[0]),
            int(size[1]),
            0,
            flags,
            0,
            b"",
        )

    def _send_status(self) -> None:
        status = self._status()
        nan = math.nan
        if status.active and status.box_norm is not None:
            x, y, w, h = status.box_norm
            self._conn.mav.camera_tracking_image_status_send(
                mav.CAMERA_TRACKING_STATUS_FLAGS_ACTIVE,
                mav.CAMERA_TRACKING_MODE_RECTANGLE,
                mav.CAMERA_TRACKING_TARGET_DATA_IN_STATUS,
                x + w / 2,
                y + h / 2,
                nan,
                x,
                y,
                x + w,
                y + h,
            )
        else:
            self._conn.mav.camera_tracking_image_status_send(
                mav.CAMERA_TRACKING_STATUS_FLAGS_IDLE,
                mav.CAMERA_TRACKING_MODE_NONE,
                mav.CAMERA_TRACKING_TARGET_DATA_NONE,
                nan, nan, nan, nan, nan, nan, nan,
            )  # fmt: skip

    def _ack(self, msg: Any, result: int) -> None:
        self._conn.mav.command_ack_send(
            msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
        )

    def _command(self, msg: Any) -> None:
        target = (getattr(msg, "target_system", 0), getattr(msg, "target_component", 0))
        if target[0] not in (0, self.config.system_id) or target[1] not in (
            0,
            self.config.component_id,
        ):
            return
        self.commands_handled += 1
        p = [msg.param1, msg.param2, msg.param3, msg.param4]
        cmd = int(msg.command)
        if cmd == mav.MAV_CMD_REQUEST_MESSAGE:
            if int(p[0]) == mav.MAVLINK_MSG_ID_CAMERA_INFORMATION:
                self._ack(msg, mav.MAV_RESULT_ACCEPTED)
                self._send_information()
            elif int(p[0]) == mav.MAVLINK_MSG_ID_CAMERA_TRACKING_IMAGE_STATUS:
                self._ack(msg, mav.MAV_RESULT_ACCEPTED)
                self._send_status()
            else:
                self._ack(msg, mav.MAV_RESULT_UNSUPPORTED)
        elif cmd == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            if int(p[0]) != mav.MAVLINK_MSG_ID_CAMERA_TRACKING_IMAGE_STATUS:
                self._ack(msg, mav.MAV_RESULT_UNSUPPORTED)
                return
            interval_us = float(p[1])
            self._status_interval_s = 0.0 if interval_us < 0 else (interval_us or 200_000) / 1e6
            self._ack(msg, mav.MAV_RESULT_ACCEPTED)
        elif cmd == mav.MAV_CMD_CAMERA_TRACK_RECTANGLE:
            box = _rectangle(p[0], p[1], p[2], p[3])
            self._select(msg, box)
        elif cmd == mav.MAV_CMD_CAMERA_TRACK_POINT:
            radius = p[2] if math.isfinite(p[2]) and p[2] > 0 else self.config.point_box_frac / 2
            box = _rectangle(p[0] - radius, p[1] - radius, p[0] + radius, p[1] + radius)
            self._select(msg, box)
        elif cmd == mav.MAV_CMD_CAMERA_STOP_TRACKING:
            ok, reason = self._on_cancel()
            _log.info("ground-station stop tracking: %s", reason)
            self._ack(msg, mav.MAV_RESULT_ACCEPTED if ok else mav.MAV_RESULT_DENIED)
        else:
            self._ack(msg, mav.MAV_RESULT_UNSUPPORTED)

    def _select(self, msg: Any, box: NormBox | None) -> None:
        if box is None:
            _log.info("track command with coordinates outside 0..1 refused")
            self._ack(msg, mav.MAV_RESULT_DENIED)
            return
        ok, reason = self._on_select(box)
        _log.info("ground-station selection %s: %s", "accepted" if ok else "refused", reason)
        self._ack(msg, mav.MAV_RESULT_ACCEPTED if ok else mav.MAV_RESULT_DENIED)


def _rectangle(x0: float, y0: float, x1: float, y1: float) -> NormBox | None:
    """A normalised rectangle from two corners, clipped to the image; None when unusable."""
    values = (x0, y0, x1, y1)
    if not all(math.isfinite(v) for v in values):
        return None
    x0, x1 = sorted((max(0.0, min(1.0, x0)), max(0.0, min(1.0, x1))))
    y0, y1 = sorted((max(0.0, min(1.0, y0)), max(0.0, min(1.0, y1))))
    if x1 - x0 <= 0.0 or y1 - y0 <= 0.0:
        return None
    return (x0, y0, x1 - x0, y1 - y0)
