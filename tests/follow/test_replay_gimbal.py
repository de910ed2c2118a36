"""A recorded gimbal flight (the app pointing the sim vehicle's gimbal, the operator
changing the stance in flight) replays its gimbal commands exactly; a changed gimbal gain
shows in the diff; the flight's tlog holds the gimbal's attitude and the rates sent."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest
from pymavlink import mavutil

from follow.app.runtime import AppOptions, FollowApp
from follow.recording import read_recording
from follow.replay import ReplaySettings, run_replay
from tests.follow.app_harness import app_config, scenario_path

pytestmark = [pytest.mark.integration, pytest.mark.slow, pytest.mark.xdist_group("gimbal")]

FAST = ReplaySettings(write_video=False, progress=False)


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One recorded 22 s flight of stance_change_gimbal with the gimbal pointed."""
    out = tmp_path_factory.mktemp("gimbal-flight")
    config = app_config(
        "recorder.enabled=true", "recorder.queue_size=4000", "flight.takeoff_alt_m=6",
        f"sim.scenario={scenario_path('stance_change_gimbal')}", "gimbal.enabled=true",
    )  # fmt: skip
    options = AppOptions(
        out_dir=out, duration_s=22.0, write_video=False, install_signal_handlers=False
    )
    summary = asyncio.run(FollowApp(config, options).run())
    assert not summary["faults"], summary["faults"]
    (flight,) = sorted((out / "recordings").glob("flight-*"))
    return flight


def test_a_gimbal_flight_replays_its_gimbal_commands_exactly(
    recording: Path, tmp_path: Path
) -> None:
    rec = read_recording(recording)
    pointed = [line for line in rec.results if line.get("gimbal_command")]
    assert len(pointed) > 300
    assert any(abs(line["gimbal_command"]["pitch_rate_deg_s"]) > 1.0 for line in pointed)
    summary = run_replay(tmp_path / "same", FAST, source=recording)
    diff = summary["gimbal_command_diff"]
    assert diff["ticks_pointed"] == len(pointed) and diff["pointed_differs_ticks"] == 0, diff
    for axis in ("pitch_rate_deg_s", "yaw_rate_deg_s"):
        assert diff[axis]["max_abs"] <= 1e-6, diff
    assert summary["differs_from_recording"] is False
    assert summary["state_diff"]["ticks_differing"] == 0
    names = [p["name"] for p in summary["runtime_set_params"]]
    assert "follow_distance_m" in names and "follow_height_m" in names  # the operator's

    slower = run_replay(
        tmp_path / "slower", FAST, source=recording, overrides=["gimbal.pitch.kp_per_s=1.0"]
    )
    changed = slower["gimbal_command_diff"]
    assert changed["pitch_rate_deg_s"]["max_abs"] > 0.5, changed
    assert slower["differs_from_recording"] is True


def test_the_tlog_holds_the_gimbal_attitude_and_the_rates_sent(recording: Path) -> None:
    log = mavutil.mavlink_connection(str(recording / "flight.tlog"))
    attitudes = rates = 0
    while (msg := log.recv_match(type=["GIMBAL_DEVICE_ATTITUDE_STATUS",
                                       "GIMBAL_MANAGER_SET_PITCHYAW"])) is not None:  # fmt: skip
        if msg.get_type() == "GIMBAL_DEVICE_ATTITUDE_STATUS":
            attitudes += 1
            assert msg.get_srcComponent() == 154
        else:
            rates += 1
    log.close()
    assert attitudes > 200 and rates > 300, (attitudes, rates)
