"""A ``follow run`` killed with SIGKILL mid-flight leaves a recording that replays up to
about its last second."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from follow.recording import read_recording
from follow.replay import ReplaySettings, run_replay
from tests.follow.app_harness import REPO_ROOT, free_udp_port


def _following_ticks(results: Path) -> int:
    if not results.exists():
        return 0
    return results.read_text(errors="replace").count('"state":"FOLLOWING"')


@pytest.mark.integration
@pytest.mark.slow
def test_a_killed_flight_replays_up_to_its_last_second(tmp_path: Path) -> None:
    port = free_udp_port()
    out = tmp_path / "run"
    env = {**os.environ, "PYTHONPATH": str(REPO_ROOT)}
    args = [
        sys.executable, "-m", "follow", "run", "--out", str(out), "--no-status", "--no-video",
        "--set", f"sim.api_port={port}", "--set", f"flight.url=udpin://127.0.0.1:{port}",
        "--set", "flight.land_on_exit=false", "--set", "flight.takeoff_alt_m=6",
    ]  # fmt: skip
    # Its own process group, so that the sim vehicle it starts can be cleaned up after.
    proc = subprocess.Popen(
        args, cwd=REPO_ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        start_new_session=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 120.0
        results: Path | None = None
        while time.monotonic() < deadline and proc.poll() is None:
            flights = sorted((out / "recordings").glob("flight-*"))
            results = flights[0] / "results.jsonl" if flights else None
            if results is not None and _following_ticks(results) >= 60:  # 2 s following
                break
            time.sleep(0.2)
        else:
            pytest.fail("the flight did not follow for 2 s in 120 s")
        proc.send_signal(signal.SIGKILL)
        killed_s = time.monotonic()  # the app's clock is the same monotonic clock
        proc.wait(timeout=10.0)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10.0)
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)  # the orphaned sim vehicle
    assert results is not None
    flight = results.parent
    rec = read_recording(flight)
    assert not rec.complete
    summary = run_replay(tmp_path / "replay", ReplaySettings(progress=False), source=flight)
    assert summary["recording_complete"] is False
    assert summary["ticks"] >= 60
    assert summary["replayed_until_t_s"] >= killed_s - 1.0
    assert summary["safe_command_diff"]["exact_ticks"] == summary["ticks"]
    assert summary["state_diff"]["ticks_differing"] == 0
    damage = summary["input_damage"]
    assert damage["frames_decoded"] <= damage["frames_indexed"]
    assert (tmp_path / "replay" / "commands.png").stat().st_size > 1000
