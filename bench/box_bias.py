"""The tracker's box against the sim's truth box while the app follows a scenario's target.

    python bench/box_bias.py [--tracker siamapn|oracle] [--scenario walking_person]
                             [--duration 30] [--skip-s 5] [--set KEY=VALUE ...]

One flight of the default sim (the sim vehicle as its own process, the real MAVSDK core,
the sim camera). For every tracked frame while FOLLOWING, after ``--skip-s`` seconds of
it, the tracker's box is compared with the renderer's visible box of the same frame. One
JSON line: mean and standard deviation of the x, y, width, height and bottom-edge
differences in pixels (tracker minus truth; a negative bottom edge is a box whose feet are
too high in the image, which the flat-ground range reads as too far), the estimate's
range error along the line of sight (the filtered target position minus the truth's, in
metres; positive: the estimate is too far), the box centre's height the estimator learned
(``range_cue: centre``), and the flight's steady-state distance error. A range bias from
the box shows here first.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

from follow.app.openmp_env import apply_openmp_defaults  # noqa: E402

apply_openmp_defaults()  # as `follow run` does, before torch loads

from follow.app.runtime import AppOptions, FollowApp  # noqa: E402
from follow.config import load_config  # noqa: E402
from follow.core.types import FollowState  # noqa: E402
from tests.follow.app_harness import free_udp_port  # noqa: E402

Box = tuple[float, float, float, float]
Pair = tuple[float, Box, Box, float]  # time, tracker box, truth box, range error (m)


async def _fly(args: argparse.Namespace) -> tuple[list[Pair], dict[str, Any]]:
    port = free_udp_port()
    scenario = REPO_ROOT / "configs" / "scenarios" / f"{args.scenario}.yaml"
    overrides = [f"sim.scenario={scenario}", f"sim.api_port={port}",
                 f"flight.url=udpin://127.0.0.1:{port}", "flight.land_on_exit=false",
                 *args.overrides]  # fmt: skip
    if args.tracker == "oracle":
        overrides.append("tracker.type=oracle")
    app = FollowApp(
        load_config(None, overrides),
        AppOptions(duration_s=args.duration, write_video=False, install_signal_handlers=False),
    )
    pairs: list[Pair] = []
    seen: set[int] = set()
    step_tick = app.step.tick

    def observed_tick(inputs: Any) -> Any:
        out = step_tick(inputs)
        now, track, source = inputs.t_s, app.step.track, app.source
        if track is None or source is None or track.frame_index in seen:
            return out
        seen.add(track.frame_index)
        truth = source.truth_for(track.frame_index)  # type: ignore[attr-defined]
        estimate, telemetry = app.step.estimate, app.step.telemetry
        if app.state != FollowState.FOLLOWING or truth is None or not truth.box_xywh_px:
            return out
        if estimate is None:
            return out
        true_ne = np.asarray(truth.target_position_ned_m[:2], dtype=float)
        sight = true_ne - np.array([telemetry.north_m, telemetry.east_m])
        unit = sight / max(float(np.linalg.norm(sight)), 1e-9)
        miss = np.array([estimate.target_north_m, estimate.target_east_m]) - true_ne
        pairs.append((now, track.box_xywh, truth.box_xywh_px, float(miss @ unit)))
        return out

    app.step.tick = observed_tick  # type: ignore[method-assign]
    summary = await app.run()
    learned = app.estimator.centre_height_m if app.estimator is not None else None
    summary["centre_height_m"] = None if learned is None else round(learned, 3)
    return pairs, summary


def _stats(pairs: list[Pair], skip_s: float) -> dict[str, Any]:
    if not pairs:
        return {"frames": 0}
    t0 = pairs[0][0]
    kept = [(b, t, r) for now, b, t, r in pairs if now - t0 >= skip_s]
    if not kept:
        return {"frames": 0}
    box = np.array([b for b, _, _ in kept])
    truth = np.array([t for _, t, _ in kept])
    range_error = np.array([r for _, _, r in kept])
    diff = box - truth
    bottom = (box[:, 1] + box[:, 3]) - (truth[:, 1] + truth[:, 3])
    out: dict[str, Any] = {"frames": len(kept)}
    out["truth_height_px_mean"] = round(float(truth[:, 3].mean()), 2)
    for i, name in enumerate(("x", "y", "w", "h")):
        out[f"{name}_px_mean"] = round(float(diff[:, i].mean()), 2)
        out[f"{name}_px_std"] = round(float(diff[:, i].std()), 2)
    out["bottom_px_mean"] = round(float(bottom.mean()), 2)
    out["bottom_px_std"] = round(float(bottom.std()), 2)
    out["range_error_m_mean"] = round(float(range_error.mean()), 3)
    out["range_error_m_std"] = round(float(range_error.std()), 3)
    return out


def main() -> None:
    """Fly once; print one JSON line."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tracker", choices=("siamapn", "oracle"), default="siamapn")
    parser.add_argument("--scenario", default="walking_person")
    parser.add_argument("--duration", type=float, default=30.0, metavar="S")
    parser.add_argument("--skip-s", type=float, default=5.0, metavar="S")
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    args = parser.parse_args()
    pairs, summary = asyncio.run(_fly(args))
    steady = summary.get("steady_state_distance_error_rms_m")
    line = {"bench": "box_bias", "tracker": args.tracker, "scenario": args.scenario,
            "overrides": args.overrides, **_stats(pairs, args.skip_s),
            "centre_height_m": summary.get("centre_height_m"),
            "steady_state_distance_error_rms_m": steady}  # fmt: skip
    print(json.dumps(line), flush=True)


if __name__ == "__main__":
    main()
