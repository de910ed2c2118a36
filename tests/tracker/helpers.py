"""Test helpers: SiamAPN weights shaped like trained ones, synthetic frames."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from tracker import SiamAPN, build_siamapn


def trained_like_model(seed: int = 0, anchor_side: float = 0.22) -> SiamAPN:
    """Random SiamAPN whose BN/GN layers have non-trivial statistics and whose APN map
    ``D`` is positive around ``anchor_side`` (anchors of about 2*143*anchor_side px), so
    anchors are valid and boxes are sensible."""
    gen = torch.Generator().manual_seed(seed)
    with torch.random.fork_rng():
        torch.manual_seed(seed)
        model = build_siamapn()
    with torch.no_grad():
        for module in model.modules():
            if isinstance(module, nn.BatchNorm2d):
                n = module.num_features
                module.running_mean.copy_(torch.randn(n, generator=gen) * 0.2)
                module.running_var.copy_(torch.rand(n, generator=gen) * 1.5 + 0.5)
                module.weight.copy_(torch.rand(n, generator=gen) * 0.4 + 0.8)
                module.bias.copy_(torch.randn(n, generator=gen) * 0.1)
                module.num_batches_tracked.fill_(1000)
            elif isinstance(module, nn.GroupNorm):
                n = module.num_channels
                module.weight.copy_(torch.rand(n, generator=gen) * 0.4 + 0.8)
                module.bias.copy_(torch.randn(n, generator=gen) * 0.1)
        model.eval()
        z = torch.rand(1, 3, 127, 127, generator=gen) * 255
        x = torch.rand(1, 3, 287, 287, generator=gen) * 255
        out = model.track(x, model.template(z))
        shape_head = model.grader.conv_shape[3]
        shape_head.weight.mul_(0.03 / float(out.shape.std()))
        shape_head.bias.fill_(anchor_side)
        loc_head = model.new.convloc[6]
        loc_head.weight.mul_(0.15 / float(out.loc.std()))
        for head in (model.new.cls1, model.new.cls2, model.new.cls3):
            head.weight.mul_(3.0)
    return model


def textured_frame(height: int, width: int, seed: int) -> np.ndarray:
    """A smooth random BGR uint8 image (so crops and resizes are not pure noise)."""
    rng = np.random.default_rng(seed)
    small = rng.integers(0, 256, (max(2, height // 16), max(2, width // 16), 3), dtype=np.uint8)
    return np.ascontiguousarray(cv2_resize(small, width, height))


def cv2_resize(img: np.ndarray, width: int, height: int) -> np.ndarray:
    """Bilinear resize to width x height."""
    import cv2

    return cv2.resize(img, (width, height), interpolation=cv2.INTER_LINEAR)


def moving_sequence(
    n_frames: int, height: int = 240, width: int = 320, seed: int = 0
) -> tuple[list[np.ndarray], tuple[float, float, float, float]]:
    """Frames of a textured background with a bright patch moving from near the top-left
    border; returns the frames and the first box (x, y, w, h)."""
    rng = np.random.default_rng(seed)
    background = textured_frame(height, width, seed)
    patch = rng.integers(150, 256, (34, 26, 3), dtype=np.uint8)
    frames = []
    for k in range(n_frames):
        frame = background.copy()
        x, y = 3 + 4 * k, 2 + 3 * k
        frame[y : y + 34, x : x + 26] = patch
        frames.append(frame)
    return frames, (3.0, 2.0, 26.0, 34.0)
