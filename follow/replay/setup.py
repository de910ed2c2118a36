"""What every replay needs before its first tick: the config, the camera model, settings."""

from __future__ import annotations

import logging
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from follow.config import REPO_ROOT, AppConfig, load_config
from follow.core.geometry import CameraModel
from follow.replay.errors import ReplayError

__all__ = ["ReplaySettings", "camera_for", "load_replay_config"]

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ReplaySettings:
    """How a replay runs (the command line's part, beside the config)."""

    tracker: str = "recorded"  # recorded, siamapn, untrained, mil, kcf, csrt
    weights: Path | None = None
    device: str = "cpu"
    write_video: bool = True
    progress: bool = True
    max_frames: int | None = None  # tracker-only replay: frames from the first annotated one
    time_offset_s: float = 0.0  # --video/--tlog: tlog time of the video's first frame
    init_box_xywh_px: tuple[float, float, float, float] | None = None


def load_replay_config(
    snapshot: Path | None, config: Path | None, overrides: Iterable[str]
) -> AppConfig:
    """``config`` if given, else the recording's snapshot, with ``--set`` overrides on top.

    Raises ``follow.config.ConfigError`` for a bad file or override (the CLI exits 2).
    """
    path = config if config is not None else snapshot
    if path is not None and not path.is_file():
        raise ReplayError(f"{path}: no such config file")
    return load_config(path, list(overrides))


def _scenario_path(configured: Path) -> Path:
    """The configured scenario, or the shipped one of the same name (a snapshot taken on
    another machine names that machine's path)."""
    if configured.is_file():
        return configured
    shipped = REPO_ROOT / "configs" / "scenarios" / configured.name
    if shipped.is_file():
        _log.info("scenario %s not found; using %s", configured, shipped)
        return shipped
    raise ReplayError(f"scenario {configured} not found (needed for camera.from_scenario)")


def camera_for(config: AppConfig) -> CameraModel:
    """The camera model the live app built: the scenario's or the configured one."""
    if not config.camera.from_scenario:
        return config.camera.model()
    from sim.scenario import ScenarioError, load_scenario

    try:
        scenario = load_scenario(_scenario_path(Path(config.sim.scenario)))
    except ScenarioError as exc:
        raise ReplayError(str(exc)) from exc
    return scenario.camera_model()
