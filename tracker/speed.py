"""Speed measurement of the SiamAPN tracker (used by ``bench/tracker_speed.py``).

Modes are timed round-robin so that they see the same machine load; the figures are
medians and ratios from the same run. In each round every mode runs a short burst of
consecutive updates and the first of them is not timed: it pays for the switch from the
other modes (their weights evicted from the caches, the thread pool resized), which a
tracker running frame after frame does not. ``burst=1`` times every single update.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from tracker.config import TrackerConfig
from tracker.crop import get_subwindow
from tracker.models import SiamAPN
from tracker.postprocess import decide_step, hanning_window
from tracker.siamapn_tracker import SiamAPNTracker

__all__ = [
    "ModeTiming",
    "OfficialProcedureTracker",
    "conv_macs",
    "count_macs",
    "matmul_step",
    "time_modes",
    "xcorr_macs",
]


def conv_macs(module: nn.Module, inputs: tuple[torch.Tensor, ...], output: torch.Tensor) -> int:
    """Multiply-accumulates of one forward call of a (transposed) convolution, as a
    forward hook sees it; 0 for any other module."""
    if isinstance(module, nn.ConvTranspose2d):
        k = module.kernel_size[0] * module.kernel_size[1]
        return inputs[0].numel() * module.out_channels * k // module.groups
    if isinstance(module, nn.Conv2d):
        k = module.kernel_size[0] * module.kernel_size[1]
        return output.numel() * module.in_channels * k // module.groups
    return 0


def xcorr_macs(template: Any, cells: int) -> tuple[int, int]:
    """Multiply-accumulates of the APN's and the heads' depth-wise correlations with
    ``template``'s kernels over a score map of ``cells`` cells (they are no modules)."""
    apn = cells * template.apn_kernel.shape[1] * template.apn_kernel.shape[-1] ** 2
    head = cells * template.head_kernel.shape[1] * template.head_kernel.shape[-1] ** 2
    return apn, head


def count_macs(model: SiamAPN, exemplar_px: int = 127, instance_px: int = 287) -> dict[str, float]:
    """Multiply-accumulates (in GMAC) of convs and correlations, by forward hooks.

    Returns ``per_frame`` (template convs cached), ``per_frame_official`` (recomputed) and
    ``template`` (backbone on the exemplar, once per target).
    """
    total = [0]

    def hook(module: nn.Module, inputs: tuple[torch.Tensor, ...], output: torch.Tensor) -> None:
        total[0] += conv_macs(module, inputs, output)

    handles = [m.register_forward_hook(hook) for m in model.modules()]
    was_training = model.training
    model.eval()  # counting must not move BatchNorm statistics
    try:
        with torch.inference_mode():
            z = torch.zeros(1, 3, exemplar_px, exemplar_px)
            x = torch.zeros(1, 3, instance_px, instance_px)
            model.backbone(z)
            template_macs = total[0]
            total[0] = 0
            template = model.template(z)
            kernels = total[0] - template_macs
            total[0] = 0
            out = model.track(x, template)
            frame = total[0]
    finally:
        for h in handles:
            h.remove()
        model.train(was_training)
    xcorr = sum(xcorr_macs(template, out.shape.shape[-1] ** 2))
    return {
        "per_frame": (frame + xcorr) / 1e9,
        "per_frame_official": (frame + xcorr + kernels) / 1e9,
        "template": template_macs / 1e9,
    }


def matmul_step(
    dtype: torch.dtype, device: torch.device, n: int = 2048
) -> tuple[Callable[[], Any], float]:
    """A step running one n x n x n matmul in ``dtype`` (synchronised on CUDA), and its FLOPs."""
    a = torch.randn(n, n, device=device).to(dtype)
    b = torch.randn(n, n, device=device).to(dtype)

    def step() -> Any:
        with torch.inference_mode():
            out = torch.mm(a, b)
        if device.type == "cuda":
            torch.cuda.synchronize(device)
        return out

    return step, 2.0 * n**3


