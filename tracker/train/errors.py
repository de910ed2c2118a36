"""Exceptions raised by the training package."""

from __future__ import annotations

__all__ = ["DatasetError", "TrainConfigError", "TrainError"]


class TrainError(Exception):
    """Base class of every error raised by ``tracker.train``."""


class TrainConfigError(TrainError, ValueError):
    """A training config is invalid; the message names the file and the field."""


class DatasetError(TrainError):
    """A dataset folder or annotation file is missing or malformed."""
