"""The stateful SiamAPN tracker (the official per-frame procedure, spec section 6)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from tracker.config import TrackerConfig
from tracker.crop import crop_patch_hwc
from tracker.errors import TrackerError
from tracker.inference import InferenceModel, resolve_precision
from tracker.models import HeadOutputs, SiamAPN, TemplateFeatures
from tracker.postprocess import decide_step, hanning_window
from tracker.types import TrackResult
from tracker.validation import check_box, check_frame

__all__ = ["NotInitialisedError", "SiamAPNTracker", "TrackerState"]


class NotInitialisedError(TrackerError, RuntimeError):
    """``update`` was called before ``init``."""


@dataclass(frozen=True)
class TrackerState:
    """The per-target state between frames: centre and size in frame pixels, padding mean."""

    centre_xy: tuple[float, float]
    size_wh: tuple[float, float]
    channel_mean_bgr: tuple[float, float, float]


class SiamAPNTracker:
    """SiamAPN single-object tracker; satisfies :class:`tracker.Tracker`.

    The tracker works on its own copy of ``model`` prepared for ``config.precision`` on
    ``device``. Template features (and the template-side convs of the APN and heads) are
    computed once in :meth:`init`.
    """

    def __init__(
        self,
        model: SiamAPN | None,
        config: TrackerConfig | None = None,
        device: str | torch.device = "cpu",
        inference: Any = None,
    ) -> None:
        """``inference`` (e.g. ``tracker.onnx_runtime.OnnxInferenceModel``) replaces the
        torch network built from ``model``: same crops, post-processing and lost logic.
        ``config`` defaults to :meth:`TrackerConfig.for_model` (the network's geometry and
        the constants tuned with its weights); a config for another geometry is an error."""
        self.device = torch.device(device)
        if self.device.type == "cuda" and not torch.cuda.is_available():
            raise ValueError(f"device {self.device} requested but CUDA is not available")
        network = inference if inference is not None else model
        if network is None:
            raise ValueError("SiamAPNTracker needs a model or an inference runtime")
        self.config = config or TrackerConfig.for_model(network)
        self.config.check_geometry(network)
        if inference is not None:
            self.precision = str(inference.precision)
            self._model = inference
        else:
            assert model is not None
            self.precision = resolve_precision(self.config.precision, self.device)
            self._model = InferenceModel(
                model, self.precision, self.device, packed=self.config.packed_graph
            )
        self._window = hanning_window(self.config.score_size)
        self._state: TrackerState | None = None
        self._template: TemplateFeatures | None = None
        self._low_frames = 0

    @property
    def state(self) -> TrackerState | None:
        """The current target state, or ``None`` before :meth:`init`."""
        return self._state

    def restore(self, state: TrackerState) -> None:
        """Continue from ``state`` (e.g. another tracker's) keeping this tracker's template."""
        if self._template is None:
            raise NotInitialisedError("call init() before restore()")
        self._state = state

    def recentre(self, centre_xy: tuple[float, float]) -> None:
        """Search around ``centre_xy`` (frame pixels) from the next frame on, keeping the
        size, the template and the count of low frames (a no-op before :meth:`init`)."""
        if self._state is not None and all(math.isfinite(v) for v in centre_xy):
            cx, cy = (float(v) for v in centre_xy)
            self._state = dataclasses.replace(self._state, centre_xy=(cx, cy))

    def _crop(self, frame: np.ndarray, side: float, model_size: int) -> torch.Tensor:
        assert self._state is not None
        patch = crop_patch_hwc(
            frame,
            self._state.centre_xy,
            model_size,
            max(1, round(side)),
            np.asarray(self._state.channel_mean_bgr),
        )
        # 1x3xHxW uint8 with channels-last strides: the network's input is one conversion
        nchw = torch.from_numpy(np.ascontiguousarray(patch)).permute(2, 0, 1).unsqueeze(0)
        return self._model.to_input(nchw)

    def _context_side(self) -> float:
        assert self._state is not None
        w, h = self._state.size_wh
        context = self.config.context_amount * (w + h)
        return math.sqrt((w + context) * (h + context))

    def init(self, frame_bgr: np.ndarray, box_xywh: Sequence[float]) -> None:
        """Start on ``box_xywh`` (x, y, w, h pixels; may reach outside the frame)."""
        frame = check_frame(frame_bgr)
        x, y, w, h = check_box(box_xywh, (frame.shape[1], frame.shape[0]))
        mean = frame.reshape(-1, 3).mean(axis=0)
        self._state = TrackerState(
            centre_xy=(x + (w - 1) / 2.0, y + (h - 1) / 2.0),
            size_wh=(w, h),
            channel_mean_bgr=(float(mean[0]), float(mean[1]), float(mean[2])),
        )
        self._low_frames = 0
        side = round(self._context_side())
        with torch.inference_mode():
            z = self._crop(frame, side, self.config.exemplar_size_px)
            self._template = self._model.net.template(z)

    def head_outputs(self, frame_bgr: np.ndarray) -> tuple[HeadOutputs, float]:
        """Network outputs for the search crop of ``frame_bgr`` at the current state.

        Returns the outputs and ``scale_z`` (model pixels per frame pixel); no state change.
        """
        if self._state is None or self._template is None:
            raise NotInitialisedError("call init() before update()")
        frame = check_frame(frame_bgr)
        sz = self._context_side()
        scale_z = self.config.exemplar_size_px / sz
        side = sz * self.config.instance_size_px / self.config.exemplar_size_px
        with torch.inference_mode():
            x = self._crop(frame, side, self.config.instance_size_px)
            outputs = self._model.net.track(x, self._template)
        return outputs, scale_z

    def update(self, frame_bgr: np.ndarray) -> TrackResult:
        """Track into ``frame_bgr`` (any size, HxWx3 uint8) and return the new box."""
        outputs, scale_z = self.head_outputs(frame_bgr)
        state = self._state
        assert state is not None
        cls1, cls2, cls3, loc, shape = (
            t[0].float().cpu().numpy()
            for t in (outputs.cls1, outputs.cls2, outputs.cls3, outputs.loc, outputs.shape)
        )
        decision = decide_step(
            cls1,
            cls2,
            cls3,
            loc,
            shape,
            centre_xy=state.centre_xy,
            size_wh=state.size_wh,
            scale_z=scale_z,
            config=self.config,
            window=self._window,
        )
        values = (*decision.centre_xy, *decision.size_wh, decision.score)
        if not all(math.isfinite(v) for v in values):
            self._low_frames = self.config.lost_after_frames
            return TrackResult(box_xywh=self._box(state), score=float("-inf"), lost=True)
        height, width = frame_bgr.shape[:2]
        lo = self.config.min_size_px
        cx = min(max(decision.centre_xy[0], 0.0), float(width))
        cy = min(max(decision.centre_xy[1], 0.0), float(height))
        w = max(lo, min(decision.size_wh[0], float(width)))
        h = max(lo, min(decision.size_wh[1], float(height)))
        self._state = TrackerState((cx, cy), (w, h), state.channel_mean_bgr)
        low = decision.score < self.config.lost_score_threshold
        self._low_frames = self._low_frames + 1 if low else 0
        return TrackResult(
            box_xywh=self._box(self._state),
            score=decision.score,
            lost=self._low_frames >= self.config.lost_after_frames,
        )

    @staticmethod
    def _box(state: TrackerState) -> tuple[float, float, float, float]:
        (cx, cy), (w, h) = state.centre_xy, state.size_wh
        return (cx - w / 2.0, cy - h / 2.0, w, h)
