"""The replay's PNG plots (matplotlib, Agg): commands, score, error signals, top-down map."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from follow.replay.compare import AXES
from follow.replay.rows import ReplayRow

__all__ = ["PLOT_FILES", "write_flight_plots", "write_sequence_plots"]

PLOT_FILES = ("commands.png", "score.png", "errors.png", "map.png")


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _nan(value: float | None) -> float:
    return math.nan if value is None else float(value)


def write_flight_plots(
    out_dir: Path,
    rows: Sequence[ReplayRow],
    follow_distance_m: float,
    reference_label: str = "recorded",
    reference_commands: dict[str, np.ndarray] | None = None,
) -> list[Path]:
    """Write the four flight plots; the paths written.

    ``reference_commands`` (``t_rel_s`` and one array per axis) replaces the recorded
    commands as the reference, e.g. setpoints found in a tlog.
    """
    plt = _pyplot()
    t = np.array([r.t_rel_s for r in rows])
    paths = [out_dir / name for name in PLOT_FILES]
    out_dir.mkdir(parents=True, exist_ok=True)

    fig, axes = plt.subplots(4, 1, figsize=(11, 9), sharex=True, constrained_layout=True)
    for ax, axis in zip(axes, AXES, strict=True):
        ax.plot(t, [getattr(r.replayed.safe_command, axis) for r in rows], label="replayed")
        if reference_commands is not None:
            ax.plot(reference_commands["t_rel_s"], reference_commands[axis], "o", ms=3,
                    label=reference_label)  # fmt: skip
        elif any(r.recorded for r in rows):
            rec = [getattr(r.recorded.safe_command, axis) if r.recorded else math.nan for r in rows]
            ax.plot(t, rec, "--", label=reference_label)
        ax.set_ylabel(axis)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[0].set_title("Safe command per axis: replayed vs " + reference_label)
    axes[-1].set_xlabel("time (s)")
    fig.savefig(paths[0], dpi=80)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(11, 3.5), constrained_layout=True)
    ax.plot(t, [_nan(r.replayed.track.score if r.replayed.track else None) for r in rows], ".",
            ms=3, label="replayed score")  # fmt: skip
    if any(r.recorded for r in rows):
        ax.plot(t, [_nan(r.recorded.score if r.recorded else None) for r in rows], "x", ms=3,
                label="recorded score")  # fmt: skip
    ax.set(title="Tracker score", xlabel="time (s)", ylim=(-0.05, 1.05))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(paths[1], dpi=80)
    plt.close(fig)

    fig, (ax_b, ax_r) = plt.subplots(2, 1, figsize=(11, 6), sharex=True, constrained_layout=True)
    est = [r.replayed.live_estimate for r in rows]
    ax_b.plot(t, [_nan(e.bearing_body_deg if e else None) for e in est], label="replayed")
    ax_r.plot(t, [_nan(e.range_m - follow_distance_m if e else None) for e in est],
              label="replayed")  # fmt: skip
    rec_est = [r.recorded.estimate if r.recorded else None for r in rows]
    if any(rec_est):
        ax_b.plot(t, [_nan(e.bearing_body_deg if e else None) for e in rec_est], "--",
                  label=reference_label)  # fmt: skip
        ax_r.plot(t, [_nan(e.range_m - follow_distance_m if e else None) for e in rec_est], "--",
                  label=reference_label)  # fmt: skip
    ax_b.set(title="Bearing error (deg, from the heading)", ylabel="deg")
    ax_r.set(title=f"Range error (m, range - {follow_distance_m:g})", xlabel="time (s)", ylabel="m")
    for ax in (ax_b, ax_r):
        ax.axhline(0.0, color="k", lw=0.8)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.savefig(paths[2], dpi=80)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 7), constrained_layout=True)
    ax.plot([r.telemetry.east_m for r in rows], [r.telemetry.north_m for r in rows], "-",
            color="tab:blue", label="vehicle (telemetry)")  # fmt: skip
    tgt = [(e.target_east_m, e.target_north_m) for e in est if e is not None]
    if tgt:
        arr = np.array(tgt, dtype=float)
        ax.plot(arr[:, 0], arr[:, 1], ".", ms=2, color="tab:red", label="target (replayed)")
    rec_tgt = [(e.target_east_m, e.target_north_m) for e in rec_est if e is not None]
    if rec_tgt:
        arr = np.array(rec_tgt, dtype=float)
        ax.plot(arr[:, 0], arr[:, 1], ".", ms=1, color="tab:orange", label="target (recorded)")
    ax.set(title="Top-down map (NED from home)", xlabel="east (m)", ylabel="north (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(paths[3], dpi=80)
    plt.close(fig)
    return paths


def write_sequence_plots(
    out_dir: Path, metrics: Any, scores: np.ndarray, tracker_name: str
) -> list[Path]:
    """Tracker-only replay: success and precision curves, score and IoU per frame."""
    from tracker.eval.metrics import PRECISION_THRESHOLDS_PX, SUCCESS_THRESHOLDS

    plt = _pyplot()
    out_dir.mkdir(parents=True, exist_ok=True)
    curves, per_frame = out_dir / "curves.png", out_dir / "score.png"
    fig, (ax_s, ax_p) = plt.subplots(1, 2, figsize=(11, 4.5), constrained_layout=True)
    ax_s.plot(SUCCESS_THRESHOLDS, metrics.success_curve, label=f"AUC {metrics.success_auc:.3f}")
    ax_s.set(title=f"Success ({tracker_name})", xlabel="IoU threshold", ylabel="fraction")
    ax_p.plot(PRECISION_THRESHOLDS_PX, metrics.precision_curve,
              label=f"P@20 {metrics.precision_20px:.3f}")  # fmt: skip
    ax_p.set(title="Precision", xlabel="centre error threshold (px)", ylabel="fraction")
    for ax in (ax_s, ax_p):
        ax.grid(alpha=0.3)
        ax.legend()
    fig.savefig(curves, dpi=80)
    plt.close(fig)
    fig, (ax_sc, ax_iou) = plt.subplots(2, 1, figsize=(11, 5.5), sharex=True,
                                        constrained_layout=True)  # fmt: skip
    ax_sc.plot(np.arange(len(scores)), scores, ".", ms=3)
    ax_sc.set(title="Tracker score per frame", ylabel="score")
    ax_iou.plot(np.arange(len(metrics.ious)), metrics.ious, ".", ms=3, color="tab:green")
    ax_iou.set(title="IoU with the ground truth (annotated frames)", xlabel="frame", ylabel="IoU")
    for ax in (ax_sc, ax_iou):
        ax.grid(alpha=0.3)
    fig.savefig(per_frame, dpi=80)
    plt.close(fig)
    return [curves, per_frame]
