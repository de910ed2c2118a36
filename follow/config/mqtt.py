"""The MQTT section: broker, topics, credentials, TLS and the bounds on commands."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field, model_validator

from follow.config._base import Section

__all__ = ["MqttConfig", "MqttTlsConfig"]


class MqttTlsConfig(Section):
    """TLS to the broker (paths relative: against the config file's folder)."""

    enabled: bool = Field(default=False, description="Use TLS.")
    ca_file: Path | None = Field(default=None, description="CA bundle; null: the system store.")
    cert_file: Path | None = Field(default=None, description="Client certificate (PEM).")
    key_file: Path | None = Field(default=None, description="Client private key (PEM).")
    insecure: bool = Field(default=False, description="Skip the hostname check (testing only).")

    @model_validator(mode="after")
    def _pair(self) -> MqttTlsConfig:
        if (self.cert_file is None) != (self.key_file is None):
            raise ValueError("key_file: cert_file and key_file go together")
        return self


class MqttConfig(Section):
    """The operator link over MQTT (topics under ``<prefix>/<vehicle_id>/``)."""

    enabled: bool = Field(default=True, description="Connect to the broker.")
    host: str = Field(default="127.0.0.1", min_length=1, description="Broker host name or address.")
    port: int = Field(default=1883, ge=1, le=65535, description="Broker TCP port.")
    prefix: str = Field(
        default="siamfollow",
        min_length=1,
        max_length=64,
        pattern=r"^[A-Za-z0-9_\-/]+$",
        description="Topic prefix (no wildcards).",
    )
    client_id: str | None = Field(
        default=None, max_length=64, description="MQTT client id; null: '<prefix>-<vehicle_id>'."
    )
    username: str | None = Field(default=None, description="Broker user name.")
    password: str | None = Field(
        default=None, repr=False, description="Broker password (prefer password_env)."
    )
    password_env: str | None = Field(
        default=None, min_length=1, description="Environment variable holding the broker password."
    )
    tls: MqttTlsConfig = Field(default_factory=MqttTlsConfig, description="TLS settings.")
    keepalive_s: int = Field(default=10, ge=2, le=600, description="MQTT keep-alive interval (s).")
    reconnect_min_s: float = Field(
        default=0.5, gt=0.0, le=60.0, description="First reconnect wait, doubling (s)."
    )
    reconnect_max_s: float = Field(
        default=10.0, gt=0.0, le=600.0, description="Longest reconnect wait (s)."
    )
    on_broker_lost: Literal["keep_following", "hold"] = Field(
        default="keep_following", description="What following does while the broker is unreachable."
    )
    state_hz: float = Field(
        default=2.0, ge=2.0, le=50.0, description="Rate of the retained state (Hz)."
    )
    preview_hz: float = Field(
        default=1.0, ge=0.0, le=10.0, description="Rate of preview JPEGs (Hz); 0 turns them off."
    )
    preview_width_px: int = Field(
        default=320, ge=32, le=1920, description="Preview image width (px)."
    )
    preview_jpeg_quality: int = Field(default=60, ge=10, le=95, description="Preview JPEG quality.")
    max_payload_bytes: int = Field(
        default=4096,
        ge=128,
        le=1_000_000,
        description="Commands larger than this are rejected (bytes).",
    )
    stale_command_s: float = Field(
        default=2.0,
        gt=0.0,
        le=60.0,
        description="Commands whose frame_ts is older are rejected (s).",
    )

    command_key_file: Path | None = Field(
        default=None,
        description="File holding the shared HMAC-SHA256 key (at least 32 bytes): when set, "
        "every command must be signed (docs/mqtt.md); relative: against the config file's "
        "folder.",
    )
    command_max_age_s: float = Field(
        default=5.0,
        gt=0.0,
        le=300.0,
        description="A signed command whose timestamp is further than this from now is "
        "refused (s); nonces are remembered for twice as long.",
    )

    @model_validator(mode="after")
    def _ordered(self) -> MqttConfig:
        if self.reconnect_max_s < self.reconnect_min_s:
            raise ValueError("reconnect_max_s: must not be below reconnect_min_s")
        if self.password is not None and self.password_env is not None:
            raise ValueError("password_env: give password or password_env, not both")
        return self
