"""Image-space single-object tracking: the SiamAPN model, checkpoints and the tracker.

Knows nothing of drones, asyncio or MAVLink.
"""

from tracker.checkpoint import load_siamapn, save_checkpoint
from tracker.config import Precision, TrackerConfig
from tracker.errors import CheckpointError, TrackerError
from tracker.models import HeadOutputs, SiamAPN, SiamAPNConfig, TemplateFeatures, build_siamapn
from tracker.siamapn_tracker import NotInitialisedError, SiamAPNTracker, TrackerState
from tracker.types import Tracker, TrackResult

__all__ = [
    "CheckpointError",
    "HeadOutputs",
    "NotInitialisedError",
    "Precision",
    "SiamAPN",
    "SiamAPNConfig",
    "SiamAPNTracker",
    "TemplateFeatures",
    "TrackResult",
    "Tracker",
    "TrackerConfig",
    "TrackerError",
    "TrackerState",
    "build_siamapn",
    "load_siamapn",
    "save_checkpoint",
]
