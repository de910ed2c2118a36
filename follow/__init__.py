"""siamfollow: the follow-me application (config, pipeline, safety, links, recording, replay).

Kept free of heavy imports so that ``follow.core.geometry`` can be used by ``sim/`` cheaply.
"""

__version__ = "0.1.0"
