"""The sim section: which scenario, and whether to run the sim vehicle in-process."""

from __future__ import annotations

from pathlib import Path

from pydantic import Field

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
        description="PX4 parameters the sim vehicle starts with (e.g. MPC_XY_VEL_MAX: 16 "
        "for a fast target); unknown names are refused by the vehicle.",
    )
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
