"""Device, precision and multi-process (``torchrun``) setup for training."""

from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass
from pathlib import Path

import torch
import torch.distributed as dist

__all__ = [
    "DistContext",
    "autocast_context",
    "cpu_has_amx",
    "init_distributed",
    "resolve_device",
    "resolve_precision",
]


def cpu_has_amx() -> bool:
    """Whether this CPU has AMX bf16 tiles (Linux ``/proc/cpuinfo`` or torch's probe)."""
    if "AMX" in torch.backends.cpu.get_cpu_capability().upper():
        return True
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return False
    return "amx_bf16" in text


def resolve_device(name: str, local_rank: int = 0) -> torch.device:
    """``auto`` picks CUDA when present; ``cuda`` without a GPU is an error."""
    if name == "cpu" or (name == "auto" and not torch.cuda.is_available()):
        return torch.device("cpu")
    if not torch.cuda.is_available():
        raise RuntimeError("device: cuda asked for but torch sees no CUDA device")
    return torch.device("cuda", local_rank)


def resolve_precision(name: str, device: torch.device) -> str:
    """``auto``: bf16 on CUDA where supported (else fp16), bf16 on AMX CPUs, else fp32."""
    if name != "auto":
        if name == "fp16" and device.type != "cuda":
            raise RuntimeError("precision: fp16 needs CUDA; use bf16 or fp32 on a CPU")
        return name
    if device.type == "cuda":
        return "bf16" if torch.cuda.is_bf16_supported() else "fp16"
    return "bf16" if cpu_has_amx() else "fp32"


def autocast_context(
    device: torch.device, precision: str
) -> contextlib.AbstractContextManager[None]:
    """The autocast region of the forward pass for ``precision`` (a no-op for fp32)."""
    if precision == "fp32":
        return contextlib.nullcontext()
    dtype = torch.bfloat16 if precision == "bf16" else torch.float16
    return torch.autocast(device_type=device.type, dtype=dtype)


@dataclass(frozen=True)
class DistContext:
    """This process's place in a ``torchrun`` job (a single process by default)."""

    rank: int = 0
    world_size: int = 1
    local_rank: int = 0

    @property
    def is_main(self) -> bool:
        """Whether this process writes logs and checkpoints."""
        return self.rank == 0

    @property
    def distributed(self) -> bool:
        """Whether more than one process takes part."""
        return self.world_size > 1


def init_distributed(device_name: str) -> DistContext:
    """Join the process group when launched by ``torchrun`` with ``WORLD_SIZE > 1``.

    A plain ``python`` run (no ``WORLD_SIZE``) stays a single process and touches no
    process group.
    """
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return DistContext()
    rank = int(os.environ["RANK"])
    local = int(os.environ.get("LOCAL_RANK", "0"))
    use_cuda = device_name != "cpu" and torch.cuda.is_available()
    if not dist.is_initialized():
        if use_cuda:
            torch.cuda.set_device(local)
        dist.init_process_group(backend="nccl" if use_cuda else "gloo")
    return DistContext(rank=rank, world_size=world, local_rank=local)
