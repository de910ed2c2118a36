"""The target estimator section: range priors, smoothing and plausibility gates."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from follow.config._base import Section

__all__ = ["EstimatorConfig"]


class EstimatorConfig(Section):
    """How a tracked box becomes a target estimate (see docs/control.md)."""

    min_score: float = Field(
        default=0.0,
        ge=0.0,
        le=1.0,
        description="Results scoring below this are ignored, on top of the tracker's own "
        "lost_score (a frame below that never steers): 0 leaves it to the tracker's "
        "calibration.",
    )
    ground_down_m: float = Field(
        default=0.0, ge=-500.0, le=500.0, description="Flat ground plane, NED down of home (m)."
    )
    range_cue: Literal["centre", "feet"] = Field(
        default="centre",
        description="Which point of the box gives the flat-ground range: 'centre' casts the "
        "box centre's ray onto the plane at the height the centre sat above the ground on "
        "the target's first box (its feet's range then); 'feet' casts the box bottom onto "
        "the ground. A tracker's box size is less certain than its centre.",
    )
    target_height_m: float = Field(
        default=1.7, gt=0.05, le=20.0, description="Prior target height for the box-size range (m)."
    )
    target_width_m: float = Field(
        default=0.5, gt=0.05, le=20.0, description="Prior target width for the box-size range (m)."
    )
    target_depth_m: float | None = Field(
        default=None,
        gt=0.05,
        le=50.0,
        description="The target's extent along the line of sight (its length when followed "
        "from behind: a car about 4.4 m): the feet are its near edge, its centre half of it "
        "further (m); null: target_width_m.",
    )
    min_ray_depression_deg: float = Field(
        default=4.0,
        ge=0.5,
        le=45.0,
        description="Foot rays closer than this to the horizon are ill-conditioned: the "
        "box-size fallback is used (deg).",
    )
    max_ground_range_m: float = Field(
        default=150.0,
        gt=1.0,
        le=2000.0,
        description="Ground ranges beyond this use the box fallback (m).",
    )
    border_margin_px: float = Field(
        default=2.0,
        ge=0.0,
        le=100.0,
        description="A box bottom within this of the image edge is cut off: feet not seen, "
        "the box fallback (from the width) is used (px).",
    )
    alpha: float = Field(
        default=0.5,
        gt=0.0,
        le=1.0,
        description="Alpha-beta filter position gain (1: no smoothing).",
    )
    beta: float = Field(default=0.1, ge=0.0, le=1.0, description="Alpha-beta filter velocity gain.")
    angle_alpha: float = Field(
        default=0.8, gt=0.0, le=1.0, description="Low-pass gain on bearing/elevation (1: raw)."
    )
    max_target_speed_m_s: float = Field(
        default=12.0,
        gt=0.0,
        le=60.0,
        description="Target speed estimates are clamped to this (m/s).",
    )
    max_box_jump_frac: float = Field(
        default=1.0,
        gt=0.0,
        le=20.0,
        description="Reject a box whose centre moved more than 0.1 image diagonal plus this "
        "fraction of the diagonal per second since the last accepted box (1/s).",
    )
    max_box_scale_ratio: float = Field(
        default=1.6,
        gt=1.0,
        le=10.0,
        description="Reject a box whose area changed by more than this "
        "ratio between accepted frames.",
    )
    max_range_jump_m: float = Field(
        default=3.0,
        gt=0.0,
        le=100.0,
        description="Reject a range further than this from the prediction, plus the motion "
        "allowed by max_target_speed_m_s (m).",
    )
    gate_reset_frames: int = Field(
        default=8,
        ge=1,
        le=1000,
        description="After this many consecutive gated frames, accept the new box and "
        "restart the filter.",
    )
    stale_after_s: float = Field(
        default=0.5,
        gt=0.0,
        le=10.0,
        description="Restart the filter after a gap longer than this (s).",
    )
