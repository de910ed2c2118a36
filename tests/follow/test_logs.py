"""Flight logs from elsewhere: the shared tlog/ULog files load with the right facts,
and damaged copies are read past with the damage counted."""

from __future__ import annotations

import json
import random
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from follow.logs import FlightLog, LogError, read_flight_log, read_tlog, read_ulog
from follow.logs.ulog import timestamp_outliers

# Module-scoped state: its tests stay on one worker under pytest-xdist.
pytestmark = pytest.mark.xdist_group("test_logs")


COPTER = "ardupilot_sitl_copter_guided_gesture.tlog"
QUADPLANE = "ardupilot_sitl_quadplane_vtol.tlog"
PX4_SITL = "px4_sitl_quad_takeoff_rtl.ulg"
PX4_BENCH = "px4_real_quad_bench.ulg"

_cache: dict[Path, FlightLog] = {}


@pytest.fixture(scope="module")
def tlog_dir(shared_data: Path) -> Path:
    return shared_data / "tlog"


def _load(path: Path) -> FlightLog:
    if path not in _cache:
        _cache[path] = read_flight_log(path)
    return _cache[path]


def test_every_shared_log_loads_without_damage(tlog_dir: Path) -> None:
    files = sorted(p for p in tlog_dir.iterdir() if p.suffix in (".tlog", ".ulg"))
    assert len(files) == 4
    for path in files:
        log = _load(path)
        assert log.message_total > 1000, path.name
        assert log.duration_s > 10, path.name
        assert not log.damage.any, (path.name, log.damage)
        assert log.modes, path.name


def test_arducopter_guided_tlog(tlog_dir: Path) -> None:
    log = _load(tlog_dir / COPTER)
    assert (log.vehicle_type, log.autopilot, log.system_id) == ("QUADROTOR", "ARDUPILOTMEGA", 1)
    assert 37_000 <= log.message_total <= 39_000
    assert log.message_counts["SET_POSITION_TARGET_LOCAL_NED"] == 41
    assert log.message_counts["POSITION_TARGET_GLOBAL_INT"] == 1021
    assert 1770 <= log.duration_s <= 1790
    assert log.damage.time_gaps == 1  # one real 1433 s pause in the recording
    assert log.modes_seen == ("STABILIZE", "GUIDED")
    low, high = log.relative_alt_range_m or (np.nan, np.nan)
    assert -1.0 <= low <= 0.5 and 24.0 <= high <= 26.0
    speed = log.max_horizontal_speed_m_s
    assert speed is not None and 8.0 <= speed <= 12.0
    assert log.ever_armed
    assert log.global_track is not None and len(log.global_track) > 1000
    assert log.local_track is not None and len(log.local_track) > 1000
    # The GCS (sysid 255) sent position-only LOCAL_NED setpoints, first (50, 25, -25).
    assert len(log.setpoints) == 41
    first = log.setpoints[0]
    assert (first.system_id, first.frame, first.type_mask) == (255, "LOCAL_NED", 3576)
    assert first.position == (50.0, 25.0, -25.0)
    assert all(np.isnan(v) for v in first.velocity_m_s)
    guided_at = next(m.t_s for m in log.modes if m.mode == "GUIDED")
    assert all(sp.t_s > guided_at for sp in log.setpoints)


def test_quadplane_tlog(tlog_dir: Path) -> None:
    log = _load(tlog_dir / QUADPLANE)
    assert (log.vehicle_type, log.autopilot) == ("FIXED_WING", "ARDUPILOTMEGA")
    assert 23_000 <= log.message_total <= 25_000
    assert 200 <= log.duration_s <= 215
    assert log.modes_seen == ("QLOITER", "CIRCLE", "GUIDED", "QLAND")
    low, high = log.relative_alt_range_m or (np.nan, np.nan)
    assert low > -5.0 and 60.0 <= high <= 66.0
    speed = log.max_horizontal_speed_m_s
    assert speed is not None and 24.0 <= speed <= 31.0
    assert log.message_counts["MISSION_ITEM"] > 100


