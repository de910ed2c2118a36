"""Parameters and multiply-accumulates of each SiamAPN stage, for a checkpoint or the
official AlexNet architecture.

    python bench/model_stages.py [--weights W] [--official]

Stages are the model's three parts: ``backbone`` (feature extractor), ``grader`` (the
anchor proposal network on the shallower level) and ``new`` (fusion, the three
classification branches and the regression). MACs count convolutions and transposed
convolutions by forward hooks on one tracking frame (template convs cached, as the
tracker runs it), plus the depth-wise correlations; the template's backbone pass is
counted apart (once per target). One JSON line per model.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import torch
from torch import nn

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

import tracker  # noqa: E402
from tracker.speed import conv_macs, xcorr_macs  # noqa: E402
from tracker.weights import load_weights, resolve_weights  # noqa: E402

STAGES = ("backbone", "grader", "new")


def stage_figures(model: Any) -> dict[str, Any]:
    """Parameters and per-frame MMAC of each stage of ``model``, and the template pass."""
    macs = dict.fromkeys(STAGES, 0)
    current: list[str] = []

    def hook(module: nn.Module, inputs: tuple[torch.Tensor, ...], output: torch.Tensor) -> None:
        if current:
            macs[current[0]] += conv_macs(module, inputs, output)

    def enter(stage: str) -> None:
        current.insert(0, stage)

    def leave(*_: Any) -> None:
        current.pop(0)

    handles = []
    for stage in STAGES:
        for m in getattr(model, stage).modules():
            if isinstance(m, (nn.Conv2d, nn.ConvTranspose2d)):
                handles.append(m.register_forward_hook(hook))
        part = getattr(model, stage)
        handles.append(part.register_forward_pre_hook(lambda *_, s=stage: enter(s)))
        handles.append(part.register_forward_hook(leave))
    arch = model.config
    try:
        with torch.inference_mode():
            z = torch.zeros(1, 3, arch.exemplar_size_px, arch.exemplar_size_px)
            x = torch.zeros(1, 3, arch.instance_size_px, arch.instance_size_px)
            template = model.template(z)
            template_mmac = sum(macs.values()) / 1e6
            for stage in STAGES:
                macs[stage] = 0
            out = model.track(x, template)
    finally:
        for h in handles:
            h.remove()
    apn_xcorr, head_xcorr = xcorr_macs(template, out.shape.shape[-1] ** 2)
    xcorr = {"grader": apn_xcorr, "new": head_xcorr}
    stages = {
        s: {
            "params": sum(p.numel() for p in getattr(model, s).parameters()),
            "mmac_per_frame": round((macs[s] + xcorr.get(s, 0)) / 1e6, 2),
        }
        for s in STAGES
    }
    return {
        "backbone_kind": arch.backbone,
        "crops_px": [arch.exemplar_size_px, arch.instance_size_px],
        "stride_px": arch.stride_px,
        "score_map": list(out.shape.shape[-2:]),
        "stages": stages,
        "params": sum(p.numel() for p in model.parameters()),
        "mmac_per_frame": round(sum(v["mmac_per_frame"] for v in stages.values()), 2),
        "template_mmac_once": round(template_mmac, 2),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--weights", default=None, help="checkpoint (default: the shipped one)")
    parser.add_argument(
        "--official", action="store_true", help="also the official AlexNet architecture"
    )
    args = parser.parse_args(argv)
    model = load_weights(args.weights).float().eval()
    print(json.dumps({"model": str(resolve_weights(args.weights)), **stage_figures(model)}))
    if args.official:
        print(
            json.dumps(
                {"model": "official AlexNet", **stage_figures(tracker.build_siamapn().eval())}
            )
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
