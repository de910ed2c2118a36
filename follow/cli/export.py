"""``follow export``: SiamAPN for other runtimes, and training checkpoints as shippable
weights.

- ``follow export onnx --weights W --out DIR``: template and search ONNX graphs.
- ``follow export weights --weights W --out F [--inference NAME=VALUE ...] [--card Y]``:
  a training checkpoint as the file to ship: fp16 tensors, the inference constants tuned
  with it (``metadata["inference"]``, ``TrackerConfig`` field names, checked) and the
  provenance of a model-card YAML (``metadata["card"]``), loaded back before it is kept.
"""

from __future__ import annotations

import argparse
import hashlib
import sys
from pathlib import Path
from typing import Any


def register(subparsers: Any) -> None:
    """Add the ``export`` subcommand."""
    p = subparsers.add_parser("export", help="export SiamAPN for other runtimes")
    kinds = p.add_subparsers(dest="export_kind", metavar="KIND", required=True)
    onnx = kinds.add_parser("onnx", help="template and search graphs for ONNX Runtime / TensorRT")
    onnx.add_argument("--weights", default=None, help="checkpoint (default: the shipped one)")
    onnx.add_argument("--out", type=Path, required=True, help="output folder")
    weights = kinds.add_parser("weights", help="a training checkpoint as the file to ship")
    weights.add_argument("--weights", required=True, help="the training checkpoint")
    weights.add_argument("--out", type=Path, required=True, help="the file to write")
    weights.add_argument(
        "--inference",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a tuned tracker constant (TrackerConfig field, value as YAML), repeatable",
    )
    weights.add_argument(
        "--card", type=Path, default=None, help="YAML of provenance for metadata['card']"
    )
    p.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    if args.export_kind == "weights":
        return _weights(args)
    return _onnx(args)


def _onnx(args: argparse.Namespace) -> int:
    from tracker.errors import TrackerError
    from tracker.onnx_runtime import export_onnx
    from tracker.weights import load_weights, resolve_weights

    try:
        path = resolve_weights(args.weights)
        model = load_weights(args.weights)
    except (TrackerError, OSError) as exc:
        print(f"follow export: {exc}", file=sys.stderr)
        return 2
    digest = hashlib.sha256(path.read_bytes()).hexdigest() if path is not None else None
    try:
        written = export_onnx(model, args.out, digest)
    except ImportError as exc:
        print(f'follow export: {exc} (pip install ".[onnx]")', file=sys.stderr)
        return 2
    for f in written:
        print(f)
    return 0


def _weights(args: argparse.Namespace) -> int:
    import dataclasses

    import yaml

    from tracker.checkpoint import (
        INFERENCE_KEY,
        extract_state_dict,
        load_checkpoint_file,
        load_siamapn,
        save_checkpoint,
    )
    from tracker.config import TrackerConfig
    from tracker.errors import TrackerError

    try:
        model = load_siamapn(args.weights)
        inference = dict(model.inference_defaults or {})
        for item in args.inference:
            name, sep, text = item.partition("=")
            if not sep:
                raise ValueError(f"--inference {item!r}: expected NAME=VALUE")
            inference[name.strip()] = yaml.safe_load(text)
        known = {f.name for f in dataclasses.fields(TrackerConfig)}
        unknown = sorted(set(inference) - known)
        if unknown:
            raise ValueError(f"--inference: not TrackerConfig fields: {', '.join(unknown)}")
        TrackerConfig.for_model(model, **inference)  # the values must make a valid config
        card = yaml.safe_load(args.card.read_text(encoding="utf-8")) if args.card else None
    except (TrackerError, OSError, ValueError, TypeError, yaml.YAMLError) as exc:
        print(f"follow export: {exc}", file=sys.stderr)
        return 2
    _, _, source_metadata = extract_state_dict(load_checkpoint_file(args.weights))
    metadata = dict(source_metadata)  # read as safely as the weights (weights_only)
    metadata[INFERENCE_KEY] = inference
    if card is not None:
        metadata["card"] = card
    metadata["exported_from"] = {
        "file": str(args.weights),
        "sha256": hashlib.sha256(Path(args.weights).read_bytes()).hexdigest(),
    }
    model = model.half()
    model.inference_defaults = inference
    save_checkpoint(args.out, model, metadata)
    back = load_siamapn(args.out)  # it loads, strictly, with its constants
    assert back.inference_defaults == inference
    size_mb = args.out.stat().st_size / 1e6
    print(f"{args.out}: {size_mb:.2f} MB, inference {inference}")
    return 0
