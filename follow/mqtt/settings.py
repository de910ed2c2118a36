"""Connection settings of the MQTT link (a plain value; built from the app config)."""

from __future__ import annotations

import os
import random
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from follow.mqtt.commands import DEFAULT_MAX_PAYLOAD_BYTES, DEFAULT_STALE_COMMAND_S
from follow.mqtt.errors import MqttLinkError
from follow.mqtt.signing import KeyFileError, read_key_file

if TYPE_CHECKING:
    from follow.config import MqttConfig

__all__ = ["MqttSettings", "backoff_delay_s"]


@dataclass(frozen=True)
class MqttSettings:
    """Where the broker is, who we are, and the link's limits.

    TLS is used when ``tls_enabled`` or ``tls_ca`` is set (no CA: the system store);
    ``tls_cert``/``tls_key`` add a client certificate. Backoff after a lost or refused
    connection grows from ``backoff_initial_s`` by doubling up to ``backoff_max_s``,
    each delay scaled by a random factor in ``[1 - backoff_jitter, 1]``.
    """

    host: str = "127.0.0.1"
    port: int = 1883
    prefix: str = "siamfollow"
    vehicle_id: str = "drone1"
    username: str | None = None
    password: str | None = None
    tls_ca: str | None = None
    tls_cert: str | None = None
    tls_key: str | None = None
    tls_enabled: bool = False
    tls_insecure: bool = False
    client_id: str | None = None
    keepalive_s: int = 10
    connect_timeout_s: float = 5.0
    backoff_initial_s: float = 0.5
    backoff_max_s: float = 30.0
    backoff_jitter: float = 0.5
    max_payload_bytes: int = DEFAULT_MAX_PAYLOAD_BYTES
    stale_command_s: float = DEFAULT_STALE_COMMAND_S
    command_key: bytes | None = field(default=None, repr=False)  # signed commands when set
    command_max_age_s: float = 5.0
    preview_hz: float = 1.0
    state_hz: float = 2.0

    def __post_init__(self) -> None:
        if not 0 < self.port < 65536:
            raise ValueError(f"port must be 1..65535, got {self.port}")
        if self.backoff_initial_s <= 0 or self.backoff_max_s < self.backoff_initial_s:
            raise ValueError("need 0 < backoff_initial_s <= backoff_max_s")
        if not 0.0 <= self.backoff_jitter < 1.0:
            raise ValueError("backoff_jitter must be in [0, 1)")
        if (self.tls_cert is None) != (self.tls_key is None):
            raise ValueError("tls_cert and tls_key go together")
        if self.max_payload_bytes <= 0 or self.stale_command_s <= 0:
            raise ValueError("max_payload_bytes and stale_command_s must be > 0")
        if self.preview_hz < 0 or self.state_hz <= 0:
            raise ValueError("preview_hz must be >= 0 and state_hz > 0")

    @property
    def use_tls(self) -> bool:
        """Whether the connection is TLS."""
        return self.tls_enabled or self.tls_ca is not None

    @classmethod
    def from_config(cls, config: MqttConfig, vehicle_id: str) -> MqttSettings:
        """Build from the app's ``mqtt`` config section and its ``vehicle_id``.

        A ``password_env`` is read from the environment here; a missing variable is an
        ``MqttLinkError`` that names it.
        """
        password = config.password
        if config.password_env is not None:
            password = os.environ.get(config.password_env)
            if password is None:
                raise MqttLinkError(
                    f"mqtt.password_env: environment variable {config.password_env} is not set"
                )
        tls = config.tls

        def path_or_none(path: object) -> str | None:
            return None if path is None else str(path)

        return cls(
            host=config.host,
            port=config.port,
            prefix=config.prefix,
            vehicle_id=vehicle_id,
            username=config.username,
            password=password,
            tls_ca=path_or_none(tls.ca_file),
            tls_cert=path_or_none(tls.cert_file),
            tls_key=path_or_none(tls.key_file),
            tls_enabled=tls.enabled,
            tls_insecure=tls.insecure,
            client_id=config.client_id or f"{config.prefix.replace('/', '-')}-{vehicle_id}",
            keepalive_s=config.keepalive_s,
            backoff_initial_s=config.reconnect_min_s,
            backoff_max_s=config.reconnect_max_s,
            max_payload_bytes=config.max_payload_bytes,
            stale_command_s=config.stale_command_s,
            command_key=_command_key(config),
            command_max_age_s=config.command_max_age_s,
            preview_hz=config.preview_hz,
            state_hz=config.state_hz,
        )


def _command_key(config: MqttConfig) -> bytes | None:
    """The signing key of ``mqtt.command_key_file``; a bad file is an ``MqttLinkError``."""
    if config.command_key_file is None:
        return None
    try:
        return read_key_file(config.command_key_file)
    except KeyFileError as exc:
        raise MqttLinkError(f"mqtt.command_key_file: {exc}") from exc


def backoff_delay_s(settings: MqttSettings, attempt: int, rng: random.Random) -> float:
    """The wait before reconnect attempt ``attempt`` (0 = the first retry)."""
    base = min(settings.backoff_max_s, settings.backoff_initial_s * (2.0 ** min(attempt, 30)))
    return base * rng.uniform(1.0 - settings.backoff_jitter, 1.0)
