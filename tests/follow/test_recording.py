"""The flight recorder and the tlog writer."""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from follow.core.types import FlightMode, FollowState, Frame, Telemetry, VelocityCommand
from follow.logs import read_tlog
from follow.recording import (
    Recorder,
    RecorderConfig,
    RecordItem,
    StopReason,
    TlogWriter,
    VideoFormat,
    read_recording,
)

REPO_ROOT = Path(__file__).resolve().parents[2]
CHILD = Path(__file__).with_name("recording_child.py")


def _wait_for(condition, timeout_s: float = 20.0) -> bool:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.01)
    return bool(condition())


# ----- TlogWriter ---------------------------------------------------------------------


def test_tlog_writer_round_trip_through_pymavlink(tmp_path: Path) -> None:
    path = tmp_path / "out.tlog"
    t0 = 1_700_000_000.25
    with TlogWriter(path) as writer:
        hb = mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4,
            mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_SAFETY_ARMED,
            6 << 16, mavlink.MAV_STATE_ACTIVE, 3,
        )  # fmt: skip
        for i in range(20):
            writer.write(hb, t0 + i * 0.1)
            pos = mavlink.MAVLink_local_position_ned_message(i * 100, i * 1.0, 2.0, -10.0, 1, 0, 0)
            writer.write(pos, t0 + i * 0.1 + 0.01)
        sp = mavlink.MAVLink_set_position_target_local_ned_message(
            0, 1, 1, mavlink.MAV_FRAME_BODY_NED, 1479, 0, 0, 0, 1.5, -0.5, 0.2, 0, 0, 0, 0, 0.3
        )
        writer.write(sp, t0 + 2.5, system_id=1, component_id=191)
    reader = mavutil.mavlink_connection(str(path))
    messages = []
    while (msg := reader.recv_match()) is not None:
        messages.append(msg)
    reader.close()
    assert [m.get_type() for m in messages].count("HEARTBEAT") == 20
    assert all(m.get_type() != "BAD_DATA" for m in messages)
    assert messages[0]._timestamp == pytest.approx(t0, abs=1e-6)
    assert messages[-1]._timestamp == pytest.approx(t0 + 2.5, abs=1e-6)
    last = messages[-1]
    assert last.get_type() == "SET_POSITION_TARGET_LOCAL_NED"
    assert (last.vx, last.vy, last.get_srcComponent()) == (1.5, -0.5, 191)
    assert mavutil.mode_string_v10(messages[0]) == "OFFBOARD"
    # One sequence per sender: (1, 1) sent 40 messages, (1, 191) one.
    assert [m.get_seq() for m in messages if m.get_srcComponent() == 1] == list(range(40))
    assert last.get_seq() == 0
    log = read_tlog(path)
    assert log.message_total == 41 and not log.damage.any
    assert log.modes_seen == ("OFFBOARD",) and log.armed_intervals


def test_tlog_opens_in_mavlogdump(tmp_path: Path) -> None:
    path = tmp_path / "dump.tlog"
    with TlogWriter(path) as writer:
        writer.write(mavlink.MAVLink_attitude_message(5, 0.1, 0.2, 0.3, 0, 0, 0), 1_700_000_000.0)
    out = subprocess.run(
        [sys.executable, "-m", "pymavlink.tools.mavlogdump", str(path)],
        capture_output=True, text=True, timeout=60, check=True,
    )  # fmt: skip
    assert "ATTITUDE" in out.stdout and "time_boot_ms : 5" in out.stdout


# ----- Recorder -----------------------------------------------------------------------


def _telemetry(i: int, t: float) -> Telemetry:
    return Telemetry(
        t_s=t, north_m=0.5 * i, east_m=-0.25 * i, down_m=-12.0, relative_altitude_m=12.0,
        yaw_deg=30.0, flight_mode=FlightMode.OFFBOARD if i >= 30 else FlightMode.HOLD,
        armed=True, in_air=True,
    )  # fmt: skip


