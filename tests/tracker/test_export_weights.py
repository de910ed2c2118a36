"""``follow export weights``: a checkpoint becomes the file to ship, with its tuned
constants and provenance inside, and a wrong constant is refused without writing."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

import tracker
from follow.cli import main
from tracker.weights import shipped_weights_path


def test_export_stamps_constants_and_card_and_loads_back(tmp_path: Path) -> None:
    card = tmp_path / "card.yaml"
    card.write_text("name: test\nbackbone: {licence: Apache-2.0}\n", encoding="utf-8")
    out = tmp_path / "shipped.pt"
    status = main(
        ["export", "weights", "--weights", str(shipped_weights_path()), "--out", str(out),
         "--inference", "lr=0.1", "--inference", "lost_score_threshold=0.4", "--card", str(card)]
    )  # fmt: skip
    assert status == 0
    meta = torch.load(out, map_location="cpu", weights_only=True)["metadata"]
    assert meta["inference"]["lr"] == 0.1 and meta["inference"]["lost_score_threshold"] == 0.4
    assert meta["card"] == {"name": "test", "backbone": {"licence": "Apache-2.0"}}
    assert len(meta["exported_from"]["sha256"]) == 64
    settings = tracker.TrackerConfig.for_model(tracker.load_siamapn(out))
    assert settings.lr == 0.1 and settings.lost_score_threshold == 0.4


def test_export_refuses_an_unknown_constant(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "shipped.pt"
    status = main(
        ["export", "weights", "--weights", str(shipped_weights_path()), "--out", str(out),
         "--inference", "learning_rate=0.1"]
    )  # fmt: skip
    assert status == 2
    assert "learning_rate" in capsys.readouterr().err
    assert not out.exists()
