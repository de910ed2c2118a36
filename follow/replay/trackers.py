"""Trackers a replay can re-run on recorded frames: SiamAPN (trained or untrained) or an
OpenCV baseline from ``tracker.eval``. Each takes BGR images (``init(image, box)``,
``update(image)`` returning a ``TrackResult``-like value)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from follow.replay.errors import ReplayError

__all__ = ["IMAGE_TRACKERS", "build_image_tracker", "can_recentre", "recentre"]

IMAGE_TRACKERS = ("siamapn", "untrained", "mil", "kcf", "csrt")


def build_image_tracker(
    name: str,
    weights: Path | None = None,
    device: str = "cpu",
    lost_score: float | None = None,
    overrides: dict[str, Any] | None = None,
) -> Any:
    """A fresh tracker by name; ``siamapn`` runs ``weights`` (None: the shipped ones).

    SiamAPN's settings are the network's and its weights' (``TrackerConfig.for_model``),
    with ``lost_score`` where given, and ``overrides`` (``TrackerConfig`` fields: a
    replay of a SiamAPN flight passes the flight config's) over both.

    ``untrained`` is SiamAPN with ``tracker.untrained`` weights: it exercises the whole
    path (a demo, a test), it tracks nothing in particular.
    """
    if name in ("siamapn", "untrained"):
        import tracker

        if name == "siamapn":
            from tracker.weights import load_weights

            try:
                model = load_weights(weights, device=device)  # None: the shipped checkpoint
            except (OSError, tracker.CheckpointError) as exc:
                raise ReplayError(f"cannot load weights {weights}: {exc}") from exc
        else:
            from tracker.untrained import untrained_with_valid_anchors

            model = untrained_with_valid_anchors().to(device)
        fields: dict[str, Any] = {}
        if lost_score is not None:
            fields["lost_score_threshold"] = lost_score
        fields.update(overrides or {})
        config = tracker.TrackerConfig.for_model(model, **fields)
        return tracker.SiamAPNTracker(model, config, device=device)
    if name in ("mil", "kcf", "csrt"):
        from tracker.eval.baselines import ContribTrackerMissingError, OpenCVTracker

        try:
            return OpenCVTracker(name)
        except ContribTrackerMissingError as exc:
            raise ReplayError(str(exc)) from exc
    raise ReplayError(
        f"unknown tracker {name!r} (choose from recorded, {', '.join(IMAGE_TRACKERS)})"
    )


def can_recentre(tracker: Any) -> bool:
    """Whether ``tracker`` can be sent to search elsewhere (SiamAPN can)."""
    return callable(getattr(tracker, "recentre", None))


def recentre(tracker: Any, centre_xy_px: tuple[float, float]) -> None:
    """Make ``tracker`` search around ``centre_xy_px`` from its next frame on, as the live
    app's does for a lost target; a no-op for a tracker that cannot."""
    if can_recentre(tracker):
        tracker.recentre(centre_xy_px)