def test_tlog_counts_match_pymavlink_reader(tlog_dir: Path) -> None:
    """Our scanner and pymavlink's own log reader see the same messages in an intact log."""
    log = _load(tlog_dir / QUADPLANE)
    reader = mavutil.mavlink_connection(str(tlog_dir / QUADPLANE), dialect="ardupilotmega")
    counts: Counter[str] = Counter()
    while (msg := reader.recv_match()) is not None:
        counts[msg.get_type()] += 1
    reader.close()
    assert dict(counts) == dict(log.message_counts)


def test_px4_sitl_ulog(tlog_dir: Path) -> None:
    log = _load(tlog_dir / PX4_SITL)
    assert (log.vehicle_type, log.autopilot) == ("QUADROTOR", "PX4")
    assert 28_000 <= log.message_total <= 31_000
    assert 30.0 <= log.duration_s <= 32.5
    seen = log.modes_seen
    assert {"AUTO_TAKEOFF", "AUTO_LOITER", "AUTO_RTL"} <= set(seen)
    assert seen.index("AUTO_TAKEOFF") < seen.index("AUTO_RTL")
    assert log.local_track is not None
    climb = float(np.max(-log.local_track.down_m))
    assert 1.8 <= climb <= 2.6
    assert len(log.armed_intervals) == 1 and 12.0 <= log.armed_intervals[0].duration_s <= 18.0
    assert len(log.setpoints) == log.message_counts["trajectory_setpoint"] > 100
    assert log.attitude_track is not None and len(log.attitude_track) > 100


def test_px4_bench_ulog(tlog_dir: Path) -> None:
    log = _load(tlog_dir / PX4_BENCH)
    assert log.vehicle_type == "QUADROTOR"
    assert 60_000 <= log.message_total <= 68_000
    assert 68.0 <= log.duration_s <= 70.0
    assert log.damage.dropouts == 4 and log.damage.dropout_s > 0
    assert not log.ever_armed
    assert log.modes_seen == ("MANUAL",)
    low, high = log.relative_alt_range_m or (np.nan, np.nan)
    assert high - low < 0.5  # on the bench: no motion


# ----- damaged copies (made in tmp_path; the shared data is never touched) ------------


def test_truncated_tlog_counts_the_tail(tlog_dir: Path, tmp_path: Path) -> None:
    original = _load(tlog_dir / COPTER)
    data = (tlog_dir / COPTER).read_bytes()
    cut = tmp_path / "cut.tlog"
    cut.write_bytes(data[: int(len(data) * 0.6) + 5])
    log = read_tlog(cut)
    assert log.damage.truncated_tail_bytes > 0
    assert log.damage.bad_crc == 0 and log.damage.bad_bytes == 0
    assert 0.55 * original.message_total <= log.message_total <= 0.65 * original.message_total
    assert "GUIDED" in log.modes_seen


def test_bit_flipped_tlog_is_read_past(tlog_dir: Path, tmp_path: Path) -> None:
    original = _load(tlog_dir / COPTER)
    data = bytearray((tlog_dir / COPTER).read_bytes())
    rng = random.Random(6)
    for _ in range(200):
        i = rng.randrange(len(data))
        data[i] ^= 1 << rng.randrange(8)
    flipped = tmp_path / "flipped.tlog"
    flipped.write_bytes(bytes(data))
    log = read_tlog(flipped)
    damage = log.damage
    assert damage.any
    assert damage.bad_crc + damage.undecodable + damage.bad_bytes > 0
    assert log.message_total >= 0.97 * original.message_total
    # Flipped timestamp bits are outliers: the span and the modes survive.
    assert abs(log.duration_s - original.duration_s) < 5.0
    assert log.modes_seen == original.modes_seen