@pytest.mark.parametrize("video_format", [VideoFormat.MP4, VideoFormat.PNG])
def test_recording_round_trip(tmp_path: Path, video_format: VideoFormat) -> None:
    cfg = RecorderConfig(
        video_format=video_format, queue_size=4096, max_queued_frames=256,
        origin_lat_deg=47.4, origin_lon_deg=8.5, origin_alt_msl_m=400.0,
    )  # fmt: skip
    weights = tmp_path / "weights.pth"
    weights.write_bytes(b"\x01" * 1000)
    t0 = 1000.0
    ramp = np.add.outer(np.arange(96), np.arange(128)).astype(np.uint8)[:, :, None] // 2
    images = [np.repeat(ramp + 20 * (i % 7), 3, axis=2) for i in range(90)]
    with Recorder(cfg, tmp_path, config_snapshot={"controller": {"kp": 0.5}},
                  weights_path=weights) as recorder:  # fmt: skip
        for i, image in enumerate(images):
            t = t0 + i / 30.0
            assert recorder.record_frame(Frame(i, t, image), t + 0.005)
            recorder.record_telemetry(_telemetry(i, t), t_s=t)
            recorder.record_setpoint(VelocityCommand(1.0, 0.5, -0.1, 10.0), t_s=t)
            recorder.record_result(
                i, t_s=t, command=VelocityCommand(2.0), safe_command=VelocityCommand(1.0),
                state=FollowState.FOLLOWING, track={"box_xywh": (1.0, 2.0, 3.0, 4.0), "score": 0.9},
            )  # fmt: skip
        recorder.record_transition(FollowState.TRACKING, FollowState.FOLLOWING, "engage", t_s=t0)
        recorder.record_mqtt("in", "follow/uav1/cmd/engage", {"request_id": "a"}, t_s=t0)
        recorder.record_fault("camera_stall", "no frame for 0.6 s", t_s=t0 + 1)
    stats = recorder.stats()
    assert stats.dropped_total == 0 and stats.stop_reason is None
    rec = read_recording(recorder.flight_dir)
    assert rec.complete and rec.damaged_lines == 0
    assert rec.manifest["written"]["frame"] == 90
    frames = list(rec.frames())
    assert [f.frame_index for f in frames] == list(range(90))
    assert frames[45].t_capture_s == pytest.approx(t0 + 1.5)
    assert frames[45].t_receive_s == pytest.approx(t0 + 1.505)
    for got, want in zip(frames, images, strict=True):
        diff = np.abs(got.image_bgr.astype(int) - want.astype(int))
        if video_format is VideoFormat.PNG:
            assert diff.max() == 0
        else:
            assert diff.mean() < 4.0
    assert len({e.segment for e in rec.frame_index}) == 3  # 1 s segments over 3 s
    assert len(rec.results) == 90 and rec.results[10]["safe_command"]["forward_m_s"] == 1.0
    assert rec.results[10]["state"] == "FOLLOWING"
    assert [e["kind"] for e in rec.events] == ["state", "mqtt", "fault"]
    assert rec.events[0]["to_state"] == "FOLLOWING"
    tlog = rec.tlog
    assert tlog is not None and not tlog.damage.any
    assert tlog.message_counts["SET_POSITION_TARGET_LOCAL_NED"] == 90
    assert tlog.message_counts["LOCAL_POSITION_NED"] == 90
    assert tlog.message_counts["GLOBAL_POSITION_INT"] == 90
    assert tlog.modes_seen == ("LOITER", "OFFBOARD")  # PX4 names Hold "LOITER"
    assert tlog.start_time_s - rec.clock_offset_s == pytest.approx(t0, abs=1e-3)
    assert tlog.local_track is not None and tlog.local_track.north_m[-1] == pytest.approx(44.5)
    assert tlog.global_track is not None
    assert tlog.global_track.lat_deg[0] == pytest.approx(47.4)
    assert tlog.global_track.alt_msl_m[0] == pytest.approx(412.0)
    assert tlog.setpoints[0].frame == "BODY_NED"
    assert tlog.setpoints[0].velocity_m_s == pytest.approx((1.0, 0.5, -0.1))
    assert (recorder.flight_dir / "config.yaml").read_text().startswith("controller:")
    assert '"sha256"' in (recorder.flight_dir / "weights.json").read_text()


