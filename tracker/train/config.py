"""``TrainConfig``: every training setting, typed, with unknown keys rejected.

The config is a tree of frozen dataclasses built from a plain mapping (the YAML
loading lives at the command line, since this package imports no YAML library).
Errors raise :class:`TrainConfigError` naming the source file and the dotted field.
"""

from __future__ import annotations

import dataclasses
import os
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Union

from tracker.train.errors import TrainConfigError
from tracker.train.labels import AnchorLabelConfig
from tracker.train.losses import LossWeights
from tracker.train.sampler import SamplerConfig

__all__ = [
    "LAYERS",
    "MOBILE_LAYERS",
    "Architecture",
    "BackboneSchedule",
    "ModelInit",
    "OptimConfig",
    "SourceConfig",
    "TeacherConfig",
    "TrainConfig",
    "ValidationSplit",
    "config_from_mapping",
    "config_to_mapping",
]

LAYERS = ("layer1", "layer2", "layer3", "layer4", "layer5")
MOBILE_LAYERS = tuple(f"features.{i}" for i in range(10))


@dataclass(frozen=True)
class SourceConfig:
    """One training dataset. ``type``: got10k, otb, lasot, coco, sim (a sim export) or
    crop511 (pysot's pre-cropped 511 x 511 form, e.g. ``../shared/data/train-sot``)."""

    type: Literal["got10k", "otb", "lasot", "coco", "sim", "crop511"]
    path: str
    image_dir: str | None = None  # coco only: folder of the images
    weight: float = 1.0  # relative share of the pairs drawn from this source
    frame_range: int = 100  # max frame gap between template and search
    sequences: tuple[str, ...] = ()  # crop511 only: just these sequences (empty: all)
    exclude: tuple[str, ...] = ()  # crop511 only: never these (the validation split)


@dataclass(frozen=True)
class TeacherConfig:
    """A real-trained teacher's response distilled into cls1 and cls2 (training only).

    ``nanotrack_v2``: NanoTrack v2's ONNX pair under OpenCV in the loader workers, on its
    own backbone (any student). ``nanotrack_v2_head``: its head in PyTorch on the student's
    own backbone maps (the ``nanotrack_v2`` mobile backbone; ``weights`` is
    ``nanotrackv2.pth``); while the student's backbone trains, on a frozen copy of it.
    """

    type: Literal["nanotrack_v2", "nanotrack_v2_head"] = "nanotrack_v2"
    model_dir: str = "../shared/models/nanotrack/v2"  # the ONNX pair OpenCV's TrackerNano loads
    weights: str = "../shared/models/nanotrack/v2/nanotrackv2.pth"  # nanotrack_v2_head
    weight: float = 1.0  # of the distillation term beside the hard-label losses


@dataclass(frozen=True)
class ValidationSplit:
    """Sequences kept for model selection and score calibration, never trained on."""

    path: str
    sequences: tuple[str, ...]


@dataclass(frozen=True)
class OptimConfig:
    """SGD and the per-epoch learning-rate table (effective values of the official code)."""

    momentum: float = 0.9
    weight_decay: float = 1e-4
    warmup_epochs: int = 5
    warmup_lr_start: float = 0.0025  # geometric warm-up towards lr_start
    lr_start: float = 0.005  # then log-spaced from lr_start ...
    lr_end: float = 0.00025  # ... to lr_end at the last epoch
    backbone_lr_mult: float = 0.1
    grad_clip_norm: float = 10.0
    max_loss: float = 1e4  # a step with a larger (or non-finite) loss is skipped


@dataclass(frozen=True)
class BackboneSchedule:
    """Backbone frozen (BN in eval mode) before ``unfreeze_epoch``, then these layers train.

    Layer names: ``layer1`` .. ``layer5`` for AlexNet, ``features.0`` .. ``features.9`` for
    the mobile backbones (``features.0`` is the stem).
    """

    unfreeze_epoch: int = 10
    trainable_layers: tuple[str, ...] = ("layer3", "layer4", "layer5")


