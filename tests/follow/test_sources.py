"""Frame sources: the hand-off slot, OpenCV on real MP4 files, image folders, the sim camera."""

from __future__ import annotations

import socket
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from follow.config import FolderSourceConfig, OpenCVSourceConfig, SimSourceConfig
from follow.core.geometry import Pose
from follow.core.types import Frame, Telemetry
from follow.sources import (
    FolderSource,
    FrameSource,
    LatestFrameSlot,
    OpenCVSource,
    SimCameraSource,
    SourceOpenError,
    make_source,
    pose_from_telemetry,
)

pytestmark = pytest.mark.timeout(60)

STEP = 12  # frame i is filled with grey level i * STEP, read back within codec error


def _write_mp4(path: Path, frames: int, fps: float = 30.0) -> Path:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (160, 120))
    assert writer.isOpened()
    for i in range(frames):
        writer.write(np.full((120, 160, 3), i * STEP, np.uint8))
    writer.release()
    return path


def _number(frame: Frame) -> int:
    return round(float(frame.image_bgr.mean()) / STEP)


def _drain(source: FrameSource, timeout_s: float = 10.0, delay_s: float = 0.0) -> list[Frame]:
    frames = []
    deadline = time.monotonic() + timeout_s
    while not source.ended and time.monotonic() < deadline:
        frame = source.next_frame(0.5)
        if frame is not None:
            frames.append(frame)
            if delay_s:
                time.sleep(delay_s)
    while (frame := source.next_frame(0.05)) is not None:  # one left after the end
        frames.append(frame)
    return frames


# ---- the slot ------------------------------------------------------------------------


def test_slot_newest_wins_and_counts_drops() -> None:
    slot = LatestFrameSlot()
    image = np.zeros((2, 2, 3), np.uint8)
    assert slot.latest() is None
    slot.put(image, 1.0)
    slot.put(image, 2.0)  # frame 0 never taken: dropped
    frame = slot.latest()
    assert frame is not None and frame.index == 1 and slot.dropped == 1
    assert slot.wait_newer(0.01) is None  # nothing newer than frame 1
    slot.put(image, 3.0)
    newer = slot.wait_newer(0.01)
    assert newer is not None and newer.index == 2 and slot.dropped == 1


def test_slot_wait_is_woken_by_put_and_close() -> None:
    slot = LatestFrameSlot()
    image = np.zeros((2, 2, 3), np.uint8)
    timer = threading.Timer(0.05, slot.put, args=(image, 1.0))
    timer.start()
    assert slot.wait_newer(10.0) is not None
    threading.Timer(0.05, slot.close).start()
    start = time.monotonic()
    assert slot.wait_newer(10.0) is None
    assert time.monotonic() - start < 5.0
    timer.join()


# ---- OpenCV --------------------------------------------------------------------------


@pytest.mark.integration
def test_opencv_file_as_fast_as_possible_drops_for_a_slow_consumer(tmp_path: Path) -> None:
    video = _write_mp4(tmp_path / "clip.mp4", 20)
    config = OpenCVSourceConfig(uri=str(video), realtime=False)
    with OpenCVSource(config) as source:
        frames = _drain(source, delay_s=0.05)
        assert source.ended and source.frames_captured == 20
        numbers = [_number(f) for f in frames]
        assert numbers == sorted(numbers) and numbers[-1] == 19  # in order, newest at the end
        assert source.dropped > 0
        assert len(frames) + source.dropped == 20
        assert [f.index for f in frames] == sorted({f.index for f in frames})


@pytest.mark.integration
def test_opencv_file_paced_at_its_fps(tmp_path: Path) -> None:
    video = _write_mp4(tmp_path / "clip.mp4", 15, fps=30.0)
    with OpenCVSource(OpenCVSourceConfig(uri=str(video))) as source:
        frames = _drain(source)
    assert len(frames) + source.dropped == 15
    span_s = frames[-1].t_capture_s - frames[0].t_capture_s
    assert span_s >= 0.8 * (frames[-1].index - frames[0].index) / 30.0


@pytest.mark.integration
def test_opencv_file_loop_and_stall_after_end(tmp_path: Path) -> None:
    video = _write_mp4(tmp_path / "clip.mp4", 10)
    looping = OpenCVSourceConfig(uri=str(video), realtime=False, loop=True)
    with OpenCVSource(looping) as source:
        deadline = time.monotonic() + 10.0
        while source.frames_captured < 25 and time.monotonic() < deadline:
            source.next_frame(0.5)
        assert source.frames_captured >= 25 and not source.ended
    once = OpenCVSourceConfig(uri=str(video), realtime=False, stall_timeout_s=0.2)
    with OpenCVSource(once) as source:
        _drain(source)
        now = time.monotonic()
        assert source.ended
        assert source.stalled(now + 0.5)


