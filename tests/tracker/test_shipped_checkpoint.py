"""The development checkpoint in weights/: it loads strictly, carries its provenance, and
tracks a held-out sim sequence (export seed never used in training) far better than the
same network untrained."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
import torch

import tracker
from follow.cli import main as follow_main
from tracker.eval.runner import run_sequence
from tracker.train.datasets import read_got10k_sequence
from tracker.untrained import untrained_with_valid_anchors

REPO_ROOT = Path(__file__).resolve().parents[2]
WEIGHTS = REPO_ROOT / "weights" / "siamapn-sim-dev.pt"


def test_dev_checkpoint_loads_strictly_with_its_provenance() -> None:
    assert WEIGHTS.stat().st_size <= 32 * 1024 * 1024
    checkpoint = torch.load(WEIGHTS, map_location="cpu", weights_only=True)
    assert checkpoint["format"] == "siamfollow-checkpoint" and checkpoint["arch"] == "siamapn"
    meta = checkpoint["metadata"]
    assert meta["pairs_seen"] > 0 and meta["train_config"]["sources"]
    assert all(s["type"] == "sim" for s in meta["train_config"]["sources"])
    model = tracker.load_siamapn(WEIGHTS)
    assert sum(p.numel() for p in model.parameters()) == 15_149_005


@pytest.mark.slow
def test_dev_checkpoint_tracks_a_held_out_sim_sequence(tmp_path: Path) -> None:
    out = tmp_path / "heldout"
    status = follow_main(
        ["sim", "export-dataset", "--scenario", "walking_person", "--sequences", "1",
         "--frames", "40", "--seed", "4242", "--out", str(out)]
    )  # fmt: skip
    assert status == 0
    seq = read_got10k_sequence(next(p for p in out.iterdir() if p.is_dir()))
    config = dataclasses.replace(tracker.TrackerConfig(), precision="auto")

    def ious(model: tracker.SiamAPN) -> float:
        run = run_sequence("siamapn", lambda: tracker.SiamAPNTracker(model, config), seq)
        return run.metrics.mean_iou

    trained = ious(tracker.load_siamapn(WEIGHTS))
    untrained = ious(untrained_with_valid_anchors(seed=0))
    assert trained > untrained + 0.15, (trained, untrained)
