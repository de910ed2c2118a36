"""``follow run``: headless with the defaults, and bad configs."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from sim.autopilot import read_setpoint_log
from tests.follow.app_harness import REPO_ROOT, free_udp_port, new_values, rate_and_largest_gap


def _follow(*args: str, timeout_s: float) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(REPO_ROOT)}
    return subprocess.run(
        [sys.executable, "-m", "follow", *args],
        cwd=REPO_ROOT, env=env, capture_output=True, text=True, timeout=timeout_s,
    )  # fmt: skip


@pytest.mark.integration
@pytest.mark.slow
def test_follow_run_headless_writes_all_outputs(tmp_path: Path) -> None:
    port = free_udp_port()
    out = tmp_path / "run"
    proc = _follow(
        "run", "--duration", "20", "--out", str(out), "--no-status",
        "--set", f"sim.api_port={port}", "--set", f"flight.url=udpin://127.0.0.1:{port}",
        "--set", f"sim.vehicle_setpoint_log={tmp_path / 'sp.csv'}",
        timeout_s=240,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    assert (out / "follow.mp4").stat().st_size > 10_000
    assert (out / "trajectory.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for key in (
        "state_durations_s", "track_losses", "distance_error_rms_m",
        "target_in_central_30pct_share", "setpoint_rate_hz", "setpoint_largest_gap_ms",
        "frame_to_setpoint_latency_ms_p50", "frame_to_setpoint_latency_ms_p95", "peak_rss_mb",
        "config_digest", "tracker",
    ):  # fmt: skip
        assert key in summary, key
    assert summary["state_durations_s"]["FOLLOWING"] > 10.0
    hz = 30.0  # configs/sim.yaml flight.setpoint_hz
    assert summary["setpoint_rate_hz"] >= 0.9 * hz, summary["setpoint_rate_hz"]  # the app's sends
    # At the vehicle, new values (MAVSDK's own resend repeats the last one) while following.
    moving = [r for r in read_setpoint_log(tmp_path / "sp.csv") if r.vx or r.vy or r.yaw_rate_rad_s]
    rate_hz, _ = rate_and_largest_gap([r.t_monotonic_s for r in new_values(moving)])
    assert rate_hz >= 0.7 * hz, rate_hz  # a stall, not a figure (bench/)
    assert summary["faults"] == []


def test_follow_run_bad_config_exits_2_naming_file_and_field(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("version: 1\nsafety:\n  max_horizontal_speed_m_s: -3\n")
    proc = _follow("run", "--config", str(bad), timeout_s=60)
    assert proc.returncode == 2
    assert str(bad) in proc.stderr and "safety.max_horizontal_speed_m_s" in proc.stderr


def test_follow_run_bad_override_exits_2() -> None:
    proc = _follow("run", "--set", "controller.no_such_gain=3", timeout_s=60)
    assert proc.returncode == 2
    assert "controller.no_such_gain" in proc.stderr


def test_follow_run_without_an_autopilot_exits_2_in_one_line() -> None:
    port = free_udp_port()
    proc = _follow(
        "run", "--duration", "5", "--no-video", "--no-status",
        "--set", "sim.run_vehicle=false", "--set", f"flight.url=udpin://127.0.0.1:{port}",
        "--set", "flight.connect_timeout_s=1", "--set", "flight.connect_retries=0",
        timeout_s=120,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.startswith("follow run:")]
    assert len(lines) == 1 and "no autopilot on" in lines[0], proc.stderr[-2000:]


def test_follow_run_on_a_port_another_process_holds_exits_2_in_one_line() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as other:  # another app, a router
        other.bind(("127.0.0.1", 0))
        port = other.getsockname()[1]
        proc = _follow(
            "run", "--duration", "5", "--no-video", "--no-status",
            "--set", "sim.run_vehicle=false", "--set", f"flight.url=udpin://127.0.0.1:{port}",
            timeout_s=120,
        )  # fmt: skip
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.startswith("follow run:")]
    assert lines == [
        f"follow run: udpin://127.0.0.1:{port}: UDP port {port} on 127.0.0.1 is already in use "
        "by another process"
    ], proc.stderr[-2000:]
