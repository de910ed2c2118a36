"""``AppConfig``: every section of the app's config in one frozen model."""

from __future__ import annotations

from pydantic import Field, model_validator

from follow.config._base import Section
from follow.config.camera import CameraConfig
from follow.config.controller import ControllerConfig
from follow.config.estimator import EstimatorConfig
from follow.config.flight import FlightConfig
from follow.config.gcs_camera import GcsCameraConfig
from follow.config.gimbal import GimbalConfig
from follow.config.mqtt import MqttConfig
from follow.config.recorder import RecorderConfig
from follow.config.safety import SafetyConfig
from follow.config.sim import SimConfig
from follow.config.source import SimSourceConfig, SourceConfig
from follow.config.tracker import OracleTrackerConfig, TrackerBackendConfig
from follow.config.ui import UiConfig

__all__ = ["AppConfig"]


class AppConfig(Section):
    """The whole config of ``follow run``; the defaults fly the sim."""

    version: int = Field(default=1, ge=1, le=1, description="Config schema version.")
    vehicle_id: str = Field(
        default="sim1",
        min_length=1,
        max_length=64,
        pattern=r"^[A-Za-z0-9_\-]+$",
        description="Vehicle name used in MQTT topics and recordings.",
    )
    source: SourceConfig = Field(
        default_factory=SimSourceConfig, description="Where frames come from (by type)."
    )
    tracker: TrackerBackendConfig = Field(
        default_factory=OracleTrackerConfig, description="Which tracker runs (by type)."
    )
    camera: CameraConfig = Field(default_factory=CameraConfig, description="The camera model.")
    estimator: EstimatorConfig = Field(
        default_factory=EstimatorConfig, description="Box to target estimate."
    )
    controller: ControllerConfig = Field(
        default_factory=ControllerConfig, description="Visual servoing PID."
    )
    gimbal: GimbalConfig = Field(
        default_factory=GimbalConfig, description="Pointing the vehicle's gimbal."
    )
    safety: SafetyConfig = Field(default_factory=SafetyConfig, description="Envelope and timeouts.")
    flight: FlightConfig = Field(default_factory=FlightConfig, description="Autopilot link.")
    mqtt: MqttConfig = Field(default_factory=MqttConfig, description="Operator link.")
    sim: SimConfig = Field(default_factory=SimConfig, description="The synthetic world.")
    recorder: RecorderConfig = Field(default_factory=RecorderConfig, description="Recording.")
    gcs_camera: GcsCameraConfig = Field(
        default_factory=GcsCameraConfig, description="MAVLink camera for a ground station."
    )
    ui: UiConfig = Field(default_factory=UiConfig, description="The operator page.")

    @model_validator(mode="after")
    def _consistent(self) -> AppConfig:
        if self.tracker.type == "oracle" and self.source.type != "sim":
            raise ValueError("tracker.type: the oracle tracker needs the sim source (source: sim)")
        if self.camera.from_scenario and self.source.type != "sim":
            raise ValueError("camera.from_scenario: needs the sim source (source.type: sim)")
        if self.flight.allow_takeoff and not self.flight.allow_arm:
            raise ValueError("flight.allow_takeoff: needs flight.allow_arm")
        if self.gimbal.enabled and self.controller.vertical_mode == "centre":
            raise ValueError(
                "gimbal.enabled: the gimbal centres the target vertically; "
                "controller.vertical_mode centre would too (use height)"
            )
        band = self.safety
        if not band.min_height_m <= self.controller.follow_height_m <= band.max_height_m:
            raise ValueError(
                "controller.follow_height_m: must lie within safety.min_height_m..max_height_m"
            )
        if self.controller.follow_distance_m >= band.max_target_distance_m:
            raise ValueError(
                "controller.follow_distance_m: must be below safety.max_target_distance_m"
            )
        return self

    def effective_estimator(self, lost_score: float | None) -> EstimatorConfig:
        """The estimator settings the run uses: a frame below the tracker's ``lost_score``
        (``follow.tracking.backends.lost_score_of``) is a low frame (see
        ``tracker.lost_after_frames``) and never steers, whatever ``estimator.min_score``
        says."""
        if lost_score is None or lost_score <= self.estimator.min_score:
            return self.estimator
        return self.estimator.model_copy(update={"min_score": float(lost_score)})

    def effective_safety(self, lost_score: float | None) -> SafetyConfig:
        """The safety settings the run uses: a low frame (below the tracker's
        ``lost_score``) never counts as a confident frame for engaging or regaining the
        target."""
        if lost_score is None or lost_score <= self.safety.confirm_min_score:
            return self.safety
        return self.safety.model_copy(update={"confirm_min_score": float(lost_score)})
