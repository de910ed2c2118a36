"""Sequential access to recorded frames with a short look-back buffer, and the annotated
MP4 of a replay."""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from follow.core.types import FollowState, VelocityCommand
from follow.outputs.report import AnnotatedVideoWriter, annotate_frame

__all__ = ["AnnotatedOutput", "Annotation", "FrameCursor"]

Annotation = tuple[
    FollowState, tuple[float, float, float, float] | None, float | None, VelocityCommand, float
]


class FrameCursor:
    """Walks an iterator of ``(frame_index, image)`` forward; keeps the last ``keep`` frames.

    ``on_frame`` sees every decoded frame once, in order (the annotated video).
    """

    def __init__(
        self,
        frames: Iterator[tuple[int, np.ndarray]],
        keep: int = 120,
        on_frame: Callable[[int, np.ndarray], None] | None = None,
    ) -> None:
        self._frames = frames
        self._keep = keep
        self._buffer: OrderedDict[int, np.ndarray] = OrderedDict()
        self._on_frame = on_frame
        self._done = False
        self.last_index = -1
        self.decoded = 0
        self.size_px: tuple[int, int] | None = None

    def advance_to(self, frame_index: int) -> None:
        """Decode frames up to and including ``frame_index`` (or the end)."""
        while not self._done and self.last_index < frame_index:
            try:
                index, image = next(self._frames)
            except StopIteration:
                self._done = True
                return
            self.last_index = index
            self.decoded += 1
            if self.size_px is None:
                self.size_px = (int(image.shape[1]), int(image.shape[0]))
            self._buffer[index] = image
            while len(self._buffer) > self._keep:
                self._buffer.popitem(last=False)
            if self._on_frame is not None:
                self._on_frame(index, image)

    def get(self, frame_index: int) -> np.ndarray | None:
        """The frame ``frame_index`` if decoded and still kept."""
        self.advance_to(frame_index)
        return self._buffer.get(frame_index)

    def finish(self) -> None:
        """Decode the remaining frames (so the video shows them all)."""
        self.advance_to(2**62)


class AnnotatedOutput:
    """The replay's annotated MP4: each frame drawn with the replay's state at that time."""

    def __init__(self, path: Path, fps: float) -> None:
        self.writer = AnnotatedVideoWriter(path, fps)
        self.annotation: Annotation = (FollowState.IDLE, None, None, VelocityCommand.zero(), 0.0)
        self.enabled = True

    def write(self, _index: int, image: np.ndarray) -> None:
        """Draw the current annotation on ``image`` and append it."""
        if not self.enabled:
            return
        state, box, score, command, t_s = self.annotation
        self.writer.write(annotate_frame(image, state, box, score, command, t_s))

    def close(self) -> None:
        """Finish the file."""
        self.writer.close()
