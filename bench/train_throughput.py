"""Training throughput of SiamAPN (pairs per second) on this machine.

Times full optimiser steps (forward, labels, loss, backward, SGD) on a synthetic batch
drawn by the real pair sampler, for each search size and precision asked for, and the
sampler's own cost per pair. Prints medians.

    python bench/train_throughput.py --search 287 255 --precision fp32 bf16 --batch 8 --steps 5
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.tracker.train.synthetic import write_synthetic_got10k
from tracker.train.config import config_from_mapping
from tracker.train.trainer import Trainer


def main() -> None:
    """Run the benchmark and print one line per setting."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--search", type=int, nargs="+", default=[287])
    p.add_argument("--precision", nargs="+", default=["fp32", "bf16"])
    p.add_argument("--batch", type=int, default=8)
    p.add_argument("--steps", type=int, default=5)
    p.add_argument("--unfrozen", action="store_true", help="train the whole backbone")
    args = p.parse_args()
    tmp = Path(tempfile.mkdtemp())
    data = write_synthetic_got10k(tmp / "data", sequences=3, frames=6)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"torch {torch.__version__}, {torch.get_num_threads()} threads, batch {args.batch}, "
        f"backbone {'trained' if args.unfrozen else 'frozen'}, load average {load:.1f}"
    )
    for search in args.search:
        for precision in args.precision:
            cfg = config_from_mapping(
                {
                    "out_dir": str(tmp / "run"),
                    "sources": [{"type": "sim", "path": str(data), "frame_range": 3}],
                    "epochs": 2,
                    "optim": {"warmup_epochs": 0},
                    "pairs_per_epoch": args.batch * (args.steps + 2),
                    "batch_size": args.batch,
                    "num_workers": 0,
                    "device": "cpu",
                    "precision": precision,
                    "backbone": {
                        "unfreeze_epoch": 0 if args.unfrozen else 10,
                        "trainable_layers": ["layer1", "layer2", "layer3", "layer4", "layer5"],
                    },
                    "sampler": {"search_size_px": search},
                },
                "bench",
            )
            trainer = Trainer(cfg, tmp, show_progress=False)
            t0 = time.perf_counter()
            batch = next(trainer._batches(0, 0))
            sample_s = (time.perf_counter() - t0) / args.batch
            trainer.train_step(batch)  # warm-up
            times, cpu = [], []
            for _ in range(args.steps):
                c0 = time.process_time()
                times.append(trainer.train_step(batch).seconds)
                cpu.append(time.process_time() - c0)
            med = statistics.median(times)
            cpu_med = statistics.median(cpu)
            print(
                f"search {search} {precision:5s} step median {med:.2f} s "
                f"(min {min(times):.2f}, max {max(times):.2f}) -> {args.batch / med:.2f} pairs/s; "
                f"CPU {cpu_med / args.batch:.2f} core-s/pair; "
                f"sampler {sample_s * 1000:.0f} ms/pair",
                flush=True,
            )


if __name__ == "__main__":
    main()
