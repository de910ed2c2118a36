"""One replayed tick beside what was recorded, and how they are written to ``replay.jsonl``."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from follow.core.types import (
    FollowState,
    GimbalCommand,
    TargetEstimate,
    Telemetry,
    VelocityCommand,
)
from follow.pipeline.step import TickOutput
from follow.recording.jsonable import to_jsonable
from follow.replay.records import command_to_dict

__all__ = ["RecordedTick", "ReplayRow", "ReplayRowWriter"]


@dataclass(frozen=True)
class RecordedTick:
    """What the live app recorded for a tick (the reference of the diff)."""

    command: VelocityCommand
    safe_command: VelocityCommand
    state: FollowState
    sending: bool
    score: float | None
    estimate: TargetEstimate | None
    gimbal_command: GimbalCommand | None = None  # None: not pointed (or not recorded)


@dataclass(frozen=True)
class ReplayRow:
    """One tick: its inputs' key facts, the replayed outputs and the recorded ones."""

    index: int
    t_s: float  # on the source's clock
    t_rel_s: float  # since the first tick
    dt_s: float
    frame_index: int  # the tracker result's frame consumed in this tick, or -1
    camera_frame_index: int | None  # the newest camera frame at this tick
    telemetry: Telemetry
    replayed: TickOutput
    recorded: RecordedTick | None

    @property
    def state_differs(self) -> bool:
        """True when a recorded state exists and the replayed one is not the same."""
        return self.recorded is not None and self.recorded.state != self.replayed.state

    def to_json(self) -> dict[str, Any]:
        """The ``replay.jsonl`` line of this tick."""
        out = self.replayed
        est = out.live_estimate
        line: dict[str, Any] = {
            "tick": self.index,
            "t_s": self.t_s,
            "t_rel_s": self.t_rel_s,
            "dt_s": self.dt_s,
            "frame_index": self.frame_index,
            "camera_frame_index": self.camera_frame_index,
            "vehicle": {
                "north_m": self.telemetry.north_m,
                "east_m": self.telemetry.east_m,
                "height_m": self.telemetry.height_m,
                "yaw_deg": self.telemetry.yaw_deg,
                "flight_mode": self.telemetry.flight_mode.value,
            },
            "replayed": {
                "command": command_to_dict(out.command),
                "safe_command": command_to_dict(out.safe_command),
                "state": out.state.value,
                "sending": out.sending,
                "box_xywh_px": list(out.track.box_xywh) if out.track else None,
                "score": out.track.score if out.track else None,
                "lost": out.track.lost if out.track else None,
                "range_m": est.range_m if est else None,
                "bearing_body_deg": est.bearing_body_deg if est else None,
                "actions": list(out.action_names),
                "gimbal_command": out.gimbal_command,
            },
            "recorded": None,
        }
        rec = self.recorded
        if rec is not None:
            line["recorded"] = {
                "command": command_to_dict(rec.command),
                "safe_command": command_to_dict(rec.safe_command),
                "state": rec.state.value,
                "sending": rec.sending,
                "score": rec.score,
                "gimbal_command": rec.gimbal_command,
            }
            line["state_differs"] = self.state_differs
        jsonable: dict[str, Any] = to_jsonable(line)
        return jsonable


class ReplayRowWriter:
    """Appends rows to ``replay.jsonl`` as they are produced (one JSON object a line)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        path.parent.mkdir(parents=True, exist_ok=True)
        self._file: IO[str] = open(path, "w", encoding="utf-8")  # noqa: SIM115
        self.rows = 0

    def write(self, row: ReplayRow) -> None:
        """Write one row."""
        self._file.write(json.dumps(row.to_json(), allow_nan=False) + "\n")
        self.rows += 1

    def close(self) -> None:
        """Close the file."""
        self._file.close()
