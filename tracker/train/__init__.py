"""Training SiamAPN: labels, losses, data readers, the pair sampler and the training loop.

Follows the official code's label assignment and losses (see docs/training.md).
"""
