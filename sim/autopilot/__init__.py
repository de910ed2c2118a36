"""A PX4-like MAVLink autopilot (pymavlink) flying the sim multicopter.

``SimVehicle`` runs in-process for tests; ``follow sim-vehicle`` runs it standalone.
MAVSDK, a ground station or MAVProxy cannot tell it from PX4 SITL for what they use:
discovery, modes, commands, parameters, telemetry streams and offboard setpoints.
``AutopilotConfig(autopilot="ardupilot")`` gives it ArduCopter's personality instead
(``sim.autopilot.ardupilot``). ``AutopilotConfig(gimbal=GimbalConfig(enabled=True))`` adds
a stabilised camera gimbal managed over MAVLink Gimbal Protocol v2 (``sim.autopilot.gimbal``).
"""

from sim.autopilot.commander import Commander, MavResult, OffboardSetpoint
from sim.autopilot.config import DEFAULT_STREAM_RATES_HZ, AutopilotConfig, AutopilotConfigError
from sim.autopilot.gimbal import (
    Gimbal,
    GimbalAttitude,
    GimbalConfig,
    GimbalConfigError,
    GimbalControl,
    GimbalTarget,
)
from sim.autopilot.modes import LandedState, Px4Mode
from sim.autopilot.params import ParamError, ParamStore
from sim.autopilot.scheduler import PeriodicScheduler, RateStats
from sim.autopilot.telemetry import GIMBAL_DEVICE_COMPID, GIMBAL_DEVICE_ID
from sim.autopilot.vehicle import (
    CommandRecord,
    SetpointRecord,
    SimVehicle,
    SimVehicleError,
    VehicleTruth,
    read_command_log,
    read_setpoint_log,
)

__all__ = [
    "DEFAULT_STREAM_RATES_HZ",
    "GIMBAL_DEVICE_COMPID",
    "GIMBAL_DEVICE_ID",
    "AutopilotConfig",
    "AutopilotConfigError",
    "CommandRecord",
    "Commander",
    "Gimbal",
    "GimbalAttitude",
    "GimbalConfig",
    "GimbalConfigError",
    "GimbalControl",
    "GimbalTarget",
    "LandedState",
    "MavResult",
    "OffboardSetpoint",
    "ParamError",
    "ParamStore",
    "PeriodicScheduler",
    "Px4Mode",
    "RateStats",
    "SetpointRecord",
    "SimVehicle",
    "SimVehicleError",
    "VehicleTruth",
    "read_command_log",
    "read_setpoint_log",
]
