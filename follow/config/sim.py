"""The sim section: which scenario, and whether to run the sim vehicle in-process."""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator

from follow.config._base import Section

__all__ = ["SimConfig"]


class SimConfig(Section):
    """The synthetic world standing in for camera and autopilot."""

    scenario: Path = Field(
        default=Path("scenarios/walking_person.yaml"),
        description="Scenario file (relative: against the config file's folder).",
    )
    run_vehicle: bool = Field(
        default=False, description="Start the sim autopilot in-process (flight.url must reach it)."
    )
    vehicle_in_process: bool = Field(
        default=False,
        description="Run the sim vehicle as threads of this process (tests read its truth) "
        "instead of a child process (`follow sim-vehicle`, like a SITL).",
    )
    vehicle_autopilot: Literal["px4", "ardupilot"] = Field(
        default="px4",
        description="The sim vehicle's personality: px4, or ardupilot (ArduCopter's modes, "
        "parameters and streams). The app itself tells them apart from the heartbeat.",
    )
    vehicle_setpoint_log: Path | None = Field(
        default=None,
        description="The sim vehicle appends every setpoint it receives to this CSV file.",
    )
    vehicle_rc_present: bool = Field(
        default=False,
        description="The sim vehicle has a pilot's RC link: manual modes (Position, "
        "Altitude, Stabilized) are accepted, so a pilot can take over in them.",
    )
    vehicle_command_log: Path | None = Field(
        default=None,
        description="The sim vehicle appends every command it receives to this CSV file.",
    )
    vehicle_params: dict[str, float] = Field(
        default_factory=dict,
        description="Parameters the sim vehicle starts with, by its personality's names "
        "(PX4: MPC_XY_VEL_MAX: 16 for a fast target; ArduCopter: GUID_TIMEOUT: 2); "
        "unknown names are refused by the vehicle.",
    )

    @field_validator("vehicle_params")
    @classmethod
    def _param_names_and_values(cls, params: dict[str, float]) -> dict[str, float]:
        for name, value in params.items():
            if not re.fullmatch(r"[A-Z][A-Z0-9_]{0,15}", name):
                raise ValueError(f"{name!r} is not a parameter name (A-Z, 0-9, _; <= 16)")
            if not math.isfinite(value) or abs(value) > 1e7:
                raise ValueError(f"{name}: {value} is not a finite value within +-1e7")
        return params

    api_port: int = Field(
        default=14540,
        ge=1024,
        le=65535,
        description="UDP port the sim vehicle sends its API link to.",
    )
    gcs_port: int | None = Field(
        default=None,
        ge=1024,
        le=65535,
        description="Optional ground-station link port; null: none.",
    )
    select_target: bool = Field(
        default=True,
        description="Select the scenario's target by itself (else wait for an operator).",
    )