@dataclass(frozen=True)
class Architecture:
    """The network to build (``tracker.SiamAPNConfig``; the defaults are the official one)."""

    backbone: Literal["alexnet", "nanotrack_v2", "nanotrack_v3"] = "alexnet"
    apn_channels: int = 384
    head_channels: int = 256
    shallow_block: int = 6  # mobile backbones: the block whose output feeds the APN


@dataclass(frozen=True)
class ModelInit:
    """Where the weights start: random, a full checkpoint, or a pretrained backbone file."""

    weights: str | None = None  # siamfollow or official SiamAPN checkpoint
    # state_dict with layerN.M.* keys, or any file with backbone.* keys (nanotrackv2.pth)
    pretrained_backbone: str | None = None
    architecture: Architecture = field(default_factory=Architecture)


@dataclass(frozen=True)
class TrainConfig:
    """Everything a training run needs; relative paths are resolved against a base folder
    (the working directory at the command line)."""

    out_dir: str
    sources: tuple[SourceConfig, ...]
    seed: int = 123456
    epochs: int = 50
    pairs_per_epoch: int = 600_000
    batch_size: int = 62  # per process
    num_workers: int = 2
    device: Literal["auto", "cpu", "cuda"] = "auto"
    precision: Literal["auto", "fp32", "bf16", "fp16"] = "auto"
    threads: int = 0  # torch intra-op threads; 0 keeps torch's default
    checkpoint_every_steps: int = 500
    log_every_steps: int = 10
    export_fp16: bool = True  # store the exported weights as fp16 (half the size)
    model: ModelInit = field(default_factory=ModelInit)
    optim: OptimConfig = field(default_factory=OptimConfig)
    backbone: BackboneSchedule = field(default_factory=BackboneSchedule)
    loss: LossWeights = field(default_factory=LossWeights)
    labels: AnchorLabelConfig = field(default_factory=AnchorLabelConfig)
    sampler: SamplerConfig = field(default_factory=SamplerConfig)
    validation: ValidationSplit | None = None
    teacher: TeacherConfig | None = None

    def __post_init__(self) -> None:
        checks = [
            (self.epochs >= 1, "epochs", "must be >= 1"),
            (self.pairs_per_epoch >= self.batch_size, "pairs_per_epoch", "must be >= batch_size"),
            (self.batch_size >= 1, "batch_size", "must be >= 1"),
            (self.num_workers >= 0, "num_workers", "must be >= 0"),
            (len(self.sources) >= 1, "sources", "needs at least one source"),
            (self.optim.lr_start > 0 and self.optim.lr_end > 0, "optim.lr_start", "must be > 0"),
            (self.optim.warmup_epochs < self.epochs, "optim.warmup_epochs", "must be < epochs"),
            (
                self.sampler.search_size_px >= self.sampler.exemplar_size_px + 8,
                "sampler.search_size_px",
                "must exceed exemplar_size_px by at least one stride",
            ),
        ]
        layers = MOBILE_LAYERS if self.model.architecture.backbone != "alexnet" else LAYERS
        bad_layers = [n for n in self.backbone.trainable_layers if n not in layers]
        checks.append((not bad_layers, "backbone.trainable_layers", f"unknown {bad_layers}"))
        for s in self.sources:
            checks.append(
                (
                    s.type != "coco" or s.image_dir is not None,
                    "sources.image_dir",
                    "coco sources need image_dir",
                )
            )
            checks.append((s.weight > 0, "sources.weight", "must be > 0"))
        for s in self.sources:
            checks.append(
                (
                    s.type == "crop511" or not (s.sequences or s.exclude),
                    "sources.sequences",
                    "sequences and exclude apply to crop511 sources only",
                )
            )
        checks.extend(self._validation_checks())
        if self.teacher is not None:
            checks.append((self.teacher.weight > 0, "teacher.weight", "must be > 0"))
            checks.append(
                (
                    self.teacher.type != "nanotrack_v2_head"
                    or self.model.architecture.backbone == "nanotrack_v2",
                    "teacher.type",
                    "nanotrack_v2_head runs on the student's maps: it needs "
                    "model.architecture.backbone nanotrack_v2",
                )
            )
        for ok, name, why in checks:
            if not ok:
                raise TrainConfigError(f"{name}: {why}")

    def _validation_checks(self) -> list[tuple[bool, str, str]]:
        """A validation sequence may not be drawn by any source reading the same folder."""
        val = self.validation
        if val is None:
            return []
        checks = [(len(val.sequences) >= 1, "validation.sequences", "needs at least one")]
        here = os.path.normpath(val.path)
        for i, s in enumerate(self.sources):
            if os.path.normpath(s.path) != here:
                continue
            drawn = [
                n
                for n in val.sequences
                if n not in s.exclude and (not s.sequences or n in s.sequences)
            ]
            checks.append(
                (
                    not drawn,
                    f"sources[{i}].exclude",
                    f"validation sequences {drawn[:3]} would be trained on",
                )
            )
        return checks

    def resolve(self, path: str | None, base: Path) -> Path | None:
        """``path`` relative to ``base`` unless absolute."""
        if path is None:
            return None
        p = Path(path).expanduser()
        return p if p.is_absolute() else base / p


