"""The tracker speed benchmark: measurement and one result dict per device.

Driven by ``bench/tracker_speed.py`` and ``follow bench tracker`` (options in
``follow/cli/bench.py``). One run times, round-robin so that all see the same load:

- the official SiamAPN procedure (AlexNet, fp32, autograd on, template convs recomputed
  each frame) at 1 thread and at ``--threads``; its speed does not depend on the weights,
  so untrained weights stand in unless ``--weights`` is an AlexNet file;
- the tracker under test (the shipped default unless ``--weights``): torch fp32, ONNX
  Runtime fp32 on graphs exported for the run, and the reduced-precision modes that run
  natively on the device (bf16 on a CPU with AVX512-BF16 or AMX, fp16 on CUDA);
- OpenCV's NanoTrack v2 (``cv2.TrackerNano``) from ``--nanotrack-dir``.

The line names the CPU's features (AVX2, AVX-512, AMX, native bf16), the fastest faithful
mode of the tracker under test (fp32, ONNX Runtime, or a reduced precision whose
agreement with fp32 was measured in the same run with ``--agreement``), and its ratios to
the official procedure and to NanoTrack v2.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch

from tracker.agreement import stepwise_iou
from tracker.config import TrackerConfig
from tracker.inference import cpu_supports_bf16, resolve_precision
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
from tracker.weights import load_weights, resolve_weights

__all__ = ["cpu_features", "run"]

_DTYPE_NAMES = {"fp32": torch.float32, "bf16": torch.bfloat16, "fp16": torch.float16}
_FRAME_BOX = (290.0, 210.0, 60.0, 60.0)
_FAITHFUL_IOU = 0.95  # a reduced-precision mode is faithful at this mean IoU on every clip


def cpu_features() -> dict[str, Any]:
    """The CPU's vector and matrix features from ``/proc/cpuinfo``, and oneDNN's bf16."""
    flags: set[str] = set()
    model = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "flags" and not flags:
                flags = set(value.split())
            elif key.strip() == "model name" and not model:
                model = value.strip()
    except OSError:
        pass
    return {
        "model": model or "unknown",
        "cores": os.cpu_count(),
        "avx2": "avx2" in flags,
        "avx512": "avx512f" in flags,
        "amx": "amx_tile" in flags,
        "avx512_bf16": "avx512_bf16" in flags,
        "native_bf16": cpu_supports_bf16(),
    }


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
        "ratio_of_peak": round(achieved / peak, 4),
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


def _official_model(model: SiamAPN) -> SiamAPN:
    """An AlexNet SiamAPN for the official procedure's timing (weights do not matter)."""
    if not model.config.mobile:
        return model
    from tracker.untrained import untrained_with_valid_anchors

    return untrained_with_valid_anchors(seed=0)


def _onnx_runtime(model: SiamAPN, threads: int, folder: Path) -> Any:
    """The ONNX Runtime network of ``model`` (graphs exported into ``folder``), or a reason."""
    try:
        from tracker.onnx_runtime import OnnxInferenceModel, export_onnx

        export_onnx(model, folder)
        return OnnxInferenceModel(folder, threads)
    except Exception as exc:  # an optional extra: report why it is missing, time the rest
        return f"ONNX Runtime mode skipped: {exc}"


def _nanotrack_step(nanotrack_dir: Path | None, frame: np.ndarray, threads: int) -> Any:
    """An update step of OpenCV's NanoTrack v2 on ``frame``, or the reason it is missing."""
    if nanotrack_dir is None:
        return "NanoTrack v2 skipped: no --nanotrack-dir"
    from tracker.errors import TrackerError
    from tracker.eval.nanotrack import NanoTrackTracker, nanotrack_paths

    try:
        backbone, head = nanotrack_paths(nanotrack_dir)
        nano = NanoTrackTracker(backbone, head)
    except TrackerError as exc:
        return f"NanoTrack v2 skipped: {exc}"
    nano.init(frame, _FRAME_BOX)

    def step() -> Any:
        cv2.setNumThreads(threads)
        return nano.update(frame)

    return step