@pytest.mark.integration
def test_opencv_stream_reopens_when_it_stops(tmp_path: Path) -> None:
    video = _write_mp4(tmp_path / "clip.mp4", 5)
    # A URL, so it is treated as a stream: at its end it is reopened, not ended.
    config = OpenCVSourceConfig(
        uri=video.resolve().as_uri(), backend="ffmpeg", realtime=False, reopen_backoff_s=0.05
    )
    with OpenCVSource(config) as source:
        deadline = time.monotonic() + 20.0
        # ``reopens`` counts a reopen as it starts, ``opens`` once it succeeded: wait for both.
        while (source.reopens < 2 or source.opens < 3) and time.monotonic() < deadline:
            source.next_frame(0.2)
        assert source.reopens >= 2 and source.opens >= 3
        assert source.frames_captured >= 10 and not source.ended


@pytest.mark.integration
def test_opencv_unreachable_stream_retries_with_backoff_and_stalls() -> None:
    with socket.socket() as s:  # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    config = OpenCVSourceConfig(
        uri=f"rtsp://127.0.0.1:{port}/cam", reopen_backoff_s=0.05, stall_timeout_s=0.2
    )
    with OpenCVSource(config) as source:
        deadline = time.monotonic() + 10.0
        while source.open_failures < 3 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert source.open_failures >= 3 and source.frames_captured == 0
        assert source.stalled(time.monotonic() + 0.3)
        assert source.last_error is not None and str(port) in source.last_error


def test_opencv_missing_or_corrupt_file(tmp_path: Path) -> None:
    with pytest.raises(SourceOpenError, match="not found"):
        OpenCVSource(OpenCVSourceConfig(uri=str(tmp_path / "none.mp4"))).start()
    bad = tmp_path / "bad.mp4"
    bad.write_bytes(b"\x00not a video" * 100)
    with pytest.raises(SourceOpenError, match="cannot read"):
        OpenCVSource(OpenCVSourceConfig(uri=str(bad))).start()


# ---- folder --------------------------------------------------------------------------


def _image_folder(folder: Path, count: int) -> Path:
    folder.mkdir()
    for i in reversed(range(count)):  # written out of order: the source sorts by name
        cv2.imwrite(str(folder / f"img_{i:03d}.png"), np.full((24, 32, 3), i * STEP, np.uint8))
    return folder


def test_folder_unpaced_gives_every_image_in_order(tmp_path: Path) -> None:
    folder = _image_folder(tmp_path / "seq", 12)
    (folder / "img_999.png").write_bytes(b"not an image")
    config = FolderSourceConfig(path=folder, pattern="*.png")
    with FolderSource(config, paced=False) as source:
        frames = _drain(source)
    assert [_number(f) for f in frames] == list(range(12))
    assert source.dropped == 0 and source.unreadable == 1 and source.ended


def test_folder_paced_at_fps(tmp_path: Path) -> None:
    folder = _image_folder(tmp_path / "seq", 10)
    config = FolderSourceConfig(path=folder, pattern="*.png", fps=40.0)
    with FolderSource(config) as source:
        frames = _drain(source)
    assert len(frames) + source.dropped == 10
    span_s = frames[-1].t_capture_s - frames[0].t_capture_s
    assert span_s >= 0.8 * (frames[-1].index - frames[0].index) / 40.0


def test_folder_errors(tmp_path: Path) -> None:
    with pytest.raises(SourceOpenError, match="not found"):
        FolderSource(FolderSourceConfig(path=tmp_path / "nope")).start()
    (tmp_path / "empty").mkdir()
    with pytest.raises(SourceOpenError, match="no images"):
        FolderSource(FolderSourceConfig(path=tmp_path / "empty")).start()


# ---- sim camera (with a stand-in renderer; the real one is tested in test_sources_sim) --


@dataclass(frozen=True)
class _Rendered:
    image_bgr: np.ndarray
    truth: Any


class _EchoRenderer:
    """Renders the pose's north coordinate as the grey level, truth = (pose, t)."""

    def render(self, pose: Pose, t_s: float) -> _Rendered:
        if pose.north_m < 0:
            raise ValueError("below the world")
        image = np.full((8, 8, 3), int(pose.north_m) % 256, np.uint8)
        return _Rendered(image, (pose.north_m, t_s))


