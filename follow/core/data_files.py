"""Where the shipped data files live: the checkout, or an installed package's share folder.

A checkout (or an editable install) has ``configs/`` and ``weights/`` beside the
packages. A wheel installs them as data files under ``<prefix>/share/siamfollow/``
(``[tool.setuptools.data-files]`` in pyproject.toml), so ``follow run`` with no config
flies the embedded default from any folder. ``sim`` and ``follow`` look their files up
here; ``tracker.weights`` keeps the same two places for the checkpoint (the tracker
package imports nothing of ``follow``).
"""

from __future__ import annotations

import sys
from pathlib import Path

__all__ = ["CHECKOUT_ROOT", "INSTALLED_ROOT", "data_root"]

CHECKOUT_ROOT = Path(__file__).resolve().parents[2]
INSTALLED_ROOT = Path(sys.prefix) / "share" / "siamfollow"


def data_root() -> Path:
    """The folder holding ``configs/`` (and ``weights/``): the checkout when there is one."""
    if (CHECKOUT_ROOT / "configs" / "sim.yaml").is_file():
        return CHECKOUT_ROOT
    return INSTALLED_ROOT
