"""Offline replay of flights: recorded flights, flights from other ground stations
(a ``.tlog`` plus a video) and tracking sequences. See docs/replay.md.

``run_replay`` picks the source kind, runs it and writes ``summary.json``. Every kind runs
the live app's own pipeline step (``follow.pipeline.step.FollowStep``) on its inputs.
"""

from __future__ import annotations

from follow.replay.errors import ReplayError
from follow.replay.run import SourceKind, run_replay, source_kind
from follow.replay.setup import ReplaySettings

__all__ = [
    "ReplayError",
    "ReplaySettings",
    "SourceKind",
    "run_replay",
    "source_kind",
]
