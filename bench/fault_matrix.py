"""Fly every fault of the matrix (tests/follow/faults.py) and print one table.

    python bench/fault_matrix.py [--only NAME ...] [--json]

Each fault is its own closed-loop sim flight (real MAVSDK core, the sim vehicle process, a
mosquitto on a free loopback port: needs `apt-get install mosquitto`), about 20 s each.
Columns: the fault, the expected safe state, the last motion command after the fault (s),
the safe state reached after the fault (s), a `follow run` process's exit after its signal
(s), the retained state and reason read back from the broker (for a refusal: the exit
status and the one line), whether the recording holds the flight up to the fault, and
motion commands after the safe state (0 expected; for a refusal: arm or take-off commands).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
import tempfile
import time
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

from tests.follow.faults import FAULTS, FaultOutcome, fly_with_fault  # noqa: E402
from tests.follow.mosquitto import MosquittoBroker  # noqa: E402

_HEADER = ["fault", "expected", "last motion (s)", "safe (s)", "exit (s)",
           "retained state (reason)", "recording to the fault", "motion after safe"]  # fmt: skip


def _table(outcomes: list[FaultOutcome]) -> str:
    rows = [_HEADER, ["---"] * len(_HEADER), *(o.row() for o in outcomes)]
    lines = ("| " + " | ".join(cell.replace("|", "/") for cell in row) + " |" for row in rows)
    return "\n".join(lines)


def main() -> None:
    """Fly the faults and print the table (or JSON lines with --json)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", nargs="*", default=None, help="fault names (default: all)")
    parser.add_argument("--json", action="store_true", help="one JSON line per fault")
    args = parser.parse_args()
    names = args.only or list(FAULTS)
    outcomes = []
    for i, name in enumerate(names, 1):
        t0 = time.monotonic()
        print(f"[{i}/{len(names)}] {name} ...", file=sys.stderr, flush=True)
        with tempfile.TemporaryDirectory() as tmp, MosquittoBroker(Path(tmp) / "b") as broker:
            outcome = asyncio.run(fly_with_fault(FAULTS[name], broker, Path(tmp)))
        outcomes.append(outcome)
        print(f"      done in {time.monotonic() - t0:.0f} s", file=sys.stderr, flush=True)
        if args.json:
            print(json.dumps(outcome.__dict__, default=str), flush=True)
    if not args.json:
        print(_table(outcomes))


if __name__ == "__main__":
    main()
