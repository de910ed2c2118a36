"""Untrained SiamAPN weights with valid anchors, for demos and benchmarks without weights."""

from __future__ import annotations

import torch
from torch import nn

from tracker.models import SiamAPN, build_siamapn

__all__ = ["untrained_with_valid_anchors"]


def untrained_with_valid_anchors(seed: int = 0) -> SiamAPN:
    """Random SiamAPN rescaled so that ``D`` is positive (anchors ~63 px) and ``loc`` small.

    Untrained weights give arbitrary (often negative) anchor sizes; this makes boxes and
    the tracker's arithmetic look like those of a trained model for speed and agreement
    measurements. It is not a tracker of anything.
    """
    with torch.random.fork_rng():
        torch.manual_seed(seed)
        model = build_siamapn().eval()
        with torch.no_grad():
            z = torch.rand(1, 3, 127, 127) * 255
            x = torch.rand(1, 3, 287, 287) * 255
            out = model.track(x, model.template(z))
            shape_head, loc_head = model.grader.conv_shape[3], model.new.convloc[6]
            assert isinstance(shape_head, nn.Conv2d) and isinstance(loc_head, nn.Conv2d)
            shape_head.weight.mul_(0.03 / float(out.shape.std()))
            assert shape_head.bias is not None
            shape_head.bias.fill_(0.22)
            loc_head.weight.mul_(0.15 / float(out.loc.std()))
    return model
