"""SiamAPN update time: torch (fp32 and the fast mode) against ONNX Runtime (fp32), side by
side in one run, on the frames of one real sequence. One JSON line.

    python bench/onnx_speed.py [--onnx-dir DIR] [--sequence uavdt_S1301] [--frames 60]

Without --onnx-dir the shipped checkpoint is exported to a temporary folder first.
Rounds alternate between the runtimes so that machine load hits them alike.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

import cv2  # noqa: E402
import torch  # noqa: E402

import tracker  # noqa: E402
from tracker.onnx_runtime import OnnxInferenceModel, export_onnx  # noqa: E402
from tracker.train.datasets import read_otb_sequence  # noqa: E402
from tracker.weights import load_weights  # noqa: E402


def main() -> None:
    """Time the runtimes and print one JSON line."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--onnx-dir", type=Path, default=None)
    p.add_argument("--sequence", default="uavdt_S1301")
    p.add_argument("--frames", type=int, default=60)
    p.add_argument("--threads", type=int, default=2)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    seq = read_otb_sequence(REPO_ROOT.parent / "shared" / "data" / "sot" / args.sequence)
    frames = [cv2.imread(str(f)) for f in seq.frame_paths[: args.frames]]
    box = seq.boxes_xywh_px[0]
    with tempfile.TemporaryDirectory() as tmp:
        onnx_dir = args.onnx_dir or Path(tmp)
        if args.onnx_dir is None:
            export_onnx(load_weights(None), onnx_dir)
        model = load_weights(None)
        trackers = {
            "torch_fp32": tracker.SiamAPNTracker(model, tracker.TrackerConfig(precision="fp32")),
            "torch_auto": tracker.SiamAPNTracker(model, tracker.TrackerConfig(precision="auto")),
            "onnxruntime_fp32": tracker.SiamAPNTracker(
                None, tracker.TrackerConfig(), inference=OnnxInferenceModel(onnx_dir, args.threads)
            ),
        }
        times: dict[str, list[float]] = {k: [] for k in trackers}
        for t in trackers.values():
            t.init(frames[0], box)
        for frame in frames[1:]:
            for name, t in trackers.items():
                t0 = time.perf_counter()
                t.update(frame)
                times[name].append((time.perf_counter() - t0) * 1000.0)
    out = {name: round(statistics.median(v), 1) for name, v in times.items()}
    ratio = out["torch_fp32"] / out["onnxruntime_fp32"]
    print(json.dumps({"bench": "onnx_speed", "update_ms_p50": out, "threads": args.threads,
                      "torch_fp32_over_onnxruntime": round(ratio, 2),
                      "precision_auto": trackers["torch_auto"].precision}))  # fmt: skip


if __name__ == "__main__":
    main()
