"""The app's typed config: one frozen pydantic model per concern, loaded from YAML.

``load_config(path, overrides)`` returns an ``AppConfig`` or raises ``ConfigError``
naming the file (and YAML line), the dotted field and the reason. CLI handlers use
``load_config_or_exit`` (prints the error, exits 2) and ``add_config_arguments``.
"""

from __future__ import annotations

import argparse

from follow.config.app import AppConfig
from follow.config.camera import CameraConfig
from follow.config.controller import (
    ControllerConfig,
    LinearAxisConfig,
    PidGainsConfig,
    YawAxisConfig,
)
from follow.config.errors import ConfigError, ConfigIssue
from follow.config.estimator import EstimatorConfig
from follow.config.flight import FlightConfig
from follow.config.gcs_camera import GcsCameraConfig
from follow.config.gimbal import GimbalAxisConfig, GimbalConfig
from follow.config.loader import (
    DEFAULT_CONFIG_PATH,
    REPO_ROOT,
    config_digest,
    exit_on_config_error,
    load_config,
    load_config_or_exit,
    parse_override,
    with_value,
)
from follow.config.mqtt import MqttConfig, MqttTlsConfig
from follow.config.recorder import RecorderConfig
from follow.config.safety import SafetyConfig
from follow.config.sim import SimConfig
from follow.config.source import (
    FolderSourceConfig,
    OpenCVSourceConfig,
    SimSourceConfig,
    SourceConfig,
)
from follow.config.tracker import (
    NanoTrackTrackerConfig,
    OracleTrackerConfig,
    SiamAPNTrackerConfig,
    TrackerBackendConfig,
)
from follow.config.ui import UiConfig, is_loopback_host

__all__ = [
    "DEFAULT_CONFIG_PATH",
    "REPO_ROOT",
    "AppConfig",
    "CameraConfig",
    "ConfigError",
    "ConfigIssue",
    "ControllerConfig",
    "EstimatorConfig",
    "FlightConfig",
    "FolderSourceConfig",
    "GcsCameraConfig",
    "GimbalAxisConfig",
    "GimbalConfig",
    "LinearAxisConfig",
    "MqttConfig",
    "MqttTlsConfig",
    "NanoTrackTrackerConfig",
    "OpenCVSourceConfig",
    "OracleTrackerConfig",
    "PidGainsConfig",
    "RecorderConfig",
    "SafetyConfig",
    "SiamAPNTrackerConfig",
    "SimConfig",
    "SimSourceConfig",
    "SourceConfig",
    "TrackerBackendConfig",
    "UiConfig",
    "YawAxisConfig",
    "add_config_arguments",
    "config_digest",
    "exit_on_config_error",
    "is_loopback_host",
    "load_config",
    "load_config_or_exit",
    "parse_override",
    "with_value",
]


def add_config_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--config FILE`` and repeatable ``--set key=value`` to a sub-parser."""
    parser.add_argument(
        "--config", metavar="FILE", default=None, help="YAML config (default: configs/sim.yaml)"
    )
    parser.add_argument(
        "--set",
        dest="overrides",
        metavar="KEY=VALUE",
        action="append",
        default=[],
        help="override one config field, e.g. --set controller.follow_distance_m=6",
    )
