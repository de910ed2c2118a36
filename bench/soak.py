"""Soak: fly the default sim for a long time with select, engage, disengage and re-select
cycles; print figures over time, then replay every recording segment.

    python bench/soak.py --minutes 30 [--tracker config|oracle] [--cycle-s 40]

The default sim (configs/sim.yaml: the sim vehicle as its own process, the real MAVSDK
core, the sim camera, the shipped SiamAPN) with the flight recorder on. Each cycle: the
operator selects the person when it is in view, engages as soon as allowed, follows for
most of the cycle, disengages and cancels, and selects again half a second later (the
vehicle hovers meanwhile, so the target must still be in view). Every 30 s one JSON
line: RSS of the app (MB), tracker fps, watchdog trips, recording size (MB), cycles done,
state. Each cycle: the largest setpoint gap while following. At the end: RSS at start and
end, the largest gap of all cycles, trips, and the replay of the whole recording with the
recorded tracker (every video segment decoded, ticks compared to the flight).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

from follow.app.openmp_env import apply_openmp_defaults  # noqa: E402

apply_openmp_defaults()  # as `follow run` does, before torch loads

from follow.app.runtime import AppOptions, FollowApp  # noqa: E402
from follow.config import load_config  # noqa: E402
from tests.follow.app_harness import free_udp_port, visible_truth_box  # noqa: E402


def _rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def _dir_mb(path: Path) -> float:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file()) / 1e6


async def _wait(predicate: Any, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            return False
        await asyncio.sleep(0.05)
    return True


async def _operator(app: FollowApp, cycle_s: float, end_s: float, out: dict[str, Any]) -> None:
    """Select, engage, follow, disengage, cancel; again until ``end_s``."""
    while time.monotonic() < end_s - 10.0:
        t_cycle = time.monotonic()
        if not await _wait(lambda: visible_truth_box(app) is not None, 30.0):
            out["selects_failed"] += 1
            continue
        seen = visible_truth_box(app)
        assert seen is not None
        frame, box = seen
        ok, _ = await app.operator.select_and_wait(box, frame)
        if not ok or not await _wait(lambda: app.operator.engage_blocker() is None, 20.0):
            out["selects_failed"] += 1
            await app.operator.cancel_and_stop()
            continue
        app.metrics.last_setpoint_s = None  # this cycle's gaps only (not the idle time)
        app.metrics.largest_setpoint_gap_s = None
        ok, reason = await app.operator.engage()
        if not ok:
            out["engages_refused"].append(reason)
            await app.operator.cancel_and_stop()
            continue
        await asyncio.sleep(max(5.0, cycle_s - 8.0 - (time.monotonic() - t_cycle)))
        gap = app.metrics.largest_setpoint_gap_s
        out["cycle_gaps_ms"].append(None if gap is None else round(gap * 1000.0, 1))
        out["states_at_disengage"].append(app.state.value)
        await app.operator.disengage()
        await app.operator.cancel_and_stop()
        out["cycles"] += 1
        await asyncio.sleep(0.5)  # re-select at once, while the target is still in view


async def _soak(minutes: float, tracker: str, cycle_s: float, tmp: Path) -> dict[str, Any]:
    port = free_udp_port()
    overrides = [
        f"sim.api_port={port}", f"flight.url=udpin://127.0.0.1:{port}",
        "sim.select_target=false", "flight.land_on_exit=false",
        "recorder.enabled=true", f"recorder.out_dir={tmp / 'recordings'}",
    ]  # fmt: skip
    if tracker == "oracle":
        overrides.append("tracker.type=oracle")
    config = load_config(None, overrides)
    app = FollowApp(config, AppOptions(install_signal_handlers=False, write_video=False))
    out: dict[str, Any] = {
        "cycles": 0, "selects_failed": 0, "engages_refused": [], "cycle_gaps_ms": [],
        "states_at_disengage": [], "samples": [],
    }  # fmt: skip
    task = asyncio.create_task(app.run())
    await asyncio.wait_for(app.ready.wait(), 120.0)
    t0 = time.monotonic()
    end_s = t0 + minutes * 60.0
    operator = asyncio.create_task(_operator(app, cycle_s, end_s, out))
    rss_start = _rss_mb()
    while time.monotonic() < end_s and not task.done():
        await asyncio.sleep(min(30.0, max(0.0, end_s - time.monotonic())))
        stats = app.worker.stats() if app.worker else None
        sample = {
            "t_min": round((time.monotonic() - t0) / 60.0, 2),
            "rss_mb": round(_rss_mb(), 1),
            "tracker_fps": round(stats.fps, 1) if stats else None,
            "watchdog_trips": app.deadman.trips,
            "recording_mb": round(_dir_mb(tmp / "recordings"), 1),
            "cycles": out["cycles"],
            "state": app.state.value,
            "faults": app.fault_count,
        }
        out["samples"].append(sample)
        print(json.dumps(sample), flush=True)
    operator.cancel()
    app.request_stop("soak finished")
    summary = await asyncio.wait_for(task, 120.0)
    out["rss_start_mb"], out["rss_end_mb"] = round(rss_start, 1), round(_rss_mb(), 1)
    out["run_summary"] = {k: summary.get(k) for k in ("setpoint_rate_hz", "peak_rss_mb", "faults")}
    return out


def _replay(tmp: Path) -> dict[str, Any]:
    from follow.recording import read_recording
    from follow.replay import ReplaySettings, run_replay

    flight = sorted((tmp / "recordings").glob("flight-*"))[-1]
    rec = read_recording(flight)
    segments = sorted({e.segment for e in rec.frame_index})
    t0 = time.monotonic()
    segment_of = {e.frame_index: e.segment for e in rec.frame_index}
    decoded: dict[int, int] = {}
    for frame in rec.frames():  # every video segment, decoded
        seg = segment_of[frame.frame_index]
        decoded[seg] = decoded.get(seg, 0) + 1
    indexed: dict[int, int] = {}
    for entry in rec.frame_index:
        indexed[entry.segment] = indexed.get(entry.segment, 0) + 1
    short = [s for s in segments if decoded.get(s, 0) < indexed[s]]
    decode_s = time.monotonic() - t0
    summary = run_replay(
        tmp / "replay", ReplaySettings(progress=False, write_video=False), source=flight
    )
    damage = summary["input_damage"]
    return {
        "segments": len(segments),
        "segments_not_fully_decoded": short,
        "frames_indexed": len(rec.frame_index),
        "frames_decoded": sum(decoded.values()),
        "decode_s": round(decode_s, 1),
        "ticks": summary["ticks"],
        "exact_ticks": summary["safe_command_diff"]["exact_ticks"],
        "state_ticks_differing": summary["state_diff"]["ticks_differing"],
        "damaged_lines": damage["damaged_lines"],
        "replay_s": round(time.monotonic() - t0, 1),
    }


def main() -> None:
    """Run the soak and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=30.0)
    parser.add_argument("--tracker", choices=("config", "oracle"), default="config")
    parser.add_argument("--cycle-s", type=float, default=40.0)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        out = asyncio.run(_soak(args.minutes, args.tracker, args.cycle_s, tmp))
        out["replay"] = _replay(tmp)
    gaps = [g for g in out["cycle_gaps_ms"] if g is not None]
    out["largest_gap_ms"] = max(gaps) if gaps else None
    samples = out.pop("samples")
    print(json.dumps({"bench": "soak", "minutes": args.minutes, "tracker": args.tracker,
                      "samples": len(samples), **out}))  # fmt: skip


if __name__ == "__main__":
    main()
