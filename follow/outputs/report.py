"""Outputs of a run: the annotated MP4, the trajectory plot and ``summary.json``."""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path

import cv2
import numpy as np

from follow.core.types import FollowState, VelocityCommand
from follow.outputs.metrics import TrajectorySample

__all__ = ["AnnotatedVideoWriter", "annotate_frame", "write_summary", "write_trajectory_plot"]

_log = logging.getLogger(__name__)

_STATE_COLOURS_BGR = {
    FollowState.IDLE: (200, 200, 200),
    FollowState.TRACKING: (255, 200, 0),
    FollowState.FOLLOWING: (0, 220, 0),
    FollowState.LOST: (0, 160, 255),
    FollowState.HOLD: (0, 0, 255),
}


def _drawable_box(
    box_xywh_px: tuple[float, float, float, float] | None, width_px: int, height_px: int
) -> tuple[int, int, int, int] | None:
    """The box in whole pixels, clipped to a band around the image; None when it has no
    finite, positive size (a failing tracker's box is not drawn, and never raises)."""
    if box_xywh_px is None or not all(math.isfinite(v) for v in box_xywh_px):
        return None
    x, y, bw, bh = box_xywh_px
    if bw <= 0 or bh <= 0:
        return None
    x0 = int(min(max(x, -width_px), 2 * width_px))
    y0 = int(min(max(y, -height_px), 2 * height_px))
    x1 = int(min(max(x + bw, -width_px), 2 * width_px))
    y1 = int(min(max(y + bh, -height_px), 2 * height_px))
    return (x0, y0, max(1, x1 - x0), max(1, y1 - y0))


def annotate_frame(
    image_bgr: np.ndarray,
    state: FollowState,
    box_xywh_px: tuple[float, float, float, float] | None,
    score: float | None,
    command: VelocityCommand | None,
    t_s: float,
) -> np.ndarray:
    """A copy of the frame with the box, the state and the command drawn on it."""
    img = image_bgr.copy()
    colour = _STATE_COLOURS_BGR[state]
    h, w = img.shape[:2]
    cv2.drawMarker(img, (w // 2, h // 2), (255, 255, 255), cv2.MARKER_CROSS, 16, 1)
    box = _drawable_box(box_xywh_px, w, h)
    if box is not None:
        x, y, bw, bh = box
        cv2.rectangle(img, (x, y), (x + bw, y + bh), colour, 2)
        if score is not None:
            cv2.putText(
                img,
                f"{score:.2f}",
                (x, max(12, y - 4)),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.45,
                colour,
                1,
                cv2.LINE_AA,
            )
    lines = [f"t={t_s:6.1f}s  {state.value}"]
    if command is not None:
        lines.append(
            f"fwd {command.forward_m_s:+.1f} rgt {command.right_m_s:+.1f} "
            f"dn {command.down_m_s:+.1f} m/s  yaw {command.yaw_rate_deg_s:+.0f} deg/s"
        )
    for i, line in enumerate(lines):
        org = (8, 18 + 18 * i)
        cv2.putText(img, line, org, cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(img, line, org, cv2.FONT_HERSHEY_SIMPLEX, 0.5, colour, 1, cv2.LINE_AA)
    return img


class AnnotatedVideoWriter:
    """An MP4 writer opened lazily on the first frame (size known then)."""

    def __init__(self, path: Path, fps: float) -> None:
        self.path = path
        self.fps = fps
        self._writer: cv2.VideoWriter | None = None
        self.frames = 0

    def write(self, image_bgr: np.ndarray) -> None:
        """Append one frame."""
        if self._writer is None:
            h, w = image_bgr.shape[:2]
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._writer = cv2.VideoWriter(
                str(self.path), cv2.VideoWriter.fourcc(*"mp4v"), self.fps, (w, h)
            )
            if not self._writer.isOpened():
                raise OSError(f"cannot open video writer for {self.path}")
        self._writer.write(image_bgr)
        self.frames += 1

    def close(self) -> None:
        """Finish the file."""
        if self._writer is not None:
            self._writer.release()
            self._writer = None


def write_summary(path: Path, summary: dict[str, object]) -> None:
    """Write ``summary.json`` (sorted keys, indented)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(summary, indent=2, sort_keys=True, default=str) + "\n")


def write_trajectory_plot(
    path: Path,
    samples: list[TrajectorySample],
    follow_distance_m: float,
    settle_at_s: float | None = None,
) -> None:
    """PNG: top-down drone and target paths; distance and centring error over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.8), constrained_layout=True)
    ax_map, ax_dist, ax_err = axes
    if samples:
        t = np.array([s.t_s for s in samples])
        d = np.array([s.drone_ne_m for s in samples])
        ax_map.plot(d[:, 1], d[:, 0], "-", color="tab:blue", label="drone")
        tgt = [(s.t_s, s.target_ne_m) for s in samples if s.target_ne_m is not None]
        if tgt:
            tg = np.array([p for _, p in tgt])
            ax_map.plot(tg[:, 1], tg[:, 0], "-", color="tab:red", label="target")
            ax_map.plot(tg[0, 1], tg[0, 0], "o", color="tab:red")
        ax_map.plot(d[0, 1], d[0, 0], "o", color="tab:blue")
        dist = [(s.t_s, s.distance_m) for s in samples if s.distance_m is not None]
        if dist:
            dt_, dv = zip(*dist, strict=True)
            ax_dist.plot(dt_, dv, color="tab:purple", label="true distance")
        est = [(s.t_s, s.estimated_range_m) for s in samples if s.estimated_range_m is not None]
        if est:
            et_, ev_ = zip(*est, strict=True)
            ax_dist.plot(et_, ev_, color="tab:orange", lw=0.8, label="estimated range")
        ax_dist.axhline(follow_distance_m, color="k", ls="--", lw=1, label="follow distance")
        if settle_at_s is not None:
            ax_dist.axvline(settle_at_s, color="tab:gray", ls="-.", lw=1, label="settled (±1 m)")
        err = [(s.t_s, s.centring_error_norm) for s in samples if s.centring_error_norm is not None]
        if err:
            et, ev = zip(*err, strict=True)
            ax_err.plot(et, ev, color="tab:green", label="centring error")
        ax_err.axhline(0.15, color="k", ls=":", lw=1, label="edge of central 30%")
        following = [s.state == FollowState.FOLLOWING for s in samples]
        for ax in (ax_dist, ax_err):
            ax.fill_between(
                t,
                0,
                1,
                where=following,
                transform=ax.get_xaxis_transform(),
                color="tab:green",
                alpha=0.07,
                label="following",
            )
    ax_map.set(title="Top-down paths", xlabel="east (m)", ylabel="north (m)", aspect="equal")
    ax_dist.set(title="Horizontal distance", xlabel="time (s)", ylabel="m")
    ax_err.set(title="Centring error (fraction of image)", xlabel="time (s)", ylabel="")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