def _official_modes(
    model: SiamAPN, frame: np.ndarray, threads: int
) -> list[tuple[ModeTiming, str, float]]:
    official_net = _official_model(model)
    gmac = count_macs(official_net)["per_frame_official"]
    official = OfficialProcedureTracker(official_net)
    official.init(frame, _FRAME_BOX)
    start = (official.centre, official.size)

    def official_step() -> Any:
        official.centre, official.size = start
        return official.update(frame)

    return [
        (ModeTiming(f"official_fp32_{n}t", n, official_step, []), "fp32", gmac)
        for n in sorted({1, threads})
    ]


def _our_modes(
    model: SiamAPN,
    device: torch.device,
    frame: np.ndarray,
    threads: int,
    fast: str,
    onnx_dir: Path | None,
    notes: list[str],
) -> list[tuple[ModeTiming, str, float]]:
    gmac = count_macs(model, instance_px=model.config.instance_size_px)["per_frame"]
    configs = [("ours_fp32", TrackerConfig.for_model(model, precision="fp32"))]
    native = device.type == "cuda" or cpu_supports_bf16()
    if fast != "fp32" and native:
        if fast == "bf16" and device.type == "cpu" and not model.config.mobile:
            plain = TrackerConfig.for_model(model, precision="bf16", packed_graph=False)
            configs.append(("ours_bf16_plain", plain))  # beside the packed graph
        configs.append((f"ours_{fast}", TrackerConfig.for_model(model, precision=fast)))
    elif fast != "fp32":
        notes.append(f"ours_{fast} not timed: no native {fast} on this {device.type}")
    modes: list[tuple[ModeTiming, str, float]] = []
    for name, settings in configs:
        tracker = SiamAPNTracker(model, settings, device=device)
        tracker.init(frame, _FRAME_BOX)
        step = fixed_state_step(tracker, frame)
        modes.append((ModeTiming(name, threads, step, []), settings.precision, gmac))
    if onnx_dir is not None:
        runtime = _onnx_runtime(model, threads, onnx_dir)
        if isinstance(runtime, str):
            notes.append(runtime)
        else:
            tracker = SiamAPNTracker(None, inference=runtime)
            tracker.init(frame, _FRAME_BOX)
            step = fixed_state_step(tracker, frame)
            modes.append((ModeTiming("ours_onnxruntime", threads, step, []), "fp32", gmac))
    return modes


def _ratios(line: dict[str, Any], by_name: dict[str, dict[str, Any]], threads: int) -> None:
    """The fastest faithful mode and its ratios to the official procedure and NanoTrack."""
    faithful = {"ours_fp32", "ours_onnxruntime"}
    agreement = line.get("agreement_vs_fp32", {})
    for name, result in agreement.items():
        if result.get("faithful"):
            faithful.add(name)
        else:  # measured, and not faithful: ONNX Runtime too
            faithful.discard(name)
    candidates = [by_name[n] for n in faithful if n in by_name]
    if not candidates:
        return
    best = max(candidates, key=lambda m: m["fps"])
    line["fastest_faithful"] = {"mode": best["mode"], "fps": best["fps"]}
    official = by_name.get(f"official_fp32_{threads}t")
    if official is not None:
        line["speedup_vs_official"] = round(best["fps"] / official["fps"], 2)
        line["fp32_speedup_vs_official"] = round(by_name["ours_fp32"]["fps"] / official["fps"], 2)
    nano = by_name.get("nanotrack_v2_opencv")
    if nano is not None:
        line["ratio_vs_nanotrack_v2"] = round(best["fps"] / nano["fps"], 3)


