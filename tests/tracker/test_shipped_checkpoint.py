"""The shipped checkpoint, weights/siamapn-mobile.pt: SiamAPN on NanoTrack v2's backbone.
It loads strictly, carries its provenance, licences and tuned inference constants, is the
default of every entry point, and stays on target on a held-out sim sequence (an export
seed never used in training or for tuning)."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

import tracker
from follow.cli import main as follow_main
from follow.config import SiamAPNTrackerConfig, load_config
from follow.tracking.backends import siamapn_overrides
from tracker.eval.runner import run_sequence
from tracker.train.datasets import read_got10k_sequence
from tracker.untrained import untrained_with_valid_anchors
from tracker.weights import shipped_weights_path

REPO_ROOT = Path(__file__).resolve().parents[2]
WEIGHTS = REPO_ROOT / "weights" / "siamapn-mobile.pt"


def test_shipped_checkpoint_loads_strictly_with_its_provenance() -> None:
    assert WEIGHTS.stat().st_size <= 10 * 1024 * 1024
    checkpoint = torch.load(WEIGHTS, map_location="cpu", weights_only=True)
    assert checkpoint["format"] == "siamfollow-checkpoint" and checkpoint["arch"] == "siamapn"
    assert checkpoint["model_config"]["backbone"] == "nanotrack_v2"
    meta = checkpoint["metadata"]
    assert meta["pairs_seen"] > 0
    card = meta["card"]
    assert card["backbone"]["licence"] == "Apache-2.0"
    assert {d["name"] for d in card["training_data"]} == {"train-sot", "siamfollow sim export"}
    assert all(d["licence"] for d in card["training_data"])
    inference = meta["inference"]
    assert set(inference) >= {"lr", "window_influence", "penalty_k", "lost_score_threshold"}
    model = tracker.load_siamapn(WEIGHTS)
    assert model.inference_defaults == inference
    assert sum(p.numel() for p in model.parameters()) < 1_000_000


def test_shipped_inference_constants_reach_the_tracker() -> None:
    model = tracker.load_siamapn(WEIGHTS)
    settings = tracker.TrackerConfig.for_model(model)
    for name, value in model.inference_defaults.items():
        assert getattr(settings, name) == value, name


def test_shipped_checkpoint_is_the_default_tracker() -> None:
    config = load_config(None)
    assert isinstance(config.tracker, SiamAPNTrackerConfig)
    assert config.tracker.weights is None  # unset: the one shipped checkpoint
    assert shipped_weights_path().resolve() == WEIGHTS.resolve()


@pytest.mark.slow
def test_shipped_checkpoint_stays_on_a_held_out_sim_target(tmp_path: Path) -> None:
    out = tmp_path / "heldout"
    status = follow_main(
        ["sim", "export-dataset", "--scenario", "walking_person", "--sequences", "1",
         "--frames", "40", "--seed", "4242", "--out", str(out)]
    )  # fmt: skip
    assert status == 0
    seq = read_got10k_sequence(next(p for p in out.iterdir() if p.is_dir()))
    app_tracker = load_config(None).tracker
    assert isinstance(app_tracker, SiamAPNTrackerConfig)
    overrides = siamapn_overrides(app_tracker)  # what the app runs

    def mean_iou(model: tracker.SiamAPN) -> float:
        settings = tracker.TrackerConfig.for_model(model, **overrides)
        run = run_sequence("siamapn", lambda: tracker.SiamAPNTracker(model, settings), seq)
        return run.metrics.mean_iou

    trained = mean_iou(tracker.load_siamapn(WEIGHTS))
    untrained = mean_iou(untrained_with_valid_anchors(seed=0))
    assert trained >= 0.5, (trained, untrained)
    assert trained > untrained + 0.2, (trained, untrained)