class OfficialProcedureTracker:
    """The official per-frame procedure as shipped: fp32, autograd on, template convs
    (``grader.conv2``, ``new.conv2``) recomputed every frame. For timing comparisons."""

    def __init__(self, model: SiamAPN, config: TrackerConfig | None = None) -> None:
        self.model = model.eval()
        self.config = config or TrackerConfig()
        self.window = hanning_window(self.config.score_size)
        self.centre = (0.0, 0.0)
        self.size = (1.0, 1.0)
        self.mean = np.zeros(3)
        self.z4 = self.z5 = torch.empty(0)

    def _side(self) -> float:
        w, h = self.size
        c = self.config.context_amount * (w + h)
        return math.sqrt((w + c) * (h + c))

    def init(self, frame: np.ndarray, box: tuple[float, float, float, float]) -> None:
        """First frame: store the state and the backbone's template maps."""
        x, y, w, h = box
        self.centre, self.size = (x + (w - 1) / 2, y + (h - 1) / 2), (w, h)
        self.mean = frame.reshape(-1, 3).mean(axis=0)
        crop = get_subwindow(frame, self.centre, 127, round(self._side()), self.mean)
        self.z4, self.z5 = self.model.backbone(torch.from_numpy(crop))

    def update(self, frame: np.ndarray) -> tuple[float, float, float, float]:
        """One frame; returns the box x, y, w, h (clipping as the official tracker)."""
        m, cfg = self.model, self.config
        sz = self._side()
        scale_z = cfg.exemplar_size_px / sz
        side = round(sz * cfg.instance_size_px / cfg.exemplar_size_px)
        x = torch.from_numpy(
            get_subwindow(frame, self.centre, cfg.instance_size_px, side, self.mean)
        )
        x4, x5 = m.backbone(x)
        shape, corr = m.grader(x4, m.grader.conv2(self.z4))
        cls1, cls2, cls3, loc = m.new(x5, m.new.conv2(self.z5), corr)
        c1, c2, c3, dl, ds = (t[0].detach().numpy() for t in (cls1, cls2, cls3, loc, shape))
        d = decide_step(c1, c2, c3, dl, ds, self.centre, self.size, scale_z, cfg, self.window)
        height, width = frame.shape[:2]
        self.centre = (min(max(d.centre_xy[0], 0), width), min(max(d.centre_xy[1], 0), height))
        self.size = (max(10, min(d.size_wh[0], width)), max(10, min(d.size_wh[1], height)))
        return (self.centre[0] - self.size[0] / 2, self.centre[1] - self.size[1] / 2, *self.size)


@dataclass
class ModeTiming:
    """One timed mode: a name, its thread count and a step function; latencies in s."""

    name: str
    threads: int
    step: Callable[[], Any]
    latencies_s: list[float]


def time_modes(modes: list[ModeTiming], rounds: int, warmup: int, burst: int = 1) -> None:
    """Run every mode's step ``burst`` times per round, ``warmup`` untimed rounds first.

    With ``burst > 1`` the first step of each burst is untimed, so each mode gets
    ``rounds * (burst - 1)`` latencies; with ``burst == 1`` every step is timed.
    """
    if burst < 1:
        raise ValueError(f"burst must be >= 1, got {burst}")
    for r in range(warmup + rounds):
        for mode in modes:
            torch.set_num_threads(mode.threads)
            for i in range(burst):
                t0 = time.perf_counter()
                mode.step()
                dt = time.perf_counter() - t0
                if r >= warmup and (burst == 1 or i > 0):
                    mode.latencies_s.append(dt)


def fixed_state_step(tracker: SiamAPNTracker, frame: np.ndarray) -> Callable[[], Any]:
    """A step that resets the tracker to its first state then updates (fixed crop geometry)."""
    state = tracker.state
    assert state is not None

    def step() -> Any:
        tracker.restore(state)
        return tracker.update(frame)

    return step