class GatedSink:
    """A sink whose writes wait for a gate: a writer far slower than the caller."""

    def __init__(self) -> None:
        self.gate = threading.Event()
        self.writes_started = 0
        self.written: list[RecordItem] = []

    def open(self) -> None:
        pass

    def write(self, item: RecordItem) -> None:
        self.writes_started += 1
        assert self.gate.wait(30.0), "gate never opened"
        self.written.append(item)

    def flush(self, fsync: bool) -> None:
        pass

    def bytes_on_disk(self) -> int:
        return 0

    def close(self) -> None:
        pass


def test_full_queue_drops_without_blocking(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    sink = GatedSink()
    recorder = Recorder(RecorderConfig(queue_size=8, max_queued_frames=2), tmp_path, sink=sink)
    assert _wait_for(lambda: sink.writes_started == 1)  # the writer is stuck in its first write
    caplog.set_level(logging.WARNING, logger="follow.recording")
    accepted = sum(recorder.record_event("burst", t_s=float(i), i=i) for i in range(500))
    image = np.zeros((8, 8, 3), np.uint8)
    frames_accepted = sum(recorder.record_frame(Frame(i, float(i), image)) for i in range(5))
    # Every call returned while the writer was still blocked: nothing waited for it.
    assert not sink.gate.is_set() and sink.writes_started == 1
    assert accepted == 8 and frames_accepted == 0
    stats = recorder.stats()
    assert stats.dropped == {"event": 492, "frame": 5}
    drop_warnings = [r for r in caplog.records if "dropped" in r.getMessage()]
    assert len(drop_warnings) == 1  # rate limited
    sink.gate.set()
    stats = recorder.close()
    assert stats.written.get("event") == 8
    assert [item.payload["i"] for item in sink.written if item.kind == "event"] == list(range(8))
    manifest = (recorder.flight_dir / "recording.json").read_text()
    assert '"dropped_total": 497' in manifest


def test_frames_limited_in_queue_leave_room_for_telemetry(tmp_path: Path) -> None:
    sink = GatedSink()
    recorder = Recorder(RecorderConfig(queue_size=64, max_queued_frames=3), tmp_path, sink=sink)
    assert _wait_for(lambda: sink.writes_started == 1)
    image = np.zeros((8, 8, 3), np.uint8)
    assert sum(recorder.record_frame(Frame(i, float(i), image)) for i in range(10)) == 3
    assert all(recorder.record_setpoint(VelocityCommand(), t_s=float(i)) for i in range(20))
    sink.gate.set()
    stats = recorder.close()
    assert stats.written["frame"] == 3 and stats.written["setpoint"] == 20
    assert stats.dropped == {"frame": 7}


def test_byte_cap_stops_recording_and_the_caller_goes_on(tmp_path: Path) -> None:
    cfg = RecorderConfig(video_format=VideoFormat.PNG, max_bytes=200_000, queue_size=256,
                         max_queued_frames=64)  # fmt: skip
    rng = np.random.default_rng(0)
    recorder = Recorder(cfg, tmp_path)
    for i in range(40):  # noise does not compress: ~37 kB per PNG
        image = rng.integers(0, 256, (120, 160, 3), dtype=np.uint8)
        recorder.record_frame(Frame(i, 100.0 + i / 30, image))
    assert _wait_for(lambda: recorder.stopped)
    assert recorder.record_event("after", t_s=200.0) is False
    stats = recorder.close()
    assert stats.stop_reason == StopReason.MAX_BYTES
    assert 3 <= stats.written["frame"] < 40
    assert stats.discarded_after_stop > 0
    rec = read_recording(recorder.flight_dir)
    assert rec.manifest["stop_reason"] == "max_bytes" and rec.complete
    assert rec.manifest["bytes_on_disk"] < 200_000 + 60_000
    assert len(list(rec.frames())) == stats.written["frame"]


def test_min_free_space_stops_recording(tmp_path: Path) -> None:
    recorder = Recorder(RecorderConfig(min_free_bytes=1 << 62), tmp_path)
    assert _wait_for(lambda: recorder.stopped)
    stats = recorder.close()
    assert stats.stop_reason == StopReason.MIN_FREE_SPACE
    assert read_recording(recorder.flight_dir).manifest["stop_reason"] == "min_free_space"


def test_disabled_recorder_writes_nothing(tmp_path: Path) -> None:
    recorder = Recorder(RecorderConfig(enabled=False), tmp_path / "rec")
    assert recorder.record_event("x") is False
    recorder.close()
    assert not (tmp_path / "rec").exists()


def test_config_errors_name_the_field() -> None:
    with pytest.raises(ValueError, match="segment_duration_s"):
        RecorderConfig(segment_duration_s=0)
    with pytest.raises(ValueError, match="mp4_fourcc"):
        RecorderConfig(mp4_fourcc="h264x")


@pytest.mark.integration
def test_sigkill_leaves_all_but_the_last_second_readable(tmp_path: Path) -> None:
    env = {**os.environ, "PYTHONPATH": str(REPO_ROOT)}
    child = subprocess.Popen(
        [sys.executable, str(CHILD), str(tmp_path)], cwd=REPO_ROOT, env=env,
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert child.stdout is not None
        first = child.stdout.readline().split()
        assert first[0] == "DIR", first
        flight_dir = Path(first[1])
        t_first = t_last = None
        last_index = -1
        for line in child.stdout:
            _, index, t = line.split()
            t_last, last_index = float(t), int(index)
            t_first = t_last if t_first is None else t_first
            if t_last - t_first >= 3.0:
                break
        assert t_first is not None and t_last is not None
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=30)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait(timeout=30)
    sys.path.insert(0, str(CHILD.parent))
    from recording_child import frame_level

    rec = read_recording(flight_dir)
    assert not rec.complete
    frames = list(rec.frames())
    assert frames, "no frame readable"
    assert [f.frame_index for f in frames] == list(range(len(frames)))
    assert frames[-1].t_capture_s >= t_last - 2.0  # the open 1 s segment, plus queue slack
    for f in frames[:: max(1, len(frames) // 10)]:
        assert abs(float(f.image_bgr.mean()) - frame_level(f.frame_index)) < 8.0
    assert rec.frame_index[-1].t_capture_s >= t_last - 1.5
    assert rec.results and rec.results[-1]["t_s"] >= t_last - 1.5
    assert [r["frame_index"] for r in rec.results] == list(range(len(rec.results)))
    assert rec.events and rec.events[-1]["t_s"] >= t_last - 1.5 - 10 / 30
    assert rec.tlog is not None
    assert rec.tlog.end_time_s - rec.clock_offset_s >= t_last - 1.5
    assert rec.tlog.damage.bad_crc == 0 and rec.tlog.damage.bad_bytes == 0
    assert rec.tlog.modes_seen == ("OFFBOARD",)
    assert last_index >= 30


class FailingSink(GatedSink):
    """A sink whose disk fails on the third write."""

    def write(self, item: RecordItem) -> None:
        self.writes_started += 1
        if self.writes_started == 3:
            raise OSError(28, "No space left on device")
        self.written.append(item)


def test_write_error_stops_recording_not_the_caller(tmp_path: Path) -> None:
    recorder = Recorder(RecorderConfig(), tmp_path, sink=FailingSink())
    results = [recorder.record_event("e", t_s=float(i)) for i in range(5)]
    assert _wait_for(lambda: recorder.stopped)
    assert recorder.record_event("later") is False
    stats = recorder.close()
    assert stats.stop_reason == StopReason.WRITE_ERROR
    assert stats.stop_detail is not None and "No space left" in stats.stop_detail
    assert all(results[:2])


def test_reader_skips_a_partly_written_last_line(tmp_path: Path) -> None:
    with Recorder(RecorderConfig(), tmp_path) as recorder:
        for i in range(3):
            recorder.record_event("tick", t_s=float(i), i=i)
    events = recorder.flight_dir / "events.jsonl"
    with open(events, "a", encoding="utf-8") as f:
        f.write('{"t_s": 3.0, "kind": "ti')  # what a kill mid-write leaves
    rec = read_recording(recorder.flight_dir)
    assert [e["i"] for e in rec.events] == [0, 1, 2]
    assert rec.damaged_lines == 1
