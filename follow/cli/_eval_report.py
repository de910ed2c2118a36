"""Tables and plots of a ``follow eval`` run (CSV, Markdown, PNG like the paper's figures)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from tracker.eval.metrics import (
    NORM_PRECISION_THRESHOLDS,
    PRECISION_THRESHOLDS_PX,
    SUCCESS_THRESHOLDS,
    SequenceMetrics,
)
from tracker.eval.runner import SequenceRun

__all__ = ["overall_rows", "write_calibration", "write_plots", "write_tables"]

_SEQ_FIELDS = [
    "tracker",
    "sequence",
    "frames",
    "success_auc",
    "precision_20px",
    "norm_precision",
    "mean_iou",
    "fps",
]
_ALL_FIELDS = [
    "tracker",
    "sequences",
    "frames",
    "success_auc",
    "precision_20px",
    "norm_precision",
    "mean_iou",
    "fps",
]


def overall_rows(
    runs: dict[str, list[SequenceRun]], overall: dict[str, SequenceMetrics]
) -> list[dict[str, object]]:
    """One summary row per tracker, best success AUC first."""
    rows: list[dict[str, object]] = []
    for name, seq_runs in runs.items():
        m = overall[name]
        secs = sum(r.update_seconds for r in seq_runs)
        ups = sum(r.updates for r in seq_runs)
        rows.append(
            {
                "tracker": name,
                "sequences": len(seq_runs),
                "frames": m.frames,
                "success_auc": round(m.success_auc, 4),
                "precision_20px": round(m.precision_20px, 4),
                "norm_precision": round(m.norm_precision, 4),
                "mean_iou": round(m.mean_iou, 4),
                "fps": round(ups / secs, 2) if secs > 0 else float("nan"),
            }
        )
    return sorted(rows, key=lambda r: -float(r["success_auc"]))  # type: ignore[arg-type]


def _markdown(rows: list[dict[str, object]], fields: list[str]) -> str:
    head = "| " + " | ".join(fields) + " |\n| " + " | ".join("---" for _ in fields) + " |\n"
    return head + "".join("| " + " | ".join(str(r[f]) for f in fields) + " |\n" for r in rows)


def write_tables(
    out: Path, runs: dict[str, list[SequenceRun]], overall: dict[str, SequenceMetrics]
) -> list[dict[str, object]]:
    """``per_sequence.csv``, ``overall.csv``, ``results.md`` and per-frame boxes."""
    seq_rows: list[dict[str, object]] = []
    for name, seq_runs in runs.items():
        box_dir = out / "boxes" / name
        box_dir.mkdir(parents=True, exist_ok=True)
        for r in seq_runs:
            np.savetxt(box_dir / f"{r.sequence}.txt", r.boxes_xywh_px, fmt="%.2f", delimiter=",")
            m = r.metrics
            seq_rows.append(
                {
                    "tracker": name,
                    "sequence": r.sequence,
                    "frames": m.frames,
                    "success_auc": round(m.success_auc, 4),
                    "precision_20px": round(m.precision_20px, 4),
                    "norm_precision": round(m.norm_precision, 4),
                    "mean_iou": round(m.mean_iou, 4),
                    "fps": round(r.fps, 2),
                }
            )
    rows = overall_rows(runs, overall)
    for path, fields, data in (
        (out / "per_sequence.csv", _SEQ_FIELDS, seq_rows),
        (out / "overall.csv", _ALL_FIELDS, rows),
    ):
        with path.open("w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=fields)
            writer.writeheader()
            writer.writerows(data)
    (out / "results.md").write_text(
        "## Overall (one-pass evaluation)\n\n"
        + _markdown(rows, _ALL_FIELDS)
        + "\n## Per sequence\n\n"
        + _markdown(seq_rows, _SEQ_FIELDS)
    )
    return rows


def write_calibration(out: Path, runs: dict[str, list[SequenceRun]]) -> dict[str, object]:
    """``scores.csv`` (score and IoU per frame, NaN IoU: target absent) and
    ``calibration.csv`` (score quantiles on and off target, the best lost threshold) for
    every tracker; frame 0, the initialisation, is left out."""
    from tracker.eval.calibration import calibrate_lost_score

    with (out / "scores.csv").open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["tracker", "sequence", "frame", "score", "iou"])
        for name, seq_runs in runs.items():
            for r in seq_runs:
                for i in range(1, len(r.scores)):
                    writer.writerow([name, r.sequence, i, f"{r.scores[i]:.5f}", f"{r.ious[i]:.4f}"])
    result: dict[str, object] = {}
    for name, seq_runs in runs.items():
        scores = np.concatenate([r.scores[1:] for r in seq_runs])
        ious = np.concatenate([r.ious[1:] for r in seq_runs])
        result[name] = calibrate_lost_score(scores, ious)
    fields = [
        "on_target_frames",
        "off_target_frames",
        "on_p05",
        "on_p50",
        "off_p50",
        "off_p95",
        "threshold",
        "balanced_accuracy",
    ]
    with (out / "calibration.csv").open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["tracker", *fields])
        for name, cal in result.items():
            values = [getattr(cal, f) for f in fields]
            writer.writerow(
                [name, *(v if isinstance(v, int) else round(float(v), 4) for v in values)]
            )
    return result


def write_plots(out: Path, overall: dict[str, SequenceMetrics], title: str) -> list[Path]:
    """``success.png``, ``precision.png`` and ``norm_precision.png``; legends carry the score."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    specs = [
        (
            "success.png",
            "Success plots of OPE",
            "Overlap threshold",
            "Success rate",
            SUCCESS_THRESHOLDS,
            "success_curve",
            "success_auc",
        ),
        (
            "precision.png",
            "Precision plots of OPE",
            "Location error threshold (px)",
            "Precision",
            PRECISION_THRESHOLDS_PX,
            "precision_curve",
            "precision_20px",
        ),
        (
            "norm_precision.png",
            "Normalized precision plots of OPE",
            "Normalized location error threshold",
            "Normalized precision",
            NORM_PRECISION_THRESHOLDS,
            "norm_precision_curve",
            "norm_precision",
        ),
    ]
    paths = []
    for file_name, heading, xlabel, ylabel, xs, curve, score in specs:
        fig, ax = plt.subplots(figsize=(5.0, 4.0), dpi=120)
        order = sorted(overall, key=lambda n: -getattr(overall[n], score))
        for name in order:
            m = overall[name]
            ax.plot(xs, getattr(m, curve), linewidth=2, label=f"{name} [{getattr(m, score):.3f}]")
        ax.set_title(f"{heading} on {title}")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_xlim(float(xs[0]), float(xs[-1]))
        ax.set_ylim(0.0, 1.0)
        ax.grid(True, linestyle=":")
        ax.legend(loc="lower left" if curve == "success_curve" else "lower right", fontsize=8)
        fig.tight_layout()
        path = out / file_name
        fig.savefig(path)
        plt.close(fig)
        paths.append(path)
    return paths
