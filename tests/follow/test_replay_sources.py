"""Tracker-only replay of a real UAV sequence, and a flight from another ground station
(a real ArduPilot .tlog plus a video written here)."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from follow.cli import main
from follow.logs import read_tlog

SEQUENCE = "sot/uav123_10fps_person11"
TLOG = "tlog/ardupilot_sitl_copter_guided_gesture.tlog"
OFFSET_S = 85.0  # armed, in the air, in GUIDED


def _png(path: Path) -> bool:
    return path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.integration
def test_tracker_only_replay_of_a_uav_sequence(shared_data: Path, tmp_path: Path) -> None:
    out = tmp_path / "seq"
    status = main([
        "replay", str(shared_data / SEQUENCE), "--out", str(out), "--tracker", "mil",
        "--max-frames", "30", "--no-progress",
    ])  # fmt: skip
    assert status == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["source_kind"] == "sequence"
    assert summary["frames"] == summary["frames_evaluated"] == 30
    # MIL holds this walking person over the first 30 frames; a lost track scores < 0.3.
    assert 0.5 < summary["success_auc"] <= 1.0
    assert 0.0 <= summary["precision_20px"] <= 1.0
    assert _png(out / "curves.png") and _png(out / "score.png")
    boxes = np.loadtxt(out / "boxes_xywh_px.txt", delimiter=",")
    assert boxes.shape == (30, 4)
    assert (out / "replay.mp4").stat().st_size > 10_000


def _write_video(path: Path, frames: int) -> tuple[float, float, float, float]:
    """A 10 fps clip: a dark red box walking right over a grid; its first box."""
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"mp4v"), 10.0, (640, 480))
    assert writer.isOpened()
    for i in range(frames):
        img = np.full((480, 640, 3), 90, np.uint8)
        img[::40, :] = 60
        img[:, ::40] = 60
        x = 300 + 3 * i
        cv2.rectangle(img, (x, 300), (x + 20, 350), (30, 30, 200), -1)
        writer.write(img)
    writer.release()
    return 300.0, 300.0, 21.0, 51.0


@pytest.mark.integration
def test_video_and_tlog_replay(shared_data: Path, tmp_path: Path) -> None:
    video = tmp_path / "flight.mp4"
    box = _write_video(video, 40)
    out = tmp_path / "ext"
    # SiamAPN, not MIL: MIL samples at random (OpenCV's RNG; not reproducible even when
    # seeded) and drifted off this clip's box in some runs.
    status = main([
        "replay", "--video", str(video), "--tlog", str(shared_data / TLOG),
        "--time-offset", str(OFFSET_S), "--init", ",".join(f"{v:g}" for v in box),
        "--tracker", "siamapn", "--out", str(out), "--no-progress",
    ])  # fmt: skip
    assert status == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["source_kind"] == "external"
    assert summary["frames"] == 40 and summary["fps"] == pytest.approx(10.0)
    assert summary["input_damage"]["frames_outside_tlog"] == 0
    assert summary["tlog_modes"] == ["STABILIZE", "GUIDED"]
    assert [s["state"] for s in summary["states_replayed"]][:2] == ["TRACKING", "FOLLOWING"]
    assert summary["setpoint_diff"]["in_span"] >= 0
    rows = [json.loads(line) for line in (out / "replay.jsonl").read_text().splitlines()]
    assert len(rows) == 40
    following = [r for r in rows if r["replayed"]["state"] == "FOLLOWING"]
    assert len(following) > 25
    # The box walks right of centre: the replayed controller turns right to keep it.
    assert np.mean([r["replayed"]["safe_command"]["yaw_rate_deg_s"] for r in following]) > 0.5
    for name in ("commands.png", "score.png", "errors.png", "map.png"):
        assert _png(out / name), name
    # The map's vehicle path is the log's: compare one replayed pose with the log.
    log = read_tlog(shared_data / TLOG)
    track = log.local_track
    assert track is not None
    for row in (rows[0], rows[-1]):
        t_log = OFFSET_S + row["t_s"]
        assert row["vehicle"]["north_m"] == pytest.approx(
            np.interp(t_log, track.t_s, track.north_m)
        )
        assert row["vehicle"]["height_m"] == pytest.approx(
            -np.interp(t_log, track.t_s, track.down_m)
        )
    assert rows[0]["vehicle"]["height_m"] > 1.0
    capture = cv2.VideoCapture(str(out / "replay.mp4"))
    try:
        assert int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) == 40
    finally:
        capture.release()


def test_video_without_tlog_is_refused(tmp_path: Path) -> None:
    assert main(["replay", "--video", str(tmp_path / "v.mp4"), "--out", str(tmp_path)]) == 2


def test_a_folder_that_is_no_source_is_refused(tmp_path: Path) -> None:
    assert main(["replay", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
