"""Image-space single-object tracking: the SiamAPN model, checkpoints and the tracker.

Knows nothing of drones, asyncio or MAVLink.
"""
