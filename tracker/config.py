"""Inference settings of the SiamAPN tracker, with the official values as defaults."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Literal

__all__ = ["Precision", "TrackerConfig"]

Precision = Literal["fp32", "bf16", "fp16", "auto"]
_PRECISIONS = ("fp32", "bf16", "fp16", "auto")


@dataclass(frozen=True)
class TrackerConfig:
    """Hyper-parameters of :class:`tracker.SiamAPNTracker` (spec section 6).

    Defaults are the values of the official ``experiments/config.yaml``.

    ``lost_score_threshold`` is compared with the frame's score, which is the official
    ``best_score``: the combined, un-penalised score ``(w1*p1 + w2*p2 + w3*q3) / 3`` of the
    chosen cell, where ``p1``, ``p2`` are foreground probabilities in [0, 1] and ``q3`` is
    the raw centre-ness logit (unbounded). The score is therefore not bounded to [0, 1]:
    with the default weights, ``p1 = p2 = 1`` and ``q3 = 0`` give 0.727. A result is
    ``lost`` when its score is strictly below the threshold. The official tracker has no
    such state; set the threshold to ``-inf`` to never report lost.

    ``lost_after_frames``: a result is reported ``lost`` only after this many consecutive
    frames scored below the threshold, so a single-frame dip (motion blur, a passing
    occluder) does not drop the target. The frames in between carry their low score, which
    consumers can ignore (the app's estimator does). 1 reports every low frame as lost.

    ``precision``: ``"fp32"`` is the exact path; ``"bf16"`` runs the network in bfloat16
    (fast on CPUs with AMX/AVX512-BF16 and on CUDA); ``"fp16"`` in half precision (CUDA);
    ``"auto"`` picks fp16 on CUDA, bf16 on a CPU that supports it, else fp32.

    ``packed_graph``: on a CPU, run the bf16 search branch as prepacked oneDNN convolutions
    with their ReLUs fused (:mod:`tracker.packed_graph`); False runs the plain module
    graph. fp32, CUDA and the mobile models always run the plain graph.

    The crop sizes, the stride, ``shape_scale_px`` (the divisor of the APN distances) and
    ``search_padding_cells`` describe the network; :meth:`for_model` takes them, and the
    tuned constants that came with the weights, from the model.
    """

    exemplar_size_px: int = 127
    instance_size_px: int = 287
    context_amount: float = 0.5
    stride_px: int = 8
    shape_scale_px: float = 143.0
    search_padding_cells: int = 0
    penalty_k: float = 0.08
    window_influence: float = 0.4364
    lr: float = 0.302
    score_weights: tuple[float, float, float] = (1.18, 1.0, 1.0)
    cls3_raw_logit: bool = True
    min_size_px: float = 10.0
    lost_score_threshold: float = 0.25
    lost_after_frames: int = 3
    precision: Precision = "fp32"
    packed_graph: bool = True

    def __post_init__(self) -> None:
        if self.exemplar_size_px < 1 or self.instance_size_px <= self.exemplar_size_px:
            raise ValueError("need 1 <= exemplar_size_px < instance_size_px")
        if (self.instance_size_px - self.exemplar_size_px) % self.stride_px:
            raise ValueError("instance_size_px - exemplar_size_px must be a multiple of stride_px")
        if not 0.0 <= self.window_influence <= 1.0:
            raise ValueError(f"window_influence must be in [0, 1], got {self.window_influence}")
        if self.search_padding_cells < 0:
            raise ValueError("search_padding_cells must be >= 0")
        if not math.isfinite(self.shape_scale_px) or self.shape_scale_px <= 0:
            raise ValueError(f"shape_scale_px must be finite and > 0, got {self.shape_scale_px}")
        if len(self.score_weights) != 3:
            raise ValueError("score_weights must hold three weights (cls1, cls2, cls3)")
        for name in ("context_amount", "penalty_k", "lr", "min_size_px"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"{name} must be finite and >= 0, got {value}")
        if math.isnan(self.lost_score_threshold):
            raise ValueError("lost_score_threshold must not be NaN")
        if self.lost_after_frames < 1:
            raise ValueError(f"lost_after_frames must be >= 1, got {self.lost_after_frames}")
        if self.precision not in _PRECISIONS:
            raise ValueError(f"precision must be one of {_PRECISIONS}, got {self.precision!r}")

    @property
    def score_size(self) -> int:
        """Side of the score map (21 at 127/287/8, 11 for the mobile models)."""
        steps = (self.instance_size_px - self.exemplar_size_px) // self.stride_px
        return steps + 1 + 2 * self.search_padding_cells

    @classmethod
    def for_model(cls, model: Any, **overrides: Any) -> TrackerConfig:
        """The config for ``model`` (a :class:`tracker.SiamAPN`, or anything with its
        ``config`` and ``inference_defaults``): the network's geometry, then the tuned
        constants stored with its weights, then ``overrides``."""
        arch = model.config
        values: dict[str, Any] = {
            "exemplar_size_px": arch.exemplar_size_px,
            "instance_size_px": arch.instance_size_px,
            "stride_px": arch.stride_px,
            "shape_scale_px": arch.shape_scale_px,
            "search_padding_cells": arch.search_padding,
        }
        known = {f.name for f in dataclasses.fields(cls)}
        for key, value in dict(getattr(model, "inference_defaults", {}) or {}).items():
            if key in known:
                values[key] = tuple(value) if key == "score_weights" else value
        values.update(overrides)
        return cls(**values)

    def check_geometry(self, model: Any) -> None:
        """Raise ``ValueError`` when this config's geometry is not ``model``'s network."""
        expected = TrackerConfig.for_model(model)
        names = (
            "exemplar_size_px", "stride_px", "shape_scale_px", "search_padding_cells",
        )  # fmt: skip
        wrong = [
            f"{n} {getattr(self, n)} (the network's: {getattr(expected, n)})"
            for n in names
            if getattr(self, n) != getattr(expected, n)
        ]
        if wrong:
            raise ValueError(
                "tracker config does not match the network: "
                + ", ".join(wrong)
                + " (build it with TrackerConfig.for_model)"
            )
