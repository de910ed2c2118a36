"""How the OpenMP threads of torch wait between operations, set before torch loads.

A companion computer shares its cores between inference, capture and the control loop.
libgomp's default lets an idle OpenMP thread spin for about 300,000 pause instructions
before it sleeps: beside other work that spinning starves the control loop (a 189 ms
setpoint gap with two busy processes beside the app, docs/tracker.md). ``PASSIVE``
alone sleeps at once, and every one of the ~30 operations of a frame then pays a
thread wake-up. A short bounded spin (``GOMP_SPINCOUNT`` 10,000, well under a
millisecond) keeps the threads awake between the operations of one frame and asleep
between frames. A user's own ``OMP_WAIT_POLICY`` or ``GOMP_SPINCOUNT`` is left alone.
"""

from __future__ import annotations

import os
from collections.abc import MutableMapping

__all__ = ["OPENMP_DEFAULTS", "apply_openmp_defaults", "openmp_settings"]

OPENMP_DEFAULTS = {"OMP_WAIT_POLICY": "PASSIVE", "GOMP_SPINCOUNT": "10000"}


def apply_openmp_defaults(environ: MutableMapping[str, str] | None = None) -> None:
    """Set :data:`OPENMP_DEFAULTS` unless either variable is already set (before torch)."""
    env = os.environ if environ is None else environ
    if any(name in env for name in OPENMP_DEFAULTS):
        return
    env.update(OPENMP_DEFAULTS)


def openmp_settings() -> dict[str, str]:
    """The two variables as this process has them, ``default`` where unset (for reports)."""
    return {name.lower(): os.environ.get(name, "default") for name in OPENMP_DEFAULTS}
