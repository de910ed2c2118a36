"""Replay of a recorded 20 s sim flight (oracle tracker, the real sim vehicle and MAVSDK):
the same config reproduces the recorded commands and states exactly, twice; a changed
gain shows in the diff; a damaged recording is read past with the damage counted."""

from __future__ import annotations

import asyncio
import json
import shutil
from pathlib import Path
from typing import Any

import cv2
import pytest

from follow.app.runtime import AppOptions, FollowApp
from follow.cli import main
from follow.recording import read_recording
from follow.replay import ReplaySettings, run_replay
from tests.follow.app_harness import app_config

# Module-scoped state: its tests stay on one worker under pytest-xdist.
pytestmark = pytest.mark.xdist_group("test_replay_flight")


AXES = ("forward_m_s", "right_m_s", "down_m_s", "yaw_rate_deg_s")
FAST = ReplaySettings(write_video=False, progress=False)


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One recorded 20 s flight (recorder on, video on, a generous queue)."""
    out = tmp_path_factory.mktemp("flight")
    # A 6 m take-off (quicker than the default 10 m); the controller climbs to 9.5 m.
    config = app_config(
        "recorder.enabled=true", "recorder.queue_size=4000", "flight.takeoff_alt_m=6"
    )
    options = AppOptions(
        out_dir=out, duration_s=20.0, write_video=False, install_signal_handlers=False
    )
    summary = asyncio.run(FollowApp(config, options).run())
    assert not summary["faults"], summary["faults"]
    flights = sorted((out / "recordings").glob("flight-*"))
    assert len(flights) == 1
    return flights[0]


def _summary(out: Path) -> dict[str, Any]:
    return json.loads((out / "summary.json").read_text())


@pytest.mark.integration
@pytest.mark.slow
def test_replay_with_the_recorded_config_is_exact(recording: Path, tmp_path: Path) -> None:
    rec = read_recording(recording)
    assert rec.complete and not rec.manifest["dropped"], rec.manifest["dropped"]
    states = {line["state"] for line in rec.results}
    assert "FOLLOWING" in states  # the flight did follow, so the commands are not all zero
    out = tmp_path / "replay"
    summary = run_replay(out, ReplaySettings(progress=False), source=recording)
    assert summary["ticks"] == len(rec.results) > 500
    # The tolerance is zero: every axis of every tick is bit-for-bit the recorded value.
    for which in ("command_diff", "safe_command_diff"):
        diff = summary[which]
        assert diff["exact_ticks"] == diff["ticks"] == summary["ticks"], diff
        for axis in AXES:
            assert diff[axis]["rms"] == 0.0 and diff[axis]["max_abs"] == 0.0
    assert summary["state_diff"]["ticks_differing"] == 0
    assert summary["states_replayed"] == summary["states_recorded"]
    assert [s["state"] for s in summary["states_replayed"]][:3] == [
        "IDLE", "TRACKING", "FOLLOWING",
    ]  # fmt: skip
    assert summary["differs_from_recording"] is False
    assert summary["speed_x_real_time"] > 1.0
    lines = (out / "replay.jsonl").read_text().splitlines()
    assert len(lines) == summary["ticks"]
    moving = [json.loads(line) for line in lines if '"FOLLOWING"' in line]
    assert any(abs(m["replayed"]["safe_command"]["forward_m_s"]) > 0.5 for m in moving)
    for name in ("commands.png", "score.png", "errors.png", "map.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    video = cv2.VideoCapture(str(out / "replay.mp4"))
    try:
        frames = int(video.get(cv2.CAP_PROP_FRAME_COUNT))
    finally:
        video.release()
    assert frames >= 0.8 * 30 * summary["span_s"]  # the frames from the first tick on


@pytest.mark.integration
def test_replay_twice_gives_identical_outputs(recording: Path, tmp_path: Path) -> None:
    first = run_replay(tmp_path / "a", FAST, source=recording)
    second = run_replay(tmp_path / "b", FAST, source=recording)
    a = (tmp_path / "a" / "replay.jsonl").read_bytes()
    assert a == (tmp_path / "b" / "replay.jsonl").read_bytes()
    for key in ("command_diff", "safe_command_diff", "state_diff", "states_replayed"):
        assert first[key] == second[key]


@pytest.mark.integration
def test_a_changed_gain_differs_and_the_summary_says_so(recording: Path, tmp_path: Path) -> None:
    out = tmp_path / "gain"
    status = main([
        "replay", str(recording), "--out", str(out), "--no-video", "--no-progress",
        "--set", "controller.yaw.kp_per_s=3.0",
    ])  # fmt: skip
    assert status == 0
    summary = _summary(out)
    assert summary["overrides"] == ["controller.yaw.kp_per_s=3.0"]
    assert summary["differs_from_recording"] is True
    diff = summary["safe_command_diff"]
    assert diff["differing_ticks"] > 100
    assert diff["yaw_rate_deg_s"]["rms"] > 0.1
    # Open loop: the recorded telemetry is replayed, so the yaw gain moves only yaw.
    assert diff["forward_m_s"]["rms"] == 0.0


def test_a_bad_override_exits_2(recording: Path, tmp_path: Path) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["replay", str(recording), "--out", str(tmp_path / "x"),
              "--set", "controller.yaw.kp_per_s=fast"])  # fmt: skip
    assert exc.value.code == 2


@pytest.mark.integration
def test_a_damaged_recording_is_read_past(recording: Path, tmp_path: Path) -> None:
    damaged = tmp_path / "damaged"
    shutil.copytree(recording, damaged)
    lines = (damaged / "results.jsonl").read_text().splitlines(keepends=True)
    del lines[300:303]  # three ticks lost: a gap of four periods
    lines.insert(200, "{not json\n")
    lines.insert(100, '{"t_s": 1.0, "state": "FOLLOWING"}\n')  # a tick without telemetry
    lines[-1] = lines[-1][: len(lines[-1]) // 2]  # a torn last line
    (damaged / "results.jsonl").write_text("".join(lines))
    tlog = bytearray((damaged / "flight.tlog").read_bytes())
    for i in range(1000, len(tlog), 5000):
        tlog[i] ^= 0xFF
    (damaged / "flight.tlog").write_bytes(bytes(tlog))
    intact = run_replay(tmp_path / "intact", FAST, source=recording)["input_damage"]
    summary = run_replay(tmp_path / "out", FAST, source=damaged)
    damage = summary["input_damage"]
    assert intact["damaged_lines"] == intact["bad_tick_records"] == 0
    assert damage["damaged_lines"] == 2
    assert damage["bad_tick_records"] == 1
    assert damage["tick_gaps"] == intact["tick_gaps"] + 1  # late live ticks count too
    assert any(damage["tlog"][k] for k in ("bad_crc", "bad_bytes", "undecodable"))
    assert summary["ticks"] == len(read_recording(recording).results) - 4
    # The ticks before the lost ones replay exactly (after them the integrators differ).
    assert summary["safe_command_diff"]["exact_ticks"] >= 298
