"""Reading and writing SiamAPN weights.

Two kinds of file are read:

- the official SiamAPN files: a bare ``state_dict`` or a training snapshot
  ``{"epoch", "state_dict", "optimizer"}``; keys may carry a ``module.`` prefix;
- our own format: ``{"format": "siamfollow-checkpoint", "version": 1, "arch": "siamapn",
  "model_config": {...}, "state_dict": {...}, "metadata": {...}}``; ``metadata["inference"]``
  holds the tracker constants tuned with the weights (see ``TrackerConfig.for_model``).

A third kind, another tracker's file whose ``backbone.*`` tensors initialise a mobile
backbone (NanoTrack's ``nanotrackv2.pth``), is read by :func:`load_backbone_weights`.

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
    "load_backbone_weights",
    "load_checkpoint_file",
    "load_model_state",
    "load_siamapn",
    "save_checkpoint",
]

FORMAT_NAME = "siamfollow-checkpoint"
FORMAT_VERSION = 1
ARCH = "siamapn"
INFERENCE_KEY = "inference"  # metadata: the tracker constants tuned with these weights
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
            # files pickled under numpy 1 name the function by its old module path
            safe.append((fn, f"numpy.core.multiarray.{attr}"))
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
    """Build SiamAPN from an official or siamfollow weights file, in eval mode on ``device``.

    The inference constants tuned with the weights (``metadata["inference"]``, where the
    file has them) become ``model.inference_defaults``.
    """
    obj = load_checkpoint_file(path, map_location="cpu")
    try:
        state, config, metadata = extract_state_dict(obj)
        model = SiamAPN(config)
        load_model_state(model, state)
    except CheckpointError as exc:
        raise CheckpointError(f"{path}: {exc}") from exc
    inference = metadata.get(INFERENCE_KEY)
    if isinstance(inference, Mapping):
        model.inference_defaults = dict(inference)
    return model.to(device).eval()


def load_backbone_weights(backbone: torch.nn.Module, path: str | os.PathLike[str]) -> int:
    """Load the ``backbone.*`` tensors of a file into ``backbone`` (a model's), strictly.

    The file may be a bare ``state_dict`` or a training snapshot (``state_dict`` inside);
    a ``module.`` prefix is dropped and keys outside ``backbone.`` (another model's neck
    and head) are ignored. Every backbone key must match in name and shape, except a
    missing BatchNorm ``num_batches_tracked``. Returns the number of tensors loaded.
    """
    obj = load_checkpoint_file(path, map_location="cpu")
    try:
        state, _, _ = extract_state_dict(obj)
    except CheckpointError as exc:
        raise CheckpointError(f"{path}: {exc}") from exc
    prefix = "backbone."
    tensors = {k.removeprefix(prefix): v for k, v in state.items() if k.startswith(prefix)}
    if not tensors:  # a bare backbone state_dict
        tensors = dict(state)
    own = backbone.state_dict()
    missing = [k for k in own if k not in tensors and not k.endswith("num_batches_tracked")]
    unexpected = [k for k in tensors if k not in own]
    mis_shaped = [
        f"{k} {tuple(tensors[k].shape)} vs {tuple(own[k].shape)}"
        for k in own
        if k in tensors and tuple(tensors[k].shape) != tuple(own[k].shape)
    ]
    if missing or unexpected or mis_shaped:
        parts = []
        if missing:
            parts.append(f"missing {len(missing)}: {_describe(missing)}")
        if unexpected:
            parts.append(f"unexpected {len(unexpected)}: {_describe(unexpected)}")
        if mis_shaped:
            parts.append(f"wrong shape {len(mis_shaped)}: {_describe(mis_shaped)}")
        raise CheckpointError(
            f"{path}: backbone tensors do not match {type(backbone).__name__}: " + "; ".join(parts)
        )
    full = {k: tensors.get(k, v) for k, v in own.items()}
    backbone.load_state_dict(full, strict=True)
    return len(tensors)


def save_checkpoint(
    path: str | os.PathLike[str], model: SiamAPN, metadata: dict[str, Any] | None = None
) -> None:
    """Write ``model`` in the siamfollow format (tensors moved to CPU) with ``metadata``."""
    state = {k: v.detach().cpu() for k, v in model.state_dict().items()}
    info = dict(metadata or {})
    if model.inference_defaults and INFERENCE_KEY not in info:
        info[INFERENCE_KEY] = dict(model.inference_defaults)
    payload = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "arch": ARCH,
        "model_config": model.config.to_dict(),
        "state_dict": state,
        "metadata": info,
    }
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    torch.save(payload, Path(path))
