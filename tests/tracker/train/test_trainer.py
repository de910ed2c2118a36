"""The training loop on a tiny synthetic set: a step lowers the loss; resume is exact."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import torch

from tests.tracker.train.synthetic import write_synthetic_got10k
from tracker.checkpoint import load_siamapn
from tracker.train.config import TrainConfig, config_from_mapping
from tracker.train.trainer import Trainer


def _config(tmp_path: Path, **overrides: object) -> TrainConfig:
    data = tmp_path / "data"
    if not data.exists():
        write_synthetic_got10k(data)
    mapping = {
        "out_dir": str(tmp_path / "run"),
        "sources": [{"type": "sim", "path": str(data), "frame_range": 3}],
        "seed": 7,
        "epochs": 2,
        "pairs_per_epoch": 4,
        "batch_size": 2,
        "num_workers": 0,
        "device": "cpu",
        "precision": "fp32",
        "checkpoint_every_steps": 1000,
        "log_every_steps": 1,
        "backbone": {"unfreeze_epoch": 1},
        "optim": {"warmup_epochs": 0, "lr_start": 0.01, "lr_end": 0.005},
    }
    mapping.update(overrides)
    return config_from_mapping(mapping, "test.yaml")


def test_one_step_reduces_the_loss_on_a_fixed_batch(tmp_path: Path) -> None:
    # A modest rate: at random init the gradient is clipped and 0.01 overshoots the APN term.
    optim = {"warmup_epochs": 0, "lr_start": 0.001, "lr_end": 0.001}
    trainer = Trainer(_config(tmp_path, optim=optim), tmp_path, show_progress=False)
    batch = next(trainer._batches(0, 0))
    before = trainer.compute_losses(batch, step=0).scalars()["loss"]
    result = trainer.train_step(batch)
    assert not result.skipped and math.isclose(result.scalars["loss"], before, rel_tol=1e-5)
    trainer._set_modes()
    after = trainer.compute_losses(batch, step=0).scalars()["loss"]
    assert after < before


def test_resume_gives_identical_next_step_losses(tmp_path: Path) -> None:
    cfg = _config(tmp_path, batch_size=1, pairs_per_epoch=2)
    first = Trainer(cfg, tmp_path, show_progress=False)
    first.fit(max_steps=2)  # the end of epoch 0 writes last.pt; epoch 1 unfreezes the backbone
    state = first.out_dir / "last.pt"
    assert state.is_file() and (first.out_dir / "weights_epoch_000.pt").is_file()
    straight = first.fit(max_steps=1)

    resumed = Trainer(cfg, tmp_path, show_progress=False)
    resumed.load_state(state)
    assert resumed.step == 2
    again = resumed.fit(max_steps=1)
    assert resumed.phase == ("layer3", "layer4", "layer5")
    assert again[0].step == straight[0].step == 2
    assert again[0].scalars == pytest.approx(straight[0].scalars, rel=1e-6, abs=1e-7)
    log = (tmp_path / "run" / "log.csv").read_text().splitlines()
    assert log[0].startswith("step,epoch,lr,loss,cls1")


def test_export_loads_strictly_and_matches_fp16(tmp_path: Path) -> None:
    trainer = Trainer(_config(tmp_path), tmp_path, show_progress=False)
    path = tmp_path / "w.pt"
    trainer.export_weights(path, {"data": "synthetic"})
    model = load_siamapn(path)
    ref = trainer.model.state_dict()["new.cls1.weight"].half().float()
    assert torch.equal(model.state_dict()["new.cls1.weight"], ref)
    meta = torch.load(path, weights_only=True)["metadata"]
    assert meta["storage"] == "fp16" and meta["data"] == "synthetic"


def test_non_finite_loss_skips_the_step_and_leaves_weights(tmp_path: Path) -> None:
    trainer = Trainer(
        _config(tmp_path, batch_size=1, pairs_per_epoch=2), tmp_path, show_progress=False
    )
    batch = next(trainer._batches(0, 0))
    batch["search"] = torch.full_like(batch["search"], float("nan"))
    before = {k: v.clone() for k, v in trainer.model.state_dict().items()}
    result = trainer.train_step(batch)
    assert result.skipped and trainer.step == 1
    after = trainer.model.state_dict()
    assert all(torch.equal(v, after[k]) for k, v in before.items())


def test_same_seed_same_weights_and_batches(tmp_path: Path) -> None:
    cfg = _config(tmp_path)
    a = Trainer(cfg, tmp_path, show_progress=False)
    b = Trainer(cfg, tmp_path, show_progress=False)
    sa, sb = a.model.state_dict(), b.model.state_dict()
    assert all(torch.equal(sa[k], sb[k]) for k in sa)
    ba, bb = next(a._batches(1, 0)), next(b._batches(1, 0))
    assert all(torch.equal(ba[k], bb[k]) for k in ba)
    other = Trainer(_config(tmp_path, seed=8), tmp_path, show_progress=False)
    assert not torch.equal(other.model.state_dict()["new.cls1.weight"], sa["new.cls1.weight"])
