"""Offline replay of flights: recorded flights, flights from other ground stations
(a ``.tlog`` plus a video) and tracking sequences. See docs/replay.md.

``run_replay`` picks the source kind, runs it and writes ``summary.json``.
"""

from __future__ import annotations

from follow.replay.errors import ReplayError
from follow.replay.pipeline import ReplayPipeline, TickOutput
from follow.replay.run import SourceKind, run_replay, source_kind
from follow.replay.setup import ReplaySettings

__all__ = [
    "ReplayError",
    "ReplayPipeline",
    "ReplaySettings",
    "SourceKind",
    "TickOutput",
    "run_replay",
    "source_kind",
]
