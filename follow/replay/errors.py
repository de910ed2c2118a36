"""Errors of the replay package."""

from __future__ import annotations

__all__ = ["ReplayError"]


class ReplayError(Exception):
    """A replay cannot start: a bad source, a missing option, an unusable tracker."""