@dataclass
class _Scenario:
    camera: Any


def test_sim_camera_source_renders_from_the_pose_provider() -> None:
    state: dict[str, Any] = {"sample": None}
    scenario = _Scenario(camera=type("Cam", (), {"fps": 50.0})())
    source = SimCameraSource(
        scenario,
        lambda: state["sample"],
        SimSourceConfig(stall_timeout_s=0.2),
        renderer=_EchoRenderer(),
    )
    with source:
        assert source.next_frame(0.2) is None  # no pose yet: nothing rendered
        assert source.stalled(time.monotonic() + 0.3) and source.waits_for_pose > 0
        state["sample"] = (Pose(north_m=7.0, east_m=0.0, down_m=-10.0), 3.5)
        frame = source.next_frame(5.0)
        assert frame is not None and int(frame.image_bgr[0, 0, 0]) == 7
        assert source.truth_for(frame.index) == (7.0, 3.5)
        state["sample"] = (Pose(north_m=-1.0, east_m=0.0, down_m=-10.0), 4.0)
        deadline = time.monotonic() + 5.0
        while source.render_errors == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert source.render_errors > 0  # counted, the thread lives on
        state["sample"] = (Pose(north_m=9.0, east_m=0.0, down_m=-10.0), 5.0)
        frame = source.next_frame(5.0)
        assert frame is not None
        both = source.latest_with_truth()
        assert both is not None and both[1][0] in (7.0, 9.0)
    assert source.fps == 50.0


def test_pose_from_telemetry_and_factory(tmp_path: Path) -> None:
    pose = pose_from_telemetry(Telemetry(north_m=1.0, east_m=2.0, down_m=-3.0, yaw_deg=90.0))
    assert (pose.north_m, pose.east_m, pose.down_m) == (1.0, 2.0, -3.0)
    assert pose.yaw_rad == pytest.approx(np.pi / 2)
    assert isinstance(make_source(OpenCVSourceConfig(uri=0)), OpenCVSource)
    assert isinstance(make_source(FolderSourceConfig(path=tmp_path)), FolderSource)
    with pytest.raises(Exception, match="scenario"):
        make_source(SimSourceConfig())


class _UdpTsSender:
    """Streams an MPEG-TS file over UDP to 127.0.0.1:port in a loop, paced (a UDP camera)."""

    def __init__(self, data: bytes, port: int, seconds_per_loop: float) -> None:
        self.data, self.port = data, port
        self.chunk_delay_s = 1316 / (len(data) / seconds_per_loop)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5.0)

    def _run(self) -> None:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
            while not self._stop.is_set():
                for offset in range(0, len(self.data), 1316):  # 7 TS packets per datagram
                    if self._stop.wait(self.chunk_delay_s):
                        return
                    tx.sendto(self.data[offset : offset + 1316], ("127.0.0.1", self.port))


def _wait(predicate: Any, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.02)
    return True


@pytest.mark.integration
def test_opencv_udp_stream_stall_detected_and_reopened(tmp_path: Path) -> None:
    clip = tmp_path / "clip.ts"
    writer = cv2.VideoWriter(
        str(clip), cv2.CAP_FFMPEG, cv2.VideoWriter_fourcc(*"mp4v"), 25, (160, 120)
    )
    assert writer.isOpened()
    for i in range(50):
        writer.write(np.full((120, 160, 3), (i * 5) % 250, np.uint8))
    writer.release()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = int(s.getsockname()[1])
    sender = _UdpTsSender(clip.read_bytes(), port, seconds_per_loop=2.0)
    config = OpenCVSourceConfig(
        uri=f"udp://127.0.0.1:{port}",
        backend="ffmpeg",
        stall_timeout_s=0.5,
        reopen_backoff_s=0.1,
    )
    sender.start()
    try:
        with OpenCVSource(config) as source:
            assert _wait(lambda: source.frames_captured >= 10, 20.0)
            frame = source.latest()
            assert frame is not None and frame.image_bgr.shape == (120, 160, 3)
            assert not source.stalled(time.monotonic())
            sender.stop()  # the camera goes quiet
            assert _wait(lambda: source.stalled(time.monotonic()), 10.0)
            assert _wait(lambda: source.reopens >= 1, 10.0)
            count = source.frames_captured
            sender.start()  # and comes back: the reopened capture delivers again
            assert _wait(lambda: source.frames_captured >= count + 10, 30.0)
            assert not source.stalled(time.monotonic())
    finally:
        sender.stop()
