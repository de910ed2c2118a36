"""Which kind of source a replay reads, and the one entry point that runs it."""

from __future__ import annotations

from collections.abc import Sequence
from enum import Enum
from pathlib import Path
from typing import Any

from follow.outputs.report import write_summary
from follow.replay.errors import ReplayError
from follow.replay.setup import ReplaySettings, load_replay_config

__all__ = ["SourceKind", "run_replay", "source_kind"]


class SourceKind(str, Enum):
    """What a replay reads."""

    RECORDING = "recording"  # a folder written by the flight recorder
    SEQUENCE = "sequence"  # img/ + groundtruth.txt: tracker only
    EXTERNAL = "external"  # --video V --tlog T from another ground station


def source_kind(source: Path | None, video: Path | None, tlog: Path | None) -> SourceKind:
    """The kind of ``source`` (or of ``--video``/``--tlog``); ``ReplayError`` if none fits."""
    if video is not None or tlog is not None:
        if video is None or tlog is None:
            raise ReplayError("--video and --tlog go together")
        if source is not None:
            raise ReplayError("give either SOURCE or --video/--tlog, not both")
        return SourceKind.EXTERNAL
    if source is None:
        raise ReplayError("nothing to replay: give SOURCE or --video V --tlog T")
    if not source.is_dir():
        raise ReplayError(f"{source}: not a folder")
    if (source / "recording.json").exists() or (source / "frames.csv").exists():
        return SourceKind.RECORDING
    if (source / "img").is_dir() and any(
        (source / name).is_file() for name in ("groundtruth.txt", "groundtruth_rect.txt")
    ):
        return SourceKind.SEQUENCE
    raise ReplayError(
        f"{source}: neither a recording (recording.json, frames.csv) nor a tracking "
        "sequence (img/ and groundtruth.txt)"
    )


def run_replay(
    out_dir: Path,
    settings: ReplaySettings,
    source: Path | None = None,
    config: Path | None = None,
    overrides: Sequence[str] = (),
    video: Path | None = None,
    tlog: Path | None = None,
) -> dict[str, Any]:
    """Run one replay into ``out_dir`` and write ``summary.json``; the summary.

    Raises ``ReplayError`` (bad source or options) or ``follow.config.ConfigError``.
    """
    kind = source_kind(source, video, tlog)
    if kind == SourceKind.RECORDING:
        from follow.replay.flight import replay_recording

        assert source is not None
        app_config = load_replay_config(source / "config.yaml", config, overrides)
        summary = replay_recording(source, out_dir, app_config, settings)
    elif kind == SourceKind.SEQUENCE:
        from follow.replay.sequence import replay_sequence

        assert source is not None
        summary = replay_sequence(source, out_dir, settings)
    else:
        from follow.replay.external import replay_external

        assert video is not None and tlog is not None
        app_config = load_replay_config(None, config, overrides)
        summary = replay_external(video, tlog, out_dir, app_config, settings)
    summary["overrides"] = list(overrides)
    write_summary(out_dir / "summary.json", summary)
    return summary
