"""``follow export onnx --weights W --out DIR``: SiamAPN as template and search ONNX graphs."""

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
    onnx.add_argument(
        "--weights", default=None, help="checkpoint (default: the shipped weights/siamapn-sim.pt)"
    )
    onnx.add_argument("--out", type=Path, required=True, help="output folder")
    p.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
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
