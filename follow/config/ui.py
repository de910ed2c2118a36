"""The ui section: the operator page served by the app (docs/operator.md)."""

from __future__ import annotations

import ipaddress
from pathlib import Path

from pydantic import Field, model_validator

from follow.config._base import Section

__all__ = ["UiConfig", "is_loopback_host"]


def is_loopback_host(host: str) -> bool:
    """True for ``localhost`` and loopback addresses (127.0.0.0/8, ::1)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class UiConfig(Section):
    """The operator page: live annotated frames, state, and the operator's commands."""

    enabled: bool = Field(default=False, description="Serve the operator page.")
    host: str = Field(
        default="127.0.0.1",
        min_length=1,
        description="Address to bind. Anything but a loopback address needs token_file.",
    )
    port: int = Field(default=8080, ge=1, le=65535, description="TCP port of the page.")
    token_file: Path | None = Field(
        default=None,
        description="File holding the access token (at least 16 characters): when set, "
        "every request needs it (once in the URL as ?token=..., then a cookie); relative: "
        "against the config file's folder.",
    )
    allowed_hosts: list[str] = Field(
        default_factory=list,
        description="Extra Host header names the page answers to (beside the bind address, "
        "and localhost on loopback); a request naming any other host is refused.",
    )
    frame_hz: float = Field(default=5.0, gt=0.0, le=30.0, description="Live frame rate (Hz).")
    frame_width_px: int = Field(
        default=640, ge=64, le=1920, description="Width of the live frames (px)."
    )
    jpeg_quality: int = Field(default=70, ge=10, le=95, description="Live frame JPEG quality.")
    max_request_bytes: int = Field(
        default=4096, ge=256, le=65536, description="Larger request bodies are refused (bytes)."
    )
    control_idle_s: float = Field(
        default=30.0,
        gt=0.0,
        le=3600.0,
        description="An operator who holds control with no page open loses it after this "
        "long without a request (s).",
    )

    @model_validator(mode="after")
    def _token_off_loopback(self) -> UiConfig:
        if self.enabled and not is_loopback_host(self.host) and self.token_file is None:
            raise ValueError(
                f"token_file: required when ui.host ({self.host}) is not a loopback address"
            )
        return self
