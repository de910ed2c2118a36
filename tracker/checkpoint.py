"""Reading and writing SiamAPN weights.

Two kinds of file are read:

- the official SiamAPN files: a bare ``state_dict`` or a training snapshot
  ``{"epoch", "state_dict", "optimizer"}``; keys may carry a ``module.`` prefix;
- our own format: ``{"format": "siamfollow-checkpoint", "version": 1, "arch": "siamapn",
  "model_config": {...}, "state_dict": {...}, "metadata": {...}}``.

Everything is loaded with ``weights_only=True`` (no arbitrary code is unpickled); the numpy
scalar types that the official training snapshot stores in its optimizer state are
allow-listed for that load only. Loading for inference is strict: every key must match
except a missing BatchNorm ``num_batches_tracked``.
"""

from __future__ import annotations

import os
import pickle
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch

from tracker.errors import CheckpointError
from tracker.models import SiamAPN, SiamAPNConfig

__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "extract_state_dict",
    "load_checkpoint_file",
    "load_model_state",
    "load_siamapn",
    "save_checkpoint",
]

FORMAT_NAME = "siamfollow-checkpoint"
FORMAT_VERSION = 1
ARCH = "siamapn"
_PREFIX = "module."


def _numpy_safe_globals() -> list[Any]:
    """Numpy types that appear in pickled optimizer states (scalars, dtypes, reconstruct)."""
    safe: list[Any] = [np.dtype, np.ndarray]
    for name in ("float64", "float32", "float16", "int64", "int32", "bool_", "uint8"):
        scalar = getattr(np, name)
        safe.append(scalar)
        safe.append(type(np.dtype(scalar)))
    core = getattr(np, "_core", None) or getattr(np, "core", None)
    multiarray = getattr(core, "multiarray", None)
    for attr in ("scalar", "_reconstruct"):
        fn = getattr(multiarray, attr, None)
        if fn is not None:
            safe.append(fn)
    return safe


def load_checkpoint_file(path: str | os.PathLike[str], map_location: Any = "cpu") -> Any:
    """``torch.load`` with ``weights_only=True`` and numpy scalars allowed; errors name the file."""
    p = Path(path)
    if not p.is_file():
        raise CheckpointError(f"{p}: no such weights file")
    try:
        with torch.serialization.safe_globals(_numpy_safe_globals()):
            return torch.load(p, map_location=map_location, weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, OSError, EOFError, ValueError) as exc:
        raise CheckpointError(f"{p}: cannot read weights: {exc}") from exc


def extract_state_dict(obj: Any) -> tuple[dict[str, torch.Tensor], SiamAPNConfig, dict[str, Any]]:
    """From a loaded file object, return (state_dict without ``module.``, config, metadata)."""
    config = SiamAPNConfig()
    metadata: dict[str, Any] = {}
    if isinstance(obj, Mapping) and obj.get("format") == FORMAT_NAME:
        version = obj.get("version")
        if version != FORMAT_VERSION:
            raise CheckpointError(f"unsupported checkpoint version {version!r}")
        if obj.get("arch") != ARCH:
            raise CheckpointError(f"checkpoint arch is {obj.get('arch')!r}, expected {ARCH!r}")
        try:
            config = SiamAPNConfig.from_dict(dict(obj.get("model_config") or {}))
        except (TypeError, ValueError) as exc:
            raise CheckpointError(f"bad model_config: {exc}") from exc
        metadata = dict(obj.get("metadata") or {})
        state = obj.get("state_dict")
    elif isinstance(obj, Mapping) and "state_dict" in obj:
        state = obj["state_dict"]
    else:
        state = obj
    if not isinstance(state, Mapping):
        raise CheckpointError(f"no state_dict found (got {type(state).__name__})")
    clean: dict[str, torch.Tensor] = {}
    for key, value in state.items():
        if not isinstance(key, str) or not isinstance(value, torch.Tensor):
            raise CheckpointError(f"state_dict entry {key!r} is not a named tensor")
        clean[key.removeprefix(_PREFIX)] = value
    return clean, config, metadata


def _describe(keys: list[str], limit: int = 12) -> str:
    shown = ", ".join(keys[:limit])
    return shown + (f", ... ({len(keys) - limit} more)" if len(keys) > limit else "")


def load_model_state(model: SiamAPN, state: Mapping[str, torch.Tensor]) -> None:
    """Load ``state`` strictly into ``model``; only missing ``num_batches_tracked`` is tolerated.

    Raises :class:`CheckpointError` listing missing, unexpected and mis-shaped keys.
    """
    own = model.state_dict()
    missing = [k for k in own if k not in state and not k.endswith("num_batches_tracked")]
    unexpected = [k for k in state if k not in own]
    mis_shaped = [
        f"{k} {tuple(state[k].shape)} vs {tuple(own[k].shape)}"
        for k in own
        if k in state and tuple(state[k].shape) != tuple(own[k].shape)
    ]
    if missing or unexpected or mis_shaped:
        parts = []
        if missing:
            parts.append(f"missing {len(missing)}: {_describe(missing)}")
        if unexpected:
            parts.append(f"unexpected {len(unexpected)}: {_describe(unexpected)}")
        if mis_shaped:
            parts.append(f"wrong shape {len(mis_shaped)}: {_describe(mis_shaped)}")
        raise CheckpointError("state_dict does not match SiamAPN: " + "; ".join(parts))
    full = dict(state)
    for k, v in own.items():
        full.setdefault(k, v)  # the tolerated num_batches_tracked
    model.load_state_dict(full, strict=True)


def load_siamapn(path: str | os.PathLike[str], device: str | torch.device = "cpu") -> SiamAPN:
    """Build SiamAPN from an official or siamfollow weights file, in eval mode on ``device``."""
    obj = load_checkpoint_file(path, map_location="cpu")
    try:
        state, config, _ = extract_state_dict(obj)
        model = SiamAPN(config)
        load_model_state(model, state)
    except CheckpointError as exc:
        raise CheckpointError(f"{path}: {exc}") from exc
    return model.to(device).eval()


def save_checkpoint(
    path: str | os.PathLike[str], model: SiamAPN, metadata: dict[str, Any] | None = None
) -> None:
    """Write ``model`` in the siamfollow format (tensors moved to CPU) with ``metadata``."""
    state = {k: v.detach().cpu() for k, v in model.state_dict().items()}
    payload = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "arch": ARCH,
        "model_config": model.config.to_dict(),
        "state_dict": state,
        "metadata": dict(metadata or {}),
    }
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    torch.save(payload, Path(path))
