"""``SimCameraSource``: the sim camera rendering the scenario from the vehicle's pose.

A thread renders at the scenario's fps (or ``config.fps``) from whatever pose the
``pose_provider`` returns: the latest telemetry pose and the scenario time to render
at (and, with a gimbal, the camera mount its reported attitude gives), or None while
there is none (then nothing is rendered and the source stalls).
Because the pose comes from telemetry, the same source works with the in-process sim
vehicle and with a real SITL. The ground truth of each rendered frame is kept for the
oracle tracker and for evaluation (``truth_for(index)``, ``latest_with_truth()``).
"""

from __future__ import annotations

import collections
import importlib
import logging
import threading
import time
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from follow.config import SimSourceConfig
from follow.core.geometry import CameraMount, Pose
from follow.core.types import Frame, Telemetry
from follow.sources.base import ThreadedSlotSource

__all__ = [
    "CAMERA_FAULTS",
    "PoseProvider",
    "Renderer",
    "SimCameraSource",
    "pose_from_telemetry",
]

CAMERA_FAULTS = ("stall", "blank", "corrupt")
"""What the sim camera can play of a failing real one: no frames, black frames, noise."""

_log = logging.getLogger(__name__)

PoseProvider = Callable[[], "tuple[Pose, float] | tuple[Pose, float, CameraMount | None] | None"]
"""Returns the camera vehicle's pose and the scenario time to render at (and optionally
the camera's mount now: a gimbal's attitude), or None."""

_TRUTH_HISTORY = 256


class Renderer(Protocol):
    """What ``sim.camera.SimCamera`` offers: ``render(pose, t_s)`` with ``image_bgr``, ``truth``."""

    def render(self, pose: Pose, t_s: float) -> Any:
        """Render the scene seen from ``pose`` at scenario time ``t_s`` (a renderer that
        takes a gimbal's mount also accepts ``mount=``)."""
        ...


def pose_from_telemetry(telemetry: Telemetry) -> Pose:
    """The vehicle pose in a telemetry snapshot (NED metres, Euler degrees to radians)."""
    import math

    return Pose(
        north_m=telemetry.north_m,
        east_m=telemetry.east_m,
        down_m=telemetry.down_m,
        roll_rad=math.radians(telemetry.roll_deg),
        pitch_rad=math.radians(telemetry.pitch_deg),
        yaw_rad=math.radians(telemetry.yaw_deg),
    )


class SimCameraSource(ThreadedSlotSource):
    """A ``FrameSource`` over the sim camera; see the module docstring.

    ``renderer`` defaults to ``sim.camera.SimCamera(scenario)``; any object with the
    same ``render`` method will do.
    """

    def __init__(
        self,
        scenario: Any,
        pose_provider: PoseProvider,
        config: SimSourceConfig | None = None,
        *,
        renderer: Renderer | None = None,
    ) -> None:
        self.config = config or SimSourceConfig()
        self.scenario = scenario
        self.fps = float(self.config.fps or scenario.camera.fps)
        self._pose_provider = pose_provider
        self._renderer = renderer
        super().__init__()
        self._truth_lock = threading.Lock()
        self._truths: collections.OrderedDict[int, Any] = collections.OrderedDict()
        self.render_errors = 0
        self.waits_for_pose = 0
        self.last_render_s = 0.0
        self._fault: str | None = None
        self._noise = np.random.default_rng(0)

    def inject_fault(self, fault: str | None) -> None:
        """Play a failing camera from now on: ``stall`` (no frames), ``blank`` (black
        frames) or ``corrupt`` (noise frames); None ends it. Faulty frames have no truth."""
        if fault is not None and fault not in CAMERA_FAULTS:
            raise ValueError(f"camera fault must be one of {CAMERA_FAULTS}, got {fault!r}")
        self._fault = fault
        _log.warning("sim camera fault: %s", fault or "cleared")

    def start(self) -> None:
        """Build the renderer (if not given) and start the render thread.

        Building ``SimCamera`` takes seconds (its ground texture): from asyncio code, call
        this (or enter the context) through ``asyncio.to_thread``.
        """
        if self._thread is not None:
            return
        if self._renderer is None:
            camera_module = importlib.import_module("sim.camera")
            self._renderer = camera_module.SimCamera(self.scenario)
        self._thread = threading.Thread(target=self._run, name="sim-camera", daemon=True)
        self._thread.start()

    # ---- FrameSource -----------------------------------------------------------

    @property
    def ended(self) -> bool:
        """The sim camera never ends."""
        return False

    # ---- ground truth ----------------------------------------------------------

    def truth_for(self, index: int) -> Any | None:
        """The ground truth of frame ``index`` (the last 256 frames are kept), or None."""
        with self._truth_lock:
            return self._truths.get(index)

    def latest_with_truth(self) -> tuple[Frame, Any] | None:
        """The newest frame with its ground truth, or None before the first."""
        frame = self._slot.latest()
        if frame is None:
            return None
        truth = self.truth_for(frame.index)
        return None if truth is None else (frame, truth)

    # ---- render thread ---------------------------------------------------------

    def _run(self) -> None:
        assert self._renderer is not None
        period_s = 1.0 / self.fps
        next_due = time.monotonic()
        while not self._stop.is_set():
            sample = self._pose_provider()
            if self._fault == "stall":
                pass
            elif sample is None:
                self.waits_for_pose += 1
            else:
                self._render(*sample)
            next_due += period_s
            delay = next_due - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)
            else:  # behind (slow render or loaded machine): skip ahead, never burst
                next_due = time.monotonic()

    def _render(self, pose: Pose, t_s: float, mount: CameraMount | None = None) -> None:
        assert self._renderer is not None
        t0 = time.monotonic()
        try:
            if mount is None:
                rendered = self._renderer.render(pose, t_s)
            else:
                rendered = self._renderer.render(pose, t_s, mount=mount)  # type: ignore[call-arg]
        except Exception:  # a bad pose must not kill the camera; counted and logged
            self.render_errors += 1
            _log.exception("sim camera render failed at t=%.3f", t_s)
            return
        self.last_render_s = time.monotonic() - t0
        image, truth = rendered.image_bgr, rendered.truth
        if self._fault == "blank":
            image, truth = np.zeros_like(image), None
        elif self._fault == "corrupt":
            image = self._noise.integers(0, 256, image.shape, dtype=np.uint8)
            truth = None
        # The truth is stored before the frame is published, so a consumer that sees
        # the frame always finds its truth.
        with self._truth_lock:
            index = self._slot.count
            self._truths[index] = truth
            while len(self._truths) > _TRUTH_HISTORY:
                self._truths.popitem(last=False)
        self._slot.put(image, t0)
