#!/usr/bin/env python3
"""Achieved telemetry rates of the sim autopilot, idle and under CPU load.

A client process listens where MAVSDK would (``udpin``), sends a 1 Hz heartbeat and
counts what arrives per message type. Load: busy processes (``--busy-procs``, default
one per core) and, optionally, a busy Python thread inside the vehicle's own process
(``--gil-hog``: competes for the GIL, as pure-Python work in the app would).

    python bench/sim_vehicle_rates.py                 # idle, then loaded, then loaded + GIL hog
    python bench/sim_vehicle_rates.py --seconds 20

Prints, per stream: target Hz, received Hz, median and max inter-arrival gap (ms).
"""

from __future__ import annotations

import argparse
import itertools
import multiprocessing as mp
import os
import socket
import statistics
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pymavlink.dialects.v20 import common as mavlink

from sim.autopilot import AutopilotConfig, SimVehicle


def _busy(stop_at: float) -> None:
    x = 0
    while time.monotonic() < stop_at:
        x += 1


def _client(port: int, seconds: float, out: mp.Queue) -> None:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", port))
    sock.settimeout(0.05)
    parser = mavlink.MAVLink(None)
    encoder = mavlink.MAVLink(None, srcSystem=245, srcComponent=190)
    arrivals: dict[str, list[float]] = {}
    peer = None
    next_hb = 0.0
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        now = time.monotonic()
        if peer is not None and now >= next_hb:
            hb = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)
            sock.sendto(hb.pack(encoder), peer)
            next_hb = now + 1.0
        try:
            data, peer = sock.recvfrom(65535)
        except TimeoutError:
            continue
        t = time.monotonic()
        for msg in parser.parse_buffer(data) or []:
            arrivals.setdefault(msg.get_type(), []).append(t)
    out.put(arrivals)


def measure(
    seconds: float, busy_procs: int, gil_hog: bool
) -> dict[str, tuple[float, float, float]]:
    """Received rate and gaps per message type under the given load."""
    ctx = mp.get_context("spawn")
    port = _free_port()
    out: mp.Queue = ctx.Queue()
    warmup = 1.5
    stop_at = time.monotonic() + seconds + warmup + 3.0
    procs = [ctx.Process(target=_busy, args=(stop_at,)) for _ in range(busy_procs)]
    for p in procs:
        p.start()
    hog_stop = threading.Event()
    if gil_hog:

        def hog() -> None:
            x = 0
            while not hog_stop.is_set():
                x += 1

        threading.Thread(target=hog, daemon=True).start()
    client = ctx.Process(target=_client, args=(port, seconds + warmup, out))
    with SimVehicle(api_port=port, config=AutopilotConfig(boot_health_delay_s=0.0)) as vehicle:
        client.start()
        arrivals = out.get(timeout=seconds + 30)
        client.join()
        stats = {s.name: s for s in vehicle.stream_stats()}
        overruns = vehicle.physics_overruns
    hog_stop.set()
    for p in procs:
        p.terminate()
        p.join()
    result = {}
    for name, times in sorted(arrivals.items()):
        times = [t for t in times if t >= times[0] + warmup] if len(times) > 2 else times
        if len(times) < 2:
            continue
        gaps = [b - a for a, b in itertools.pairwise(times)]
        rate = (len(times) - 1) / (times[-1] - times[0])
        target = stats[name].target_hz if name in stats else float("nan")
        result[name] = (target, rate, statistics.median(gaps) * 1e3, max(gaps) * 1e3)
    result["_physics_overruns"] = (float(overruns), 0.0, 0.0, 0.0)
    return result


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def main() -> int:
    """Run the three load cases and print a table per case."""
    parser = argparse.ArgumentParser(description="sim autopilot stream rates under load")
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--busy-procs", type=int, default=os.cpu_count() or 2)
    args = parser.parse_args()
    cases = [
        ("idle", 0, False),
        (f"{args.busy_procs} busy processes", args.busy_procs, False),
        (f"{args.busy_procs} busy processes + GIL hog thread", args.busy_procs, True),
    ]
    print(f"cores: {os.cpu_count()}, {args.seconds:.0f} s per case")
    for label, procs, hog in cases:
        result = measure(args.seconds, procs, hog)
        overruns = int(result.pop("_physics_overruns")[0])
        print(f"\n== {label} (physics overruns: {overruns})")
        header = ("message", "target Hz", "got Hz", "median gap ms", "max gap ms")
        print(f"{header[0]:22s} {header[1]:>9s} {header[2]:>8s} {header[3]:>14s} {header[4]:>11s}")
        for name, (target, rate, med, worst) in result.items():
            print(f"{name:22s} {target:9.1f} {rate:8.2f} {med:14.1f} {worst:11.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