def test_garbage_between_records_is_skipped_and_counted(tlog_dir: Path, tmp_path: Path) -> None:
    original = _load(tlog_dir / QUADPLANE)
    data = (tlog_dir / QUADPLANE).read_bytes()
    junk = bytes(random.Random(1).randrange(256) for _ in range(1000))
    middle = data.index(b"\xfe", len(data) // 2) - 8  # a record boundary, probably
    damaged = tmp_path / "junk.tlog"
    damaged.write_bytes(junk + data[:middle] + junk + data[middle:])
    log = read_tlog(damaged)
    assert log.damage.bad_bytes >= 1900
    assert log.message_total >= original.message_total - 3


def test_empty_and_tiny_tlogs_do_not_raise(tmp_path: Path) -> None:
    empty = tmp_path / "empty.tlog"
    empty.write_bytes(b"")
    assert read_tlog(empty).message_total == 0
    tiny = tmp_path / "tiny.tlog"
    tiny.write_bytes(b"\x00\x01\x02\xfd")
    log = read_tlog(tiny)
    assert log.message_total == 0 and log.damage.any


def test_truncated_ulog_counts_the_tail(tlog_dir: Path, tmp_path: Path) -> None:
    original = _load(tlog_dir / PX4_SITL)
    data = (tlog_dir / PX4_SITL).read_bytes()
    cut = tmp_path / "cut.ulg"
    cut.write_bytes(data[: int(len(data) * 0.6) + 3])
    log = read_ulog(cut)
    assert log.damage.truncated_tail_bytes > 0
    assert 0.3 * original.message_total <= log.message_total < original.message_total
    assert log.duration_s < original.duration_s
    assert "AUTO_TAKEOFF" in log.modes_seen
    # Cut inside the definitions: nothing useful, but no exception.
    head = tmp_path / "head.ulg"
    head.write_bytes(data[:3000])
    assert read_ulog(head).message_total == 0


def test_bit_flipped_ulogs_never_raise_and_keep_the_span(tlog_dir: Path, tmp_path: Path) -> None:
    original = _load(tlog_dir / PX4_SITL)
    data = (tlog_dir / PX4_SITL).read_bytes()
    kept = []
    for seed in range(6):
        flipped = bytearray(data)
        rng = random.Random(seed)
        for _ in range(50):
            i = rng.randrange(len(flipped))
            flipped[i] ^= 1 << rng.randrange(8)
        path = tmp_path / f"flipped{seed}.ulg"
        path.write_bytes(bytes(flipped))
        log = read_ulog(path)  # pyulog has no checksums: what it reads, it keeps
        assert log.damage.any
        assert log.duration_s <= original.duration_s + 1.0  # corrupt timestamps set aside
        kept.append(log.message_total / original.message_total)
    # A flip in the format definitions can lose a whole topic; most copies keep > 90 %.
    assert sorted(kept)[len(kept) // 2] > 0.9


def test_ulog_timestamp_outliers() -> None:
    second = 1_000_000
    t = np.array(
        [s * second for s in (100, 101, 102)] + [2**63]  # a flipped top bit
        + [s * second for s in (104, 105)] + [3 * second]  # a sample far in the past
        + [s * second for s in (107, 108)],
        dtype=np.uint64,
    )  # fmt: skip
    assert (
        timestamp_outliers(t).tolist() == [False] * 3 + [True] + [False] * 2 + [True] + [False] * 2
    )
    assert not timestamp_outliers(np.arange(0, 10**9, 10**6, dtype=np.uint64)).any()


def test_clear_errors_for_missing_or_unknown_files(tmp_path: Path) -> None:
    with pytest.raises(LogError, match="no such file"):
        read_flight_log(tmp_path / "missing.tlog")
    other = tmp_path / "notes.txt"
    other.write_text("hello")
    with pytest.raises(LogError, match="unknown log format"):
        read_flight_log(other)
    fake = tmp_path / "fake.ulg"
    fake.write_bytes(b"not a ulog at all")
    with pytest.raises(LogError, match="not a ULog"):
        read_flight_log(fake)
    with pytest.raises(LogError):
        read_tlog(tmp_path / "missing.tlog")


def test_log_info_command_prints_the_summary(
    tlog_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from follow.cli import main

    assert main(["log-info", str(tlog_dir / QUADPLANE)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["messages"] == 23894
    assert [m["mode"] for m in summary["modes"]] == ["QLOITER", "CIRCLE", "GUIDED", "QLAND"]
    assert 60.0 <= summary["relative_alt_range_m"][1] <= 66.0
    assert summary["damage"]["any"] is False
    assert main(["log-info", str(tmp_path / "missing.tlog")]) == 2
    assert "no such file" in capsys.readouterr().err
