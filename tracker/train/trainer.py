"""The SiamAPN training loop: one process, or one of several under ``torchrun``.

Data and labels are pure functions of ``(seed, step)`` (see :mod:`tracker.train.sampler`),
so a resumed run continues exactly where the checkpoint was written.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import os
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn.parallel import DistributedDataParallel
from torch.utils.data import DataLoader

from tracker.checkpoint import load_backbone_weights, load_siamapn, save_checkpoint
from tracker.errors import CheckpointError
from tracker.inference import fold_batchnorm
from tracker.models import SiamAPN, SiamAPNConfig, build_siamapn
from tracker.models.mobilenet import NanoTrackBackbone
from tracker.train.config import TrainConfig, config_to_mapping
from tracker.train.errors import TrainError
from tracker.train.geometry import AnchorGrid, anchors_from_shape_map
from tracker.train.labels import anchor_targets, static_targets
from tracker.train.losses import LossBreakdown, siamapn_loss
from tracker.train.nanotrack_teacher import TorchNanoTrackTeacher
from tracker.train.progress import CsvLog, ProgressLine
from tracker.train.runtime import (
    DistContext,
    autocast_context,
    resolve_device,
    resolve_precision,
)
from tracker.train.sampler import PairSampler, PairSource
from tracker.train.schedule import EpochLRSchedule, apply_backbone_phase, trainable_backbone_layers
from tracker.train.sources import build_sources
from tracker.train.teacher import NanoTrackTeacher, distillation_loss

__all__ = ["STATE_FORMAT", "StepResult", "Trainer", "grid_for_search_size"]

STATE_FORMAT = "siamfollow-train-state"
_APN_SCALE_SEARCH_PX = 287  # D is always divided by 287 // 2, so weights run at 287


def grid_for_search_size(
    search_px: int, exemplar_px: int = 127, model: SiamAPNConfig | None = None
) -> AnchorGrid:
    """Score-map layout of ``model`` (the official one by default) for a search size.

    21 cells at offset 63 for the official 287; 11 cells of 16 px at offset 47 for the
    mobile models at 255. The APN scale stays the model's own (143 px officially) whatever
    the search size, so the weights run unchanged at the model's native search crop.
    """
    arch = model or SiamAPNConfig()
    stride = arch.stride_px
    size = (search_px - exemplar_px) // stride + 1 + 2 * arch.search_padding
    offset = search_px // 2 - stride * (size // 2)
    return _ScaledGrid(search_px, stride, offset, size, arch.shape_scale_px)


@dataclass(frozen=True)
class _ScaledGrid(AnchorGrid):
    """A grid whose APN scale is the model's (143 px officially) whatever the search size."""

    shape_scale_px: float = float(_APN_SCALE_SEARCH_PX // 2)

    @property
    def scale_px(self) -> float:
        return self.shape_scale_px


@dataclass(frozen=True)
class StepResult:
    """What one optimiser step did."""

    step: int
    epoch: int
    lr: float
    scalars: dict[str, float]
    grad_norm: float
    skipped: bool
    seconds: float


class Trainer:
    """Builds the model, data and optimiser from a :class:`TrainConfig` and trains."""

    def __init__(
        self,
        config: TrainConfig,
        base_dir: Path,
        sources: list[PairSource] | None = None,
        dist: DistContext | None = None,
        show_progress: bool = True,
    ) -> None:
        self.cfg = config
        self.base_dir = Path(base_dir)
        self.dist = dist or DistContext()
        out = config.resolve(config.out_dir, self.base_dir)
        assert out is not None
        self.out_dir = out
        self.device = resolve_device(config.device, self.dist.local_rank)
        self.precision = resolve_precision(config.precision, self.device)
        if config.threads > 0:
            torch.set_num_threads(config.threads)
        arch = SiamAPNConfig(**dataclasses.asdict(config.model.architecture))
        self.grid = grid_for_search_size(
            config.sampler.search_size_px, config.sampler.exemplar_size_px, arch
        )
        self.sampler = PairSampler(
            sources if sources is not None else build_sources(config, self.base_dir),
            config.sampler,
            config.pairs_per_epoch,
            config.seed,
            teacher=self._teacher_factory(),
        )
        torch.manual_seed(config.seed)
        self.model: SiamAPN = build_siamapn(arch)
        self._init_weights()
        self.model.to(self.device)
        self.teacher_backbone: NanoTrackBackbone | None = None
        self._frozen_backbone: nn.Module | None = None
        self.head_teacher = self._head_teacher()

        self.schedule = EpochLRSchedule(config.optim, config.epochs)
        self.global_batch = config.batch_size * self.dist.world_size
        self.steps_per_epoch = max(1, config.pairs_per_epoch // self.global_batch)
        self.total_steps = self.steps_per_epoch * config.epochs
        self.step = 0
        self.phase: tuple[str, ...] | None = None
        self.optimizer: torch.optim.SGD | None = None
        self.net: nn.Module = self.model
        self.scaler = torch.amp.GradScaler("cuda") if self.precision == "fp16" else None
        self.progress = ProgressLine(enabled=show_progress and self.dist.is_main)
        self.log = CsvLog(self.out_dir / "log.csv") if self.dist.is_main else None
        self._enter_phase(0)

    # -- set-up -------------------------------------------------------------------------

    def _init_weights(self) -> None:
        init = self.cfg.model
        weights = self.cfg.resolve(init.weights, self.base_dir)
        if weights is not None:
            start = load_siamapn(weights)
            if start.config != self.model.config:
                raise TrainError(
                    f"{weights}: the weights are a {start.config} network, the config asks "
                    f"for {self.model.config} (model.architecture)"
                )
            self.model.load_state_dict(start.state_dict())
        backbone = self.cfg.resolve(init.pretrained_backbone, self.base_dir)
        if backbone is not None and self.model.config.mobile:
            try:
                load_backbone_weights(self.model.backbone, backbone)
            except CheckpointError as exc:
                raise TrainError(str(exc)) from exc
        elif backbone is not None:
            state = torch.load(backbone, map_location="cpu", weights_only=True)
            state = state.get("state_dict", state)
            state = {
                k.removeprefix("module.").removeprefix("backbone."): v for k, v in state.items()
            }
            missing, unexpected = self.model.backbone.load_state_dict(state, strict=False)
            missing = [k for k in missing if not k.endswith("num_batches_tracked")]
            if missing or unexpected:
                raise TrainError(
                    f"{backbone}: backbone keys differ: missing {missing[:6]}, "
                    f"unexpected {unexpected[:6]}"
                )

    def _head_teacher(self) -> TorchNanoTrackTeacher | None:
        """NanoTrack v2's head on the student's maps (``nanotrack_v2_head``), or None."""
        teacher = self.cfg.teacher
        if teacher is None or teacher.type != "nanotrack_v2_head":
            return None
        weights = self.cfg.resolve(teacher.weights, self.base_dir)
        assert weights is not None
        g = self.grid
        centres = g.stride_px * np.arange(g.size) + g.offset_px
        head = TorchNanoTrackTeacher(weights, centres, self.cfg.sampler.search_size_px)
        # the backbone the teacher was trained with, for when the student's trains
        self.teacher_backbone = NanoTrackBackbone("v2", self.model.config.shallow_block)
        load_backbone_weights(self.teacher_backbone, weights)
        self.teacher_backbone.eval().to(self.device)
        for p in self.teacher_backbone.parameters():
            p.requires_grad = False
        return head.to(self.device)

    def _teacher_factory(self) -> Callable[[], NanoTrackTeacher] | None:
        """Builds the teacher where the pairs are made (each loader worker); checked now."""
        teacher = self.cfg.teacher
        if teacher is None or teacher.type != "nanotrack_v2":
            return None
        model_dir = self.cfg.resolve(teacher.model_dir, self.base_dir)
        assert model_dir is not None
        g = self.grid
        centres = g.stride_px * np.arange(g.size) + g.offset_px
        factory = functools.partial(
            NanoTrackTeacher, model_dir, centres, self.cfg.sampler.search_size_px
        )
        factory()  # a missing graph fails here, not in a worker
        return factory

    @property
    def epoch(self) -> int:
        """The epoch of the next step."""
        return self.step // self.steps_per_epoch

    def _enter_phase(self, epoch: int) -> None:
        """Freeze or unfreeze the backbone for ``epoch``; rebuild the optimiser on a change."""
        self._enter_layers(trainable_backbone_layers(self.cfg.backbone, epoch))

    def _enter_layers(self, trainable: tuple[str, ...]) -> None:
        if trainable == self.phase:
            return
        self.phase = trainable
        self._frozen_backbone = None  # rebuilt from the current weights when next frozen
        self._set_modes()
        o = self.cfg.optim
        groups: list[dict[str, Any]] = []
        for module, mult in (
            (self.model.backbone, o.backbone_lr_mult),
            (self.model.new, 1.0),
            (self.model.grader, 1.0),
        ):
            params = [p for p in module.parameters() if p.requires_grad]
            if params:
                groups.append({"params": params, "lr_mult": mult, "lr": 0.0})
        self.optimizer = torch.optim.SGD(
            groups, lr=0.0, momentum=o.momentum, weight_decay=o.weight_decay
        )
        self.net = self.model
        if self.dist.distributed:
            ids = [self.device.index] if self.device.type == "cuda" else None
            self.net = DistributedDataParallel(self.model, device_ids=ids)

    def _set_modes(self) -> None:
        self.model.train()
        apply_backbone_phase(self.model.backbone, self.phase or ())

    # -- one step -----------------------------------------------------------------------

    def _label_generator(self, step: int) -> torch.Generator:
        g = torch.Generator(device=self.device)
        g.manual_seed((self.cfg.seed * 1_000_003 + step * 7919 + self.dist.rank) % (2**63))
        return g

    def compute_losses(self, batch: dict[str, torch.Tensor], step: int) -> LossBreakdown:
        """Forward ``batch`` and return the loss terms with labels drawn for ``step``."""
        template = batch["template"].to(self.device, non_blocking=True).float()
        search = batch["search"].to(self.device, non_blocking=True).float()
        box = batch["box"].to(self.device, non_blocking=True).float()
        frozen = not self.phase  # the whole backbone is frozen: its maps need no graph
        teacher_fg = None
        with autocast_context(self.device, self.precision):
            maps = None
            if frozen:
                maps = self._frozen_maps(template, search)
            if self.head_teacher is not None:
                if maps is not None:
                    teacher_maps = (maps[0][1], maps[1][1])
                else:
                    bb = self.teacher_backbone
                    assert bb is not None
                    with torch.no_grad():
                        teacher_maps = (bb(template)[1], bb(search)[1])
                teacher_fg = self.head_teacher(*teacher_maps)
            outputs = self.net(template, search, maps)
        gen = self._label_generator(step)
        anchors = anchors_from_shape_map(outputs.shape, self.grid)
        negative = batch["negative"].to(self.device)
        static = static_targets(box, self.grid, gen, self.cfg.labels, negative)
        anchor = anchor_targets(anchors, box, self.grid, gen, self.cfg.labels, negative)
        losses = siamapn_loss(outputs, static, anchor, anchors, self.cfg.loss)
        if teacher_fg is None and "teacher_fg" in batch:
            teacher_fg = batch["teacher_fg"]
        if self.cfg.teacher is None or teacher_fg is None:
            return losses
        target = teacher_fg.to(self.device).float()
        distill = distillation_loss(outputs.cls1, target) + distillation_loss(outputs.cls2, target)
        return dataclasses.replace(
            losses,
            total=losses.total + self.cfg.teacher.weight * distill,
            distill=distill.detach(),
        )

    def _frozen_maps(
        self, template: torch.Tensor, search: torch.Tensor
    ) -> tuple[tuple[torch.Tensor, torch.Tensor], tuple[torch.Tensor, torch.Tensor]]:
        """Backbone maps of a frozen backbone: no graph, BatchNorm folded, channels-last
        (the same function as the backbone's eval mode, computed about twice as fast)."""
        if self._frozen_backbone is None:
            net = fold_batchnorm(copy.deepcopy(self.model.backbone).eval())
            self._frozen_backbone = net.to(memory_format=torch.channels_last)  # type: ignore[call-overload]
            for p in self._frozen_backbone.parameters():
                p.requires_grad = False
        net = self._frozen_backbone
        with torch.no_grad():
            z = net(template.contiguous(memory_format=torch.channels_last))
            x = net(search.contiguous(memory_format=torch.channels_last))
        return (z, x)

    def train_step(self, batch: dict[str, torch.Tensor]) -> StepResult:
        """One SGD step on ``batch``; skipped when the loss or the gradient is not finite.

        A skipped step changes no weight and no BatchNorm statistic.
        """
        t0 = time.perf_counter()
        self._enter_phase(self.epoch)
        self._set_modes()
        assert self.optimizer is not None
        lr = self.schedule.lr(self.epoch)
        for group in self.optimizer.param_groups:
            group["lr"] = lr * group["lr_mult"]
        self.optimizer.zero_grad(set_to_none=True)
        buffers = {k: v.clone() for k, v in self.model.named_buffers()}
        losses = self.compute_losses(batch, self.step)
        total = float(losses.total.detach())
        skipped = not math.isfinite(total) or total > self.cfg.optim.max_loss
        grad_norm = float("nan")
        if not skipped:
            params = [p for g in self.optimizer.param_groups for p in g["params"]]
            if self.scaler is not None:
                self.scaler.scale(losses.total).backward()
                self.scaler.unscale_(self.optimizer)
            else:
                losses.total.backward()
            grad_norm = float(torch.nn.utils.clip_grad_norm_(params, self.cfg.optim.grad_clip_norm))
            if not math.isfinite(grad_norm):
                skipped = True
                self.optimizer.zero_grad(set_to_none=True)
                if self.scaler is not None:
                    self.scaler.update()
            elif self.scaler is not None:
                self.scaler.step(self.optimizer)
                self.scaler.update()
            else:
                self.optimizer.step()
        if skipped:  # a bad batch must not leave NaN in the BatchNorm statistics either
            with torch.no_grad():
                for k, v in self.model.named_buffers():
                    v.copy_(buffers[k])
        result = StepResult(
            self.step,
            self.epoch,
            lr,
            losses.scalars(),
            grad_norm,
            skipped,
            time.perf_counter() - t0,
        )
        self.step += 1
        return result

    # -- the loop -----------------------------------------------------------------------

    def _batches(self, epoch: int, first_step: int) -> Iterator[dict[str, torch.Tensor]]:
        self.sampler.set_epoch(epoch)
        b, gb, rank = self.cfg.batch_size, self.global_batch, self.dist.rank
        index_batches = [
            [s * gb + rank * b + k for k in range(b)]
            for s in range(first_step, self.steps_per_epoch)
        ]
        loader = DataLoader(
            self.sampler,
            batch_sampler=index_batches,
            num_workers=self.cfg.num_workers,
            pin_memory=self.device.type == "cuda",
        )
        yield from loader

    def fit(
        self, max_steps: int | None = None, max_seconds: float | None = None
    ) -> list[StepResult]:
        """Train until the last epoch, or ``max_steps`` more steps, or ``max_seconds``.

        Returns the steps run. The time limit is checked after each step.
        """
        results: list[StepResult] = []
        last_time = time.perf_counter()
        deadline = None if max_seconds is None else last_time + max_seconds

        def more() -> bool:
            if max_steps is not None and len(results) >= max_steps:
                return False
            return deadline is None or time.perf_counter() < deadline

        while self.step < self.total_steps and more():
            epoch = self.epoch
            for batch in self._batches(epoch, self.step - epoch * self.steps_per_epoch):
                result = self.train_step(batch)
                now = time.perf_counter()
                pairs_per_s = self.global_batch / max(now - last_time, 1e-9)
                last_time = now
                results.append(result)
                self._report(result, pairs_per_s)
                if self.step % self.cfg.checkpoint_every_steps == 0:
                    self.save_state()
                if not more():
                    break
            if self.step % self.steps_per_epoch == 0:
                self.save_state()
                if self.dist.is_main:
                    done = self.epoch - 1
                    self.export_weights(self.out_dir / f"weights_epoch_{done:03d}.pt", {})
        self.progress.close()
        return results

    def _report(self, r: StepResult, pairs_per_s: float) -> None:
        row = {
            "step": r.step,
            "epoch": r.epoch,
            "lr": r.lr,
            **r.scalars,
            "grad_norm": r.grad_norm,
            "skipped": int(r.skipped),
            "pairs_per_s": pairs_per_s,
        }
        if self.log is not None and (r.step % self.cfg.log_every_steps == 0 or r.skipped):
            self.log.write(row)
        self.progress.update(r.step + 1, self.total_steps, r.epoch, r.scalars["loss"], pairs_per_s)

    # -- state --------------------------------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume: model, optimiser, scaler, schedule, RNG, counters."""
        assert self.optimizer is not None
        rng: dict[str, Any] = {"torch": torch.get_rng_state()}
        if torch.cuda.is_available():
            rng["cuda"] = torch.cuda.get_rng_state_all()
        return {
            "format": STATE_FORMAT,
            "version": 1,
            "step": self.step,
            "epoch": self.epoch,
            "phase": list(self.phase or ()),
            "config": config_to_mapping(self.cfg),
            "model": {k: v.detach().cpu() for k, v in self.model.state_dict().items()},
            "optimizer": self.optimizer.state_dict(),
            "scaler": self.scaler.state_dict() if self.scaler is not None else None,
            "schedule": self.schedule.state_dict(),
            "rng": rng,
        }

    def save_state(self, path: Path | None = None) -> Path | None:
        """Write the training state atomically (main process only); returns the path."""
        if not self.dist.is_main:
            return None
        target = path or self.out_dir / "last.pt"
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = target.with_suffix(".tmp")
        torch.save(self.state_dict(), tmp)
        os.replace(tmp, target)
        return target

    def load_state(self, path: Path) -> None:
        """Resume from a file written by :meth:`save_state`."""
        try:
            state = torch.load(path, map_location="cpu", weights_only=True)
        except (OSError, RuntimeError) as exc:
            raise TrainError(f"{path}: cannot read training state ({exc})") from exc
        if not isinstance(state, dict) or state.get("format") != STATE_FORMAT:
            raise TrainError(f"{path}: not a siamfollow training state")
        self.model.load_state_dict(state["model"])
        self.step = int(state["step"])
        self.phase = None
        self._enter_layers(tuple(state["phase"]))
        assert self.optimizer is not None
        self.optimizer.load_state_dict(state["optimizer"])
        if self.scaler is not None and state.get("scaler"):
            self.scaler.load_state_dict(state["scaler"])
        torch.set_rng_state(state["rng"]["torch"])
        if "cuda" in state["rng"] and torch.cuda.is_available():
            torch.cuda.set_rng_state_all(state["rng"]["cuda"])

    def export_weights(self, path: Path, metadata: dict[str, Any]) -> None:
        """Write the model in the siamfollow checkpoint format (fp16 if configured)."""
        model = copy.deepcopy(self.model).cpu().eval()
        if self.cfg.export_fp16:
            model = model.half()
        info = {
            "step": self.step,
            "epoch": self.epoch,
            "pairs_seen": self.step * self.global_batch,
            "precision": self.precision,
            "storage": "fp16" if self.cfg.export_fp16 else "fp32",
            "train_config": config_to_mapping(self.cfg),
            **metadata,
        }
        save_checkpoint(path, model, info)
