"""A recorded flight replayed with the recorded tracker reproduces every tick exactly: the
flight loses its target, searches for it, regains it, takes an operator's command and
ends in a pilot's takeover. The shipped SiamAPN flies it (the tracker the app can send
to search), against the sim vehicle process through the real MAVSDK core; the loss is
the tracker seeing nothing for 1.5 s (its boxes reported lost), as behind an occluder."""

from __future__ import annotations

import asyncio
import dataclasses
from pathlib import Path
from typing import Any

import pytest
from pymavlink import mavutil

from follow.app.runtime import AppOptions
from follow.core.types import FlightMode, FollowState
from follow.recording import read_recording
from follow.replay import ReplaySettings, run_replay
from tests.follow.app_harness import app_config, app_context, free_udp_port, running_app, wait_until

pytestmark = [pytest.mark.integration, pytest.mark.slow, pytest.mark.timeout(240)]

_BLIND_S = 1.5  # shorter than safety.lost_hold_s: the target is regained, not held


def _blind_for(app: Any, seconds: float) -> None:
    """From now, the tracker's results say lost for ``seconds`` (it still runs, and can
    still be sent to search)."""
    tracker = app.worker._tracker
    real_update = tracker.update
    until = app.clock() + seconds

    def update(frame: Any) -> Any:
        result = real_update(frame)
        if app.clock() < until:
            return dataclasses.replace(result, lost=True, score=-1.0)
        return result

    tracker.update = update


def test_a_flight_with_a_loss_a_search_a_command_and_a_takeover_replays_exactly(
    tmp_path: Path,
) -> None:
    gcs_port = free_udp_port()
    config = app_config(
        f"sim.gcs_port={gcs_port}", "recorder.enabled=true", "recorder.video=false",
        "recorder.queue_size=4000", "flight.takeoff_alt_m=6", tracker="config",
    )  # fmt: skip
    options = AppOptions(out_dir=tmp_path, write_video=False, install_signal_handlers=False)

    async def fly() -> dict[str, Any]:
        out: dict[str, Any] = {"recentred": 0}
        async with running_app(config, options) as (app, _task):
            assert app.worker is not None and app.worker.can_recentre
            real_recentre = app.worker.recentre

            def counted(centre: Any) -> bool:
                out["recentred"] += 1
                return bool(real_recentre(centre))

            app.worker.recentre = counted
            await wait_until(lambda: app.state == FollowState.FOLLOWING, 60.0, "FOLLOWING")
            await asyncio.sleep(2.0)
            _blind_for(app, _BLIND_S)
            await wait_until(lambda: app.state == FollowState.LOST, 5.0, "LOST")
            await wait_until(
                lambda: app.state == FollowState.FOLLOWING, 15.0, "regained",
                context=lambda: app_context(app),
            )  # fmt: skip
            assert app.operator is not None
            out["set"] = app.operator.set_params({"yaw.kp_per_s": 1.5})  # an operator's set
            await asyncio.sleep(2.0)
            pilot = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs_port}", source_system=255)
            try:
                await asyncio.to_thread(pilot.wait_heartbeat, timeout=10)
                pilot.mav.command_long_send(1, 1, 176, 0, 1 | 128, 4, 3, 0, 0, 0, 0)  # Hold
                await wait_until(lambda: app.state == FollowState.HOLD, 5.0, "HOLD: takeover")
                await wait_until(
                    lambda: app.link.telemetry().flight_mode == FlightMode.HOLD, 5.0, "Hold"
                )
                await asyncio.sleep(1.0)
            finally:
                pilot.close()
            out["reasons"] = [tr.reason for tr in app.supervisor.transitions]
        return out

    out = asyncio.run(fly())
    assert out["set"][0] is True
    assert out["recentred"] > 0  # the tracker was sent to search while LOST
    assert any("took over" in r for r in out["reasons"]), out["reasons"]
    (flight,) = sorted((tmp_path / "recordings").glob("flight-*"))
    rec = read_recording(flight)
    states = [line["state"] for line in rec.results]
    assert "LOST" in states and states[-1] == "HOLD"
    operator = [e["action"] for e in rec.events if e.get("kind") == "operator"]
    assert "set" in operator

    summary = run_replay(tmp_path / "replay", ReplaySettings(progress=False), source=flight)
    assert summary["ticks"] == len(rec.results)
    for which in ("command_diff", "safe_command_diff"):
        diff = summary[which]
        assert diff["exact_ticks"] == diff["ticks"] == summary["ticks"], diff
    assert summary["state_diff"]["ticks_differing"] == 0, summary["state_diff"]
    assert summary["state_diff"]["sending_differs_ticks"] == 0
    assert summary["states_replayed"] == summary["states_recorded"]
    assert summary["runtime_set_params"][0]["name"] == "yaw.kp_per_s"
