"""The tracking worker's search requests (``recentre``) and the SiamAPN frame tracker's."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import pytest

from follow.app.tracking import TrackingWorker
from follow.config import SiamAPNTrackerConfig
from follow.core.types import Frame
from follow.tracking.backends import SiamAPNFrameTracker


@dataclass
class _Result:
    box_xywh: tuple[float, float, float, float]
    score: float = 1.0
    lost: bool = False


@dataclass
class _Tracker:
    """Remembers the calls, in order; the box is centred where it was last sent."""

    calls: list[tuple[str, object]] = field(default_factory=list)
    centre: tuple[float, float] = (50.0, 50.0)

    def init(self, frame: Frame, box_xywh_px: tuple[float, float, float, float]) -> None:
        self.calls.append(("init", frame.index))

    def update(self, frame: Frame) -> _Result:
        self.calls.append(("update", frame.index))
        return _Result((self.centre[0] - 5.0, self.centre[1] - 5.0, 10.0, 10.0))

    def recentre(self, centre_xy_px: tuple[float, float]) -> None:
        self.calls.append(("recentre", centre_xy_px))
        self.centre = centre_xy_px


class _PlainTracker:
    def init(self, frame: Frame, box_xywh_px: tuple[float, float, float, float]) -> None:
        pass

    def update(self, frame: Frame) -> _Result:
        return _Result((0.0, 0.0, 10.0, 10.0))


def _frame(index: int) -> Frame:
    return Frame(index=index, t_capture_s=float(index), image_bgr=np.zeros((100, 100, 3), np.uint8))


def _wait(condition: object, timeout_s: float = 5.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():  # type: ignore[operator]
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.005)


def test_a_recentre_is_carried_out_before_the_next_update() -> None:
    fake = _Tracker()
    worker = TrackingWorker(fake)
    worker.start()
    try:
        assert worker.can_recentre
        assert not worker.recentre((20.0, 30.0))  # nothing tracked yet
        worker.select(_frame(0), (45.0, 45.0, 10.0, 10.0)).result(timeout=5.0)
        assert worker.recentre((70.0, 40.0))
        assert not worker.recentre((float("nan"), 40.0))
        worker.submit(_frame(1))
        _wait(lambda: ("update", 1) in fake.calls)
        assert fake.calls == [("init", 0), ("recentre", (70.0, 40.0)), ("update", 1)]
        results = []
        _wait(lambda: results.append(worker.results.take()) or results[-1] is not None)
        result = results[-1]
        assert result is not None
        assert result.box_xywh == pytest.approx((65.0, 35.0, 10.0, 10.0))
        # A request for a target cancelled meanwhile is dropped.
        assert worker.recentre((10.0, 10.0))
        worker.cancel()
        worker.submit(_frame(2))
        time.sleep(0.2)
        assert ("recentre", (10.0, 10.0)) not in fake.calls
    finally:
        worker.stop()


def test_a_tracker_that_cannot_recentre_is_never_asked() -> None:
    worker = TrackingWorker(_PlainTracker())
    worker.start()
    try:
        worker.select(_frame(0), (45.0, 45.0, 10.0, 10.0)).result(timeout=5.0)
        assert not worker.can_recentre
        assert not worker.recentre((20.0, 30.0))
    finally:
        worker.stop()


def test_the_siamapn_tracker_searches_where_it_is_sent() -> None:
    # A bright patch on a dark frame, selected; moved 400 px away (far outside the search
    # region) and the tracker sent near it, the shipped tracker finds it in one frame.
    tracker = SiamAPNFrameTracker(SiamAPNTrackerConfig(precision="fp32"))
    image = np.full((480, 640, 3), 30, np.uint8)
    image[200:240, 100:120] = (40, 200, 240)
    tracker.init(Frame(0, 0.0, image), (100.0, 200.0, 20.0, 40.0))
    moved = np.full((480, 640, 3), 30, np.uint8)
    moved[200:240, 500:520] = (40, 200, 240)
    tracker.recentre((505.0, 222.0))
    result = tracker.update(Frame(1, 0.033, moved))
    x, y, w, h = result.box_xywh
    assert abs(x + w / 2.0 - 510.0) < 6.0 and abs(y + h / 2.0 - 220.0) < 6.0
