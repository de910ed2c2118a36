"""``follow train`` config handling: bad configs name the file and field and exit 2."""

from __future__ import annotations

from pathlib import Path

import pytest

from follow.cli import main
from tracker.train.trainer import grid_for_search_size


@pytest.mark.parametrize(
    ("body", "field"),
    [
        (
            "out_dir: r\nsources: [{type: sim, path: x}]\noptim: {momentum: fast}\n",
            "optim.momentum",
        ),
        ("out_dir: r\nsources: [{type: simulated, path: x}]\n", "sources[0].type"),
        ("out_dir: r\nsources: [{type: sim, path: x}]\nepochz: 3\n", "epochz"),
        ("sources: [{type: sim, path: x}]\n", "out_dir"),
        ("out_dir: r\nsources: [{type: sim, path: x}\n", "not valid YAML"),
    ],
)
def test_bad_config_exits_2_naming_file_and_field(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], body: str, field: str
) -> None:
    cfg = tmp_path / "bad.yaml"
    cfg.write_text(body)
    assert main(["train", "--config", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert str(cfg) in err and field in err


def test_missing_source_is_reported(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "c.yaml"
    cfg.write_text(
        f"out_dir: {tmp_path / 'run'}\nsources: [{{type: sim, path: {tmp_path / 'no'}}}]\n"
    )
    assert main(["train", "--config", str(cfg), "--no-progress"]) == 1
    assert "not found" in capsys.readouterr().err


def test_shipped_configs_validate() -> None:
    from follow.cli.train import load_train_config

    root = Path(__file__).resolve().parents[3] / "configs" / "train"
    names = sorted(root.glob("*.yaml"))
    assert names, "no training configs shipped"
    for path in names:
        load_train_config(path)


def test_grid_for_smaller_search_keeps_the_official_layout() -> None:
    g287, g255 = grid_for_search_size(287), grid_for_search_size(255)
    assert (g287.size, g287.offset_px, g287.scale_px) == (21, 63, 143.0)
    assert (g255.size, g255.offset_px, g255.scale_px) == (17, 63, 143.0)


def test_follow_train_runs_exports_and_resumes(tmp_path: Path) -> None:
    import torch

    from tests.tracker.train.synthetic import write_synthetic_got10k
    from tracker.checkpoint import load_siamapn

    data = write_synthetic_got10k(tmp_path / "data")
    run = tmp_path / "run"
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(
        f"out_dir: {run}\nsources: [{{type: sim, path: {data}, frame_range: 3}}]\n"
        "epochs: 2\npairs_per_epoch: 2\nbatch_size: 1\nnum_workers: 0\ndevice: cpu\n"
        "precision: fp32\nlog_every_steps: 1\noptim: {warmup_epochs: 0}\n"
    )
    assert main(["train", "--config", str(cfg), "--max-steps", "1", "--no-progress"]) == 0
    model = load_siamapn(run / "siamapn.pt")
    assert model.state_dict()["new.cls1.weight"].shape == (2, 256, 3, 3)
    meta = torch.load(run / "siamapn.pt", weights_only=True)["metadata"]
    assert meta["step"] == 1 and meta["config_file"] == str(cfg)
    assert (
        main(["train", "--config", str(cfg), "--resume", "--max-steps", "1", "--no-progress"]) == 0
    )
    steps = [line.split(",")[0] for line in (run / "log.csv").read_text().splitlines()[1:]]
    assert steps == ["0", "1"]


def test_single_process_without_torchrun(monkeypatch: pytest.MonkeyPatch) -> None:
    import torch.distributed as dist

    from tracker.train.runtime import init_distributed

    monkeypatch.delenv("WORLD_SIZE", raising=False)
    ctx = init_distributed("cpu")
    assert ctx.world_size == 1 and ctx.is_main and not ctx.distributed
    assert not dist.is_initialized()
