"""Fuzz the MQTT command path at volume while the sim follows: one JSON line of figures.

    python bench/fuzz_commands.py [--messages 10000] [--seed 0]

Starts a mosquitto on a free loopback port (needs `apt-get install mosquitto`), flies
the default sim with the oracle tracker, and once FOLLOWING publishes the generated mix
of tests/follow/fuzz_messages.py (near-schema JSON, raw bytes, odd topics, some
retained). Prints: messages sent, replies expected (readable request ids) and missing
or extra, state changes (0 expected), whether the app is alive, the app's setpoint rate
and largest gap during the fuzz, and RSS at start and end.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
import tempfile
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

from tests.follow.fuzz_flight import fuzz_flight  # noqa: E402
from tests.follow.mosquitto import MosquittoBroker  # noqa: E402


def main() -> None:
    """Run one fuzz flight and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--messages", type=int, default=10_000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp, MosquittoBroker(Path(tmp) / "broker") as broker:
        out = asyncio.run(fuzz_flight(broker.port, args.messages, args.seed))
    print(json.dumps({"bench": "fuzz_commands", "seed": args.seed, **out}))


if __name__ == "__main__":
    main()