def _convert(tp: Any, value: Any, where: str) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        last: TrainConfigError | None = None
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _convert(arg, value, where)
            except TrainConfigError as exc:
                last = exc
        raise last or TrainConfigError(f"{where}: invalid value {value!r}")
    if origin is Literal:
        if value not in args:
            raise TrainConfigError(f"{where}: must be one of {list(args)}, got {value!r}")
        return value
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise TrainConfigError(f"{where}: expected a list, got {type(value).__name__}")
        return tuple(_convert(args[0], v, f"{where}[{i}]") for i, v in enumerate(value))
    if dataclasses.is_dataclass(tp):
        return _build(tp, value, where)
    if tp is bool:
        if not isinstance(value, bool):
            raise TrainConfigError(f"{where}: expected true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise TrainConfigError(f"{where}: expected an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise TrainConfigError(f"{where}: expected a number, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise TrainConfigError(f"{where}: expected a string, got {value!r}")
        return value
    raise TrainConfigError(f"{where}: unsupported field type {tp!r}")


def _build(cls: Any, data: Any, where: str) -> Any:
    if not isinstance(data, dict):
        raise TrainConfigError(
            f"{where or 'config'}: expected a mapping, got {type(data).__name__}"
        )
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        prefix = f"{where}." if where else ""
        raise TrainConfigError(f"{prefix}{unknown[0]}: unknown field (allowed: {sorted(names)})")
    kwargs = {}
    for f in dataclasses.fields(cls):
        key = f"{where}.{f.name}" if where else f.name
        if f.name in data:
            kwargs[f.name] = _convert(hints[f.name], data[f.name], key)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise TrainConfigError(f"{key}: required field missing")
    try:
        return cls(**kwargs)
    except TrainConfigError as exc:
        prefix = f"{where}." if where and not str(exc).startswith(where) else ""
        raise TrainConfigError(f"{prefix}{exc}") from exc
    except (TypeError, ValueError) as exc:
        raise TrainConfigError(f"{where or 'config'}: {exc}") from exc


def config_from_mapping(data: Any, source: str = "<config>") -> TrainConfig:
    """Validate ``data`` into a :class:`TrainConfig`; errors read ``source: field: reason``."""
    try:
        cfg: TrainConfig = _build(TrainConfig, data, "")
    except TrainConfigError as exc:
        raise TrainConfigError(f"{source}: {exc}") from exc
    return cfg


def config_to_mapping(config: TrainConfig) -> dict[str, Any]:
    """Plain nested dict of ``config`` (tuples as lists), stored in checkpoints."""

    def plain(v: Any) -> Any:
        if isinstance(v, tuple):
            return [plain(x) for x in v]
        if isinstance(v, dict):
            return {k: plain(x) for k, x in v.items()}
        return v

    return typing.cast(dict[str, Any], plain(dataclasses.asdict(config)))
