"""The shipped SiamAPN checkpoint: the one place that says which file it is and where.

Every entry point (``follow track``, ``follow eval --tracker siamapn``, ``follow bench
tracker``, ``follow replay``, the app's ``tracker.weights``) uses :func:`resolve_weights`,
so an omitted ``--weights`` means the shipped checkpoint, never random weights. Random
weights (valid anchors, tracking nothing) need the explicit word ``random``.

The file is ``weights/siamapn-mobile.pt`` (SiamAPN on NanoTrack v2's backbone, trained on
real crops; docs/model-card.md) of the checkout (beside the ``tracker`` package),
or of an installed package's data files (``<prefix>/share/siamfollow/weights/``, the
same two places as ``follow.core.data_files``). A missing file is a
:class:`WeightsNotFoundError` that names the path and the way out, never a silent
fallback.
"""

from __future__ import annotations

import functools
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tracker.errors import CheckpointError

if TYPE_CHECKING:
    from tracker.models import SiamAPN

__all__ = [
    "RANDOM_WEIGHTS",
    "SHIPPED_WEIGHTS",
    "WeightsNotFoundError",
    "inference_defaults",
    "load_weights",
    "resolve_weights",
    "shipped_weights_path",
]

SHIPPED_WEIGHTS = "siamapn-mobile.pt"
RANDOM_WEIGHTS = "random"
_CHECKOUT_WEIGHTS = Path(__file__).resolve().parents[1] / "weights"
_WEIGHTS_DIR = (
    _CHECKOUT_WEIGHTS
    if (_CHECKOUT_WEIGHTS / SHIPPED_WEIGHTS).is_file()
    else Path(sys.prefix) / "share" / "siamfollow" / "weights"
)


class WeightsNotFoundError(CheckpointError):
    """The weights file asked for (or the shipped one) is not there."""


def shipped_weights_path() -> Path:
    """Where the shipped checkpoint lives (``weights/siamapn-mobile.pt``; see the module doc)."""
    return _WEIGHTS_DIR / SHIPPED_WEIGHTS


def resolve_weights(weights: str | os.PathLike[str] | None) -> Path | None:
    """The file to load for ``weights``: None means the shipped checkpoint; ``"random"``
    gives None (the caller builds untrained weights); a missing file is an error."""
    if weights is not None and str(weights) == RANDOM_WEIGHTS:
        return None
    path = shipped_weights_path() if weights is None else Path(weights).expanduser()
    if not path.is_file():
        what = "the shipped SiamAPN checkpoint" if weights is None else "SiamAPN weights"
        raise WeightsNotFoundError(
            f"{path}: {what} not found (give --weights PATH, or --weights random for "
            "untrained weights that track nothing)"
        )
    return path


@functools.lru_cache(maxsize=16)
def _metadata_inference(path: str, mtime_ns: int) -> dict[str, Any]:
    from tracker.checkpoint import INFERENCE_KEY, extract_state_dict, load_checkpoint_file

    _, _, metadata = extract_state_dict(load_checkpoint_file(path))
    inference = metadata.get(INFERENCE_KEY)
    return dict(inference) if isinstance(inference, dict) else {}


def inference_defaults(weights: str | os.PathLike[str] | None) -> dict[str, Any]:
    """The tracker constants tuned with ``weights`` (``TrackerConfig`` field names), as
    :func:`load_weights` would attach them; empty for random weights or a file without."""
    path = resolve_weights(weights)
    if path is None:
        return {}
    return dict(_metadata_inference(str(path), path.stat().st_mtime_ns))


def load_weights(weights: str | os.PathLike[str] | None, device: str = "cpu") -> SiamAPN:
    """The SiamAPN model for ``weights`` (see :func:`resolve_weights`), in eval mode."""
    from tracker.checkpoint import load_siamapn
    from tracker.untrained import untrained_with_valid_anchors

    path = resolve_weights(weights)
    if path is None:
        return untrained_with_valid_anchors(seed=0).to(device)
    return load_siamapn(path, device)
