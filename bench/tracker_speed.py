"""SiamAPN tracker speed: update latency of the official procedure, our fp32 and fast modes.

Run from the repository root: ``python bench/tracker_speed.py [--agreement]``.
Prints one JSON line per device (CPU, then CUDA when available).
"""

from __future__ import annotations

import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

from tracker.speed_report import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main(default_data=REPO_ROOT.parent / "shared" / "data"))
