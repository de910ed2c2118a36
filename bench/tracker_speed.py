"""SiamAPN tracker speed: update latency of the official procedure, our fp32 and fast modes.

Run from the repository root: ``python bench/tracker_speed.py [--agreement]`` (the same
as ``follow bench tracker``). Prints one JSON line per device (CPU, then CUDA when
available).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

from follow.cli.bench import add_tracker_bench_options, run_tracker_bench  # noqa: E402

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_tracker_bench_options(parser)
    sys.exit(run_tracker_bench(parser.parse_args()))
