"""Stopping promptly: a shutdown never waits on a vehicle that is gone, and a second signal
ends its waits at once; the recording is complete either way. Closed loop: the sim vehicle
as its own process, the real MAVSDK core over UDP."""

from __future__ import annotations

import asyncio
import time
from pathlib import Path
from typing import Any

import pytest

from follow.core.types import FollowState
from follow.recording import read_recording
from tests.follow.app_harness import app_config, running_app, wait_until

pytestmark = [pytest.mark.integration, pytest.mark.slow]


def _recorded(tmp_path: Path) -> Any:
    (flight,) = sorted((tmp_path / "rec").glob("flight-*"))
    return read_recording(flight)


def test_a_second_signal_ends_the_landing_at_once(tmp_path: Path) -> None:
    config = app_config(
        "flight.land_on_exit=true", "recorder.enabled=true", f"recorder.out_dir={tmp_path / 'rec'}",
        "recorder.video=false", "flight.shutdown_timeout_s=120",
    )  # fmt: skip

    async def scenario() -> tuple[float, dict[str, Any], bool]:
        async with running_app(config) as (app, task):
            await wait_until(lambda: app.state == FollowState.FOLLOWING, 40.0, "FOLLOWING")
            app._on_signal("SIGINT")  # the first: land
            await wait_until(lambda: app.state == FollowState.TRACKING, 5.0, "disengaged")
            await asyncio.sleep(1.0)  # the landing has begun; it would take many seconds
            still_flying = app.link is not None and app.link.telemetry().in_air
            t_second = time.monotonic()
            app._on_signal("SIGINT")  # the second: no more waiting
            summary = await asyncio.wait_for(asyncio.shield(task), 10.0)
            return time.monotonic() - t_second, summary, still_flying

    ended_s, summary, still_flying = asyncio.run(scenario())
    assert still_flying  # the second signal came while landing
    assert ended_s < 3.0, ended_s
    assert any("a second signal" in f for f in summary["faults"]), summary["faults"]
    assert _recorded(tmp_path).complete


def test_a_shutdown_with_the_vehicle_gone_ends_within_seconds(tmp_path: Path) -> None:
    config = app_config(
        "flight.land_on_exit=true", "recorder.enabled=true", f"recorder.out_dir={tmp_path / 'rec'}",
        "recorder.video=false",
    )  # fmt: skip

    async def scenario() -> float:
        async with running_app(config) as (app, task):
            await wait_until(lambda: app.state == FollowState.FOLLOWING, 40.0, "FOLLOWING")
            app.vehicle_process.proc.kill()  # the vehicle dies in flight
            await wait_until(lambda: app.state == FollowState.HOLD, 5.0, "HOLD: link lost")
            t_stop = time.monotonic()
            app.request_stop("test: the vehicle is gone")
            await asyncio.wait_for(asyncio.shield(task), 30.0)
            return time.monotonic() - t_stop

    ended_s = asyncio.run(scenario())
    assert ended_s < 5.0, ended_s  # no landing wait on a vehicle that is not there
    assert _recorded(tmp_path).complete
