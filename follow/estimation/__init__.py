"""Estimation: from a tracked box to where the target is, and how much of a command the
vehicle flies (the speed ratio)."""