def _device_line(
    model: SiamAPN, device: torch.device, args: argparse.Namespace, onnx_dir: Path | None
) -> dict[str, Any]:
    frame = _synthetic_frame()
    fast = resolve_precision(args.fast, device)
    if device.type == "cpu" and fast == "fp16":
        fast = "bf16"
    threads = args.threads if device.type == "cpu" else torch.get_num_threads()
    notes: list[str] = []
    modes: list[tuple[ModeTiming, str, float]] = []
    if device.type == "cpu" and not args.no_official:
        modes += _official_modes(model, frame, threads)
    modes += _our_modes(model, device, frame, threads, fast, onnx_dir, notes)
    if device.type == "cpu":
        nano = _nanotrack_step(args.nanotrack_dir, frame, threads)
        if isinstance(nano, str):
            notes.append(nano)
        else:
            modes.append((ModeTiming("nanotrack_v2_opencv", threads, nano, []), "fp32", 0.0))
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
    ours = [s for s in summaries if s["mode"].startswith("ours_")]
    macs = count_macs(model, instance_px=model.config.instance_size_px)
    line: dict[str, Any] = {
        **ours[-1],
        "backbone": model.config.backbone,
        "gmac_per_frame": round(macs["per_frame"], 4),
        "gmac_template": round(macs["template"], 4),
        "params": sum(p.numel() for p in model.parameters()),
        "search_px": model.config.instance_size_px,
        "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY", "default"),
        "gomp_spincount": os.environ.get("GOMP_SPINCOUNT", "default"),
        "burst": args.burst,
        "modes": summaries,
    }
    if device.type == "cpu":
        line["cpu"] = cpu_features()
    if notes:
        line["notes"] = notes
    return line


def _agreement(
    model: SiamAPN, data: Path, precisions: list[str], runtime: Any
) -> dict[str, dict[str, Any]]:
    """Step-wise IoU of each reduced-precision mode (and ONNX Runtime) with torch fp32."""
    sequences = []
    for folder in sorted((data / "sot").iterdir()):
        files = sorted((folder / "img").glob("*.jpg"))
        first = (folder / "groundtruth.txt").read_text().split()[0]
        box = tuple(float(v) for v in first.split(","))
        sequences.append((folder.name, [_read_image(f) for f in files], box))

    def precision_mode(precision: str) -> Callable[[], SiamAPNTracker]:
        config = TrackerConfig.for_model(model, precision=precision)
        return lambda: SiamAPNTracker(model, config)

    candidates = {f"ours_{p}": precision_mode(p) for p in precisions}
    if runtime is not None:
        candidates["ours_onnxruntime"] = lambda: SiamAPNTracker(None, inference=runtime)
    out: dict[str, dict[str, Any]] = {}
    for name, make in candidates.items():
        per_sequence: dict[str, float] = {}
        all_ious: list[float] = []
        for seq_name, frames, box in sequences:
            reference = SiamAPNTracker(model, TrackerConfig.for_model(model, precision="fp32"))
            ious = stepwise_iou(reference, make(), frames, box)
            per_sequence[seq_name] = round(float(np.mean(ious)), 4)
            all_ious += ious
        out[name] = {
            "mean_iou": round(float(np.mean(all_ious)), 4),
            "frames": len(all_ious),
            "min_iou": round(float(np.min(all_ious)), 4),
            "per_sequence": per_sequence,
            "faithful": min(per_sequence.values()) >= _FAITHFUL_IOU,
            "native": name == "ours_onnxruntime" or cpu_supports_bf16(),
        }
    return out


def run(args: argparse.Namespace) -> list[dict[str, Any]]:
    """Run the benchmark; one result dict per device (CPU first, CUDA when available)."""
    model = load_weights(args.weights)
    path = resolve_weights(args.weights)
    torch.set_num_threads(args.threads)
    with tempfile.TemporaryDirectory(prefix="siamapn-onnx-") as tmp:
        onnx_dir = None if args.no_onnx else Path(tmp)
        line = _device_line(model, torch.device("cpu"), args, onnx_dir)
        line["weights"] = str(path) if path is not None else "random"
        if args.agreement:
            if args.data is None or not (args.data / "sot").is_dir():
                raise SystemExit(f"--agreement needs a data folder with sot/, got {args.data}")
            torch.set_num_threads(args.threads)
            runtime = None
            if onnx_dir is not None and (onnx_dir / "siamapn_search.onnx").is_file():
                from tracker.onnx_runtime import OnnxInferenceModel

                runtime = OnnxInferenceModel(onnx_dir, args.threads)
            line["agreement_vs_fp32"] = _agreement(model, args.data, ["bf16"], runtime)
        _ratios(line, {m["mode"]: m for m in line["modes"]}, args.threads)
    lines = [line]
    if torch.cuda.is_available() and not args.no_cuda:
        cuda = _device_line(model, torch.device("cuda"), args, None)
        _ratios(cuda, {m["mode"]: m for m in cuda["modes"]}, args.threads)
        lines.append(cuda)
    return lines
