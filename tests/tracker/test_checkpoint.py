"""Loading official and siamfollow weights files strictly."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tests.tracker.official_keys import OFFICIAL_KEYS
from tracker import CheckpointError, build_siamapn, load_siamapn, save_checkpoint
from tracker.checkpoint import load_checkpoint_file


def _official_state(seed: int = 0) -> dict[str, torch.Tensor]:
    gen = torch.Generator().manual_seed(seed)
    state = {}
    for key, shape in OFFICIAL_KEYS.items():
        if key.endswith("num_batches_tracked"):
            state[key] = torch.tensor(37 * 4838, dtype=torch.int64)
        elif key.endswith("running_var"):
            state[key] = torch.rand(shape, generator=gen) + 0.5
        else:
            state[key] = torch.randn(shape, generator=gen)
    return state


def test_key_table_is_the_spec_table() -> None:
    assert len(OFFICIAL_KEYS) == 110
    prefixes = [k.split(".")[0] for k in OFFICIAL_KEYS]
    assert (prefixes.count("backbone"), prefixes.count("grader"), prefixes.count("new")) == (
        35,
        23,
        52,
    )


@pytest.mark.parametrize("wrapped", [False, True], ids=["bare", "wrapped"])
@pytest.mark.parametrize("prefix", ["", "module."], ids=["plain", "module"])
def test_official_key_set_loads_strictly(tmp_path, wrapped: bool, prefix: str) -> None:
    state = _official_state()
    obj: object = {prefix + k: v for k, v in state.items()}
    if wrapped:
        obj = {"epoch": 37, "state_dict": obj}
    path = tmp_path / "general_model.pth"
    torch.save(obj, path)
    model = load_siamapn(path)
    loaded = model.state_dict()
    assert set(loaded) == set(OFFICIAL_KEYS)
    for key, value in state.items():
        assert torch.equal(loaded[key], value), key
    assert not model.training


def test_training_snapshot_with_numpy_scalars_loads_without_arbitrary_code(tmp_path) -> None:
    model = build_siamapn()
    optimizer = torch.optim.SGD(
        [p for p in model.parameters() if p.requires_grad], lr=0.005, momentum=0.9
    )
    optimizer.param_groups[0]["lr"] = np.float64(0.0025)
    optimizer.param_groups[0]["initial_lr"] = np.float64(0.005)
    path = tmp_path / "checkpoint_e37.pth"
    torch.save(
        {"epoch": 37, "state_dict": model.state_dict(), "optimizer": optimizer.state_dict()}, path
    )
    with pytest.raises(Exception, match=r"(?i)weights_only|unsupported global"):
        torch.load(path, weights_only=True)
    loaded = load_siamapn(path)
    assert torch.equal(loaded.new.add.weight, model.new.add.weight)


class _Evil:
    def __reduce__(self):
        return (print, ("this must never run",))


def test_arbitrary_objects_are_refused(tmp_path) -> None:
    path = tmp_path / "evil.pth"
    torch.save({"state_dict": {}, "payload": _Evil()}, path)
    with pytest.raises(CheckpointError, match=r"evil\.pth"):
        load_checkpoint_file(path)


def test_missing_num_batches_tracked_is_tolerated(tmp_path) -> None:
    state = {k: v for k, v in _official_state().items() if "num_batches_tracked" not in k}
    path = tmp_path / "w.pth"
    torch.save(state, path)
    load_siamapn(path)


def test_differing_keys_are_reported(tmp_path) -> None:
    state = _official_state()
    del state["new.cls3.bias"]
    state["new.extra.weight"] = torch.zeros(3)
    state["grader.conv_shape.3.bias"] = torch.zeros(5)
    path = tmp_path / "w.pth"
    torch.save(state, path)
    with pytest.raises(CheckpointError) as info:
        load_siamapn(path)
    message = str(info.value)
    assert "w.pth" in message
    assert "missing 1: new.cls3.bias" in message
    assert "unexpected 1: new.extra.weight" in message
    assert "grader.conv_shape.3.bias (5,) vs (4,)" in message


def test_own_format_round_trip_keeps_metadata(tmp_path) -> None:
    model = build_siamapn()
    path = tmp_path / "ours.pt"
    save_checkpoint(path, model, {"data": "got10k", "commit": "abc123", "auc": 0.5})
    raw = torch.load(path, weights_only=True)
    assert raw["format"] == "siamfollow-checkpoint"
    assert raw["version"] == 1
    assert raw["arch"] == "siamapn"
    assert raw["model_config"] == model.config.to_dict()
    assert raw["metadata"]["commit"] == "abc123"
    loaded = load_siamapn(path)
    for key, value in model.state_dict().items():
        assert torch.equal(loaded.state_dict()[key], value), key


def test_own_format_with_wrong_arch_is_refused(tmp_path) -> None:
    model = build_siamapn()
    path = tmp_path / "ours.pt"
    save_checkpoint(path, model, {})
    raw = torch.load(path, weights_only=True)
    raw["arch"] = "siamapn++"
    torch.save(raw, path)
    with pytest.raises(CheckpointError, match="arch"):
        load_siamapn(path)


def test_missing_and_corrupt_files_name_the_file(tmp_path) -> None:
    with pytest.raises(CheckpointError, match=r"nope\.pth"):
        load_siamapn(tmp_path / "nope.pth")
    bad = tmp_path / "bad.pth"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match=r"bad\.pth"):
        load_siamapn(bad)
