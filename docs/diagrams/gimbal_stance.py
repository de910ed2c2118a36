"""Draw docs/images/gimbal-stance-change.png from two recordings of stance_change_gimbal.

    python docs/diagrams/gimbal_stance.py WITH_GIMBAL_FLIGHT WITHOUT_GIMBAL_FLIGHT

Each argument is a recording folder (``runs/recordings/flight-*``) of the scenario flown by
``bench/follow_scenarios.py --only stance_change_gimbal``, one with ``gimbal.enabled`` and
one without. Top: where the target's box centre sits up and down in the frame (the
central 30 % shaded); middle: the gimbal's pitch and the target's line of sight; bottom:
the vehicle's height and the estimated range, against the seconds since engage.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

OUT = Path(__file__).resolve().parents[1] / "images" / "gimbal-stance-change.png"


def _series(folder: Path) -> dict[str, list[float]]:
    rows = [json.loads(line) for line in (folder / "results.jsonl").read_text().splitlines()]
    engaged = next(r["t_s"] for r in rows if r.get("state") == "FOLLOWING")
    out: dict[str, list[float]] = {k: [] for k in ("t", "y", "pitch", "t_los", "los",
                                                   "height", "t_range", "range")}  # fmt: skip
    for r in rows:
        t = r["t_s"] - engaged
        if t < 0.0 or r.get("state") != "FOLLOWING":
            continue
        tel: dict[str, Any] = r["telemetry"]
        track = r.get("track")
        size = r.get("camera_size_px") or [640, 480]
        if track:
            _x, y, _w, h = track["box_xywh"]
            out["t"].append(t)
            out["y"].append((y + h / 2.0 - size[1] / 2.0) / size[1])
            out["pitch"].append(tel.get("gimbal_pitch_deg") or float("nan"))
            out["height"].append(-tel["down_m"])
        est = r.get("estimate")
        if est:
            out["t_los"].append(t)
            out["los"].append(est.get("los_pitch_deg") or float("nan"))
            out["t_range"].append(t)
            out["range"].append(est["range_m"])
    return out


def main() -> None:
    """Draw the figure from the two recordings named on the command line."""
    with_gimbal, without = (_series(Path(p)) for p in sys.argv[1:3])
    fig, axes = plt.subplots(3, 1, figsize=(9, 8.5), sharex=True)
    ax = axes[0]
    ax.axhspan(-0.15, 0.15, color="#dcf2dc", label="central 30 %")
    ax.plot(without["t"], without["y"], color="#c0392b", lw=1.2, label="fixed camera (30 deg)")
    ax.plot(with_gimbal["t"], with_gimbal["y"], color="#1f6fb2", lw=1.2, label="gimbal pointed")
    ax.set_ylabel("target below centre\n(share of frame height)")
    ax.invert_yaxis()
    ax.legend(loc="lower left", fontsize=8)
    ax.set_title("stance_change_gimbal: 8 m behind, 6 m high, then 25 m behind, 25 m high")
    ax = axes[1]
    ax.plot(with_gimbal["t"], with_gimbal["pitch"], color="#1f6fb2", label="gimbal pitch")
    ax.plot(with_gimbal["t_los"], with_gimbal["los"], ".", ms=2, color="#555555",
            label="line of sight to the target")  # fmt: skip
    ax.axhline(-30.0, color="#c0392b", lw=1.0, ls="--", label="fixed camera")
    ax.set_ylabel("pitch (deg, up +)")
    ax.legend(loc="lower left", fontsize=8)
    ax = axes[2]
    ax.plot(with_gimbal["t"], with_gimbal["height"], color="#1f6fb2", label="height, gimbal")
    ax.plot(without["t"], without["height"], color="#c0392b", lw=1.0, ls="--",
            label="height, fixed")  # fmt: skip
    ax.plot(with_gimbal["t_range"], with_gimbal["range"], color="#27ae60", label="range, gimbal")
    ax.set_ylabel("m")
    ax.set_xlabel("seconds since engage")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(OUT, dpi=100)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
