"""Errors of the MQTT link."""

from __future__ import annotations

__all__ = ["MqttLinkError"]


class MqttLinkError(Exception):
    """The MQTT link was misused or cannot work (bad settings, re-entry)."""
