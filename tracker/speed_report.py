"""The tracker speed benchmark: measurement and one result dict per device.

Driven by ``bench/tracker_speed.py`` and ``follow bench tracker`` (options in
``follow/cli/bench.py``).
"""

from __future__ import annotations

import argparse
import os
import statistics
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch

from tracker.agreement import stepwise_iou
from tracker.config import TrackerConfig
from tracker.inference import resolve_precision
from tracker.models import SiamAPN
from tracker.siamapn_tracker import SiamAPNTracker
from tracker.speed import (
    ModeTiming,
    OfficialProcedureTracker,
    count_macs,
    fixed_state_step,
    matmul_step,
    time_modes,
)
from tracker.weights import load_weights

__all__ = ["run"]

_DTYPE_NAMES = {"fp32": torch.float32, "bf16": torch.bfloat16, "fp16": torch.float16}


def _summary(
    name: str, threads: int, dtype: str, device: str, lat: list[float], gmac: float, peak: float
) -> dict[str, Any]:
    ms = sorted(1000.0 * t for t in lat)
    p50 = statistics.median(ms)
    p95 = ms[min(len(ms) - 1, round(0.95 * (len(ms) - 1)))]
    achieved = 2.0 * gmac / (p50 / 1000.0)
    return {
        "mode": name,
        "threads": threads,
        "dtype": dtype,
        "device": device,
        "p50_ms": round(p50, 2),
        "p95_ms": round(p95, 2),
        "fps": round(1000.0 / p50, 2),
        "achieved_gflop_s": round(achieved, 1),
        "peak_gflop_s": round(peak, 1),
        "ratio_of_peak": round(achieved / peak, 3),
    }


def _synthetic_frame() -> np.ndarray:
    rng = np.random.default_rng(0)
    coarse = rng.integers(0, 256, (30, 40, 3), dtype=np.uint8)
    return cv2.resize(coarse, (640, 480), interpolation=cv2.INTER_LINEAR)


def _read_image(path: Path) -> np.ndarray:
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise SystemExit(f"{path}: cannot decode image")
    return np.asarray(image)


def _agreement(model: SiamAPN, data: Path, fast: str) -> dict[str, Any]:
    per_sequence: dict[str, float] = {}
    all_ious: list[float] = []
    for folder in sorted((data / "sot").iterdir()):
        files = sorted((folder / "img").glob("*.jpg"))
        lines = (folder / "groundtruth.txt").read_text().split()
        box = tuple(float(v) for v in lines[0].split(","))
        frames = [_read_image(f) for f in files]
        ious = stepwise_iou(
            SiamAPNTracker(model, TrackerConfig(precision="fp32")),
            SiamAPNTracker(model, TrackerConfig(precision=fast)),  # type: ignore[arg-type]
            frames,
            box,
        )
        per_sequence[folder.name] = round(float(np.mean(ious)), 4)
        all_ious += ious
    return {
        "mean_iou": round(float(np.mean(all_ious)), 4),
        "frames": len(all_ious),
        "min_iou": round(float(np.min(all_ious)), 4),
        "per_sequence": per_sequence,
    }


def _device_line(
    model: SiamAPN, device: torch.device, args: argparse.Namespace, macs: dict[str, float]
) -> dict[str, Any]:
    frame = _synthetic_frame()
    box = (290.0, 210.0, 60.0, 60.0)
    fast = resolve_precision(args.fast, device)
    if device.type == "cpu" and fast == "fp16":
        fast = "bf16"
    threads = args.threads if device.type == "cpu" else torch.get_num_threads()
    modes: list[tuple[ModeTiming, str, float]] = []
    if device.type == "cpu" and not args.no_official:
        official = OfficialProcedureTracker(model)
        official.init(frame, box)
        start = (official.centre, official.size)

        def official_step() -> Any:
            official.centre, official.size = start
            return official.update(frame)

        for n in sorted({1, threads}):
            modes.append(
                (
                    ModeTiming(f"official_fp32_{n}t", n, official_step, []),
                    "fp32",
                    macs["per_frame_official"],
                )
            )
    ours = [("ours_fp32", TrackerConfig(precision="fp32"))]
    if fast == "bf16" and device.type == "cpu":  # the plain graph beside the packed one
        ours.append(("ours_bf16_plain", TrackerConfig(precision="bf16", packed_graph=False)))
    if fast != "fp32":
        ours.append((f"ours_{fast}", TrackerConfig(precision=fast)))  # type: ignore[arg-type]
    for name, settings in ours:
        tracker = SiamAPNTracker(model, settings, device=device)
        tracker.init(frame, box)
        modes.append(
            (
                ModeTiming(name, threads, fixed_state_step(tracker, frame), []),
                settings.precision,
                macs["per_frame"],
            )
        )
    # Peak matmul per (dtype, threads), timed in the same rounds so it sees the same load.
    peak_modes: dict[tuple[str, int], tuple[ModeTiming, float]] = {}
    for mode, dtype, _ in modes:
        if (dtype, mode.threads) not in peak_modes:
            step, flops = matmul_step(_DTYPE_NAMES[dtype], device)
            timing = ModeTiming(f"matmul_{dtype}_{mode.threads}t", mode.threads, step, [])
            peak_modes[dtype, mode.threads] = (timing, flops)
    timed = [m for m, _, _ in modes] + [t for t, _ in peak_modes.values()]
    time_modes(timed, args.rounds, args.warmup, burst=args.burst)
    torch.set_num_threads(threads)
    peaks = {
        key: flops / statistics.median(t.latencies_s) / 1e9
        for key, (t, flops) in peak_modes.items()
    }
    summaries = [
        _summary(m.name, m.threads, d, device.type, m.latencies_s, g, peaks[d, m.threads])
        for m, d, g in modes
    ]
    head = summaries[-1]
    line: dict[str, Any] = {
        **head,
        "gmac_per_frame": round(macs["per_frame"], 3),
        "gmac_per_frame_official": round(macs["per_frame_official"], 3),
        "params": sum(p.numel() for p in model.parameters()),
        "search_px": 287,
        "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY", "default"),
        "gomp_spincount": os.environ.get("GOMP_SPINCOUNT", "default"),
        "burst": args.burst,
    }
    by_name = {s["mode"]: s for s in summaries}
    official_2t = by_name.get(f"official_fp32_{threads}t")
    if official_2t is not None:
        line["speedup_vs_official"] = round(head["fps"] / official_2t["fps"], 2)
        line["fp32_speedup_vs_official"] = round(
            by_name["ours_fp32"]["fps"] / official_2t["fps"], 2
        )
    line["modes"] = summaries
    return line


def run(args: argparse.Namespace) -> list[dict[str, Any]]:
    """Run the benchmark; one result dict per device (CPU first, CUDA when available)."""
    model = load_weights(args.weights)
    macs = count_macs(model)
    torch.set_num_threads(args.threads)
    lines = [_device_line(model, torch.device("cpu"), args, macs)]
    if args.agreement:
        if args.data is None or not (args.data / "sot").is_dir():
            raise SystemExit(f"--agreement needs a data folder with sot/, got {args.data}")
        torch.set_num_threads(args.threads)
        lines[0]["agreement_vs_fp32"] = _agreement(model, args.data, lines[0]["dtype"])
    if torch.cuda.is_available() and not args.no_cuda:
        lines.append(_device_line(model, torch.device("cuda"), args, macs))
    return lines
