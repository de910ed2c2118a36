"""Turn the config's ``sources`` into pair sources by reading each dataset once."""

from __future__ import annotations

from pathlib import Path

from tracker.train.config import SourceConfig, TrainConfig
from tracker.train.datasets import (
    VideoSequence,
    read_coco,
    read_crop511,
    read_got10k,
    read_lasot,
    read_otb,
)
from tracker.train.errors import DatasetError
from tracker.train.sampler import PairSource

__all__ = ["build_sources", "read_source"]


def read_source(source: SourceConfig, base: Path) -> list[VideoSequence]:
    """The sequences of one configured source (``sim`` is a GOT-10k-style export)."""
    path = Path(source.path).expanduser()
    path = path if path.is_absolute() else base / path
    if not path.exists():
        raise DatasetError(f"{path}: training source {source.type!r} not found")
    if source.type in ("got10k", "sim"):
        return read_got10k(path)
    if source.type == "crop511":
        return read_crop511(path, source.sequences, source.exclude)
    if source.type == "otb":
        return read_otb(path)
    if source.type == "lasot":
        return read_lasot(path)
    image_dir = Path(source.image_dir or "")
    image_dir = image_dir if image_dir.is_absolute() else base / image_dir
    return read_coco(path, image_dir)


def build_sources(config: TrainConfig, base: Path) -> list[PairSource]:
    """One :class:`PairSource` per configured source."""
    out = []
    for i, src in enumerate(config.sources):
        seqs = read_source(src, base)
        name = f"{i}:{src.type}:{Path(src.path).name}"
        out.append(PairSource(name, tuple(seqs), src.weight, src.frame_range))
    return out
