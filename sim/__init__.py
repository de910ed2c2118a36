"""The synthetic world that stands in for a camera and an autopilot.

Imports numpy, cv2, pymavlink and the app's pure camera model (``follow.core.geometry``) only.
"""
