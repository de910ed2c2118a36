"""Exceptions of the tracker package."""

from __future__ import annotations

__all__ = ["CheckpointError", "TrackerError"]


class TrackerError(Exception):
    """Base class of errors raised by the tracker package."""


class CheckpointError(TrackerError):
    """A weights file could not be read or does not match the model; the message says why."""
