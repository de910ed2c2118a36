"""Tracker backends for the app, built from the ``tracker`` config section.

Both satisfy ``follow.app.tracking.FrameTracker`` (``init(frame, box)``, ``update(frame)``).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any

from follow.config import NanoTrackTrackerConfig, OracleTrackerConfig, SiamAPNTrackerConfig
from follow.core.types import Frame
from follow.tracking.oracle import OracleSettings, OracleTracker, TruthLike

__all__ = [
    "SiamAPNFrameTracker",
    "build_frame_tracker",
    "lost_score_of",
    "siamapn_overrides",
    "weights_identity",
]

_log = logging.getLogger(__name__)


def lost_score_of(config: AnyTrackerConfig) -> float | None:
    """The tracker's low-frame threshold: ``tracker.lost_score``, or for SiamAPN with it
    unset the value calibrated with its weights (their ``inference`` metadata; the
    tracker's default for weights without one); None for the oracle."""
    if isinstance(config, OracleTrackerConfig):
        return None
    if not isinstance(config, SiamAPNTrackerConfig) or config.lost_score is not None:
        return config.lost_score
    import tracker

    if config.runtime == "onnxruntime" and config.onnx_dir is not None:
        from tracker.onnx_runtime import onnx_inference_defaults

        defaults = onnx_inference_defaults(config.onnx_dir)
    else:
        from tracker.weights import inference_defaults

        defaults = inference_defaults(config.weights)
    fallback = tracker.TrackerConfig().lost_score_threshold
    return float(defaults.get("lost_score_threshold", fallback))


def siamapn_overrides(config: SiamAPNTrackerConfig) -> dict[str, Any]:
    """The ``tracker.TrackerConfig`` fields an app config's SiamAPN section sets; the rest
    come from the network and its weights (``TrackerConfig.for_model``)."""
    overrides: dict[str, Any] = {
        "lost_score_threshold": lost_score_of(config),
        "lost_after_frames": config.lost_after_frames,
    }
    if config.precision != "fp32":
        overrides["precision"] = config.precision
    if not config.packed_graph:
        overrides["packed_graph"] = False
    for name, field in (
        ("penalty_k", "penalty_k"),
        ("window_influence", "window_influence"),
        ("size_lr", "lr"),
    ):
        value = getattr(config, name)
        if value is not None:
            overrides[field] = value
    return overrides


class SiamAPNFrameTracker:
    """``tracker.SiamAPNTracker`` driven with ``Frame`` values."""

    def __init__(self, config: SiamAPNTrackerConfig) -> None:
        import tracker

        overrides = siamapn_overrides(config)
        if config.runtime == "onnxruntime":
            from tracker.onnx_runtime import OnnxInferenceModel

            assert config.onnx_dir is not None
            runtime = OnnxInferenceModel(config.onnx_dir)
            settings = tracker.TrackerConfig.for_model(runtime, **overrides)
            self._tracker = tracker.SiamAPNTracker(None, settings, inference=runtime)
            return
        from tracker.weights import load_weights

        model = load_weights(config.weights, device=config.device)
        settings = tracker.TrackerConfig.for_model(model, **overrides)
        self._tracker = tracker.SiamAPNTracker(model, settings, device=config.device)

    def init(self, frame: Frame, box_xywh_px: tuple[float, float, float, float]) -> None:
        """Start on the selected box of ``frame``."""
        self._tracker.init(frame.image_bgr, box_xywh_px)

    def update(self, frame: Frame) -> Any:
        """Track on ``frame``; returns a ``tracker.TrackResult``."""
        return self._tracker.update(frame.image_bgr)

    def recentre(self, centre_xy_px: tuple[float, float]) -> None:
        """Search around ``centre_xy_px`` from the next frame on (size, template kept)."""
        self._tracker.recentre(centre_xy_px)


class NanoTrackFrameTracker:
    """``tracker.eval.nanotrack.NanoTrackTracker`` driven with ``Frame`` values."""

    def __init__(self, config: NanoTrackTrackerConfig) -> None:
        from tracker.eval.nanotrack import NanoTrackTracker

        self._tracker = NanoTrackTracker(config.backbone_onnx, config.head_onnx, config.lost_score)

    def init(self, frame: Frame, box_xywh_px: tuple[float, float, float, float]) -> None:
        """Start on the selected box of ``frame``."""
        self._tracker.init(frame.image_bgr, box_xywh_px)

    def update(self, frame: Frame) -> Any:
        """Track on ``frame``; returns a ``tracker.TrackResult``."""
        return self._tracker.update(frame.image_bgr)


AnyTrackerConfig = SiamAPNTrackerConfig | NanoTrackTrackerConfig | OracleTrackerConfig


def build_frame_tracker(
    config: AnyTrackerConfig,
    truth_of: Callable[[int], TruthLike | None] | None,
    fps: float,
) -> SiamAPNFrameTracker | NanoTrackFrameTracker | OracleTracker:
    """The tracker a config describes. The oracle needs ``truth_of`` (the sim camera)."""
    if isinstance(config, SiamAPNTrackerConfig):
        return SiamAPNFrameTracker(config)
    if isinstance(config, NanoTrackTrackerConfig):
        return NanoTrackFrameTracker(config)
    if truth_of is None:
        raise ValueError("the oracle tracker needs the sim camera's ground truth")
    frames = max(1, round(config.dropout_duration_s * fps))
    settings = OracleSettings(
        noise_px=config.noise_px_std,
        size_noise_frac=0.0 if config.noise_px_std == 0.0 else 0.02,
        latency_ms=config.latency_s * 1000.0,
        dropout_prob=config.dropout_prob,
        dropout_frames=frames,
        min_visible_fraction=config.min_visible_fraction,
        score=config.score,
        seed=config.seed,
    )
    return OracleTracker(truth_of, settings)


def _sha256(path: Path) -> str | None:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else None


def weights_identity(config: AnyTrackerConfig) -> dict[str, Any]:
    """What the run used as a tracker: backend and its weights' files and hashes."""
    if isinstance(config, OracleTrackerConfig):
        return {"backend": "oracle"}
    if isinstance(config, NanoTrackTrackerConfig):
        return {
            "backend": "nanotrack",
            "weights": [str(config.backbone_onnx), str(config.head_onnx)],
            "sha256": [_sha256(Path(config.backbone_onnx)), _sha256(Path(config.head_onnx))],
        }

    from tracker.weights import RANDOM_WEIGHTS, resolve_weights

    path = resolve_weights(config.weights)
    if path is None:
        return {"backend": "siamapn", "weights": RANDOM_WEIGHTS, "sha256": None}
    return {"backend": "siamapn", "weights": str(path), "sha256": _sha256(path)}
