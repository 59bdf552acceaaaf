"""Where a run trains: the learner's device and the device of the policy that collects.

The simulation always runs on the CPU (pymunk). The learner (TRPO update, value fit, GAE) runs
on ``device``; the copy of the policy that picks actions during collection runs on
``rollout_device``, where a batch of ``n_envs x n_agents`` windows per control step is fastest
(on the CPU by default: it avoids a host-device round trip every step; see
``benchmarks/train_iteration.py``, which times both).

Names: ``auto`` (CUDA when available, else the CPU), ``cpu``, ``cuda`` or ``cuda:N``. Where a
run trains is not what it trains: these fields are not part of a cell's run key and are recorded
as tags, not params, so the same cell may be trained or resumed on another machine.

Importing this module does not import torch (the configuration checks names with it).
"""

from __future__ import annotations

import re
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import torch

DEVICE_CHOICES = ("auto", "cpu", "cuda")
PLACEMENT_FIELDS = ("device", "rollout_device")  # TrainConfig fields that say where, not what
_DEVICE_NAME = re.compile(r"^(auto|cpu|cuda(:\d+)?)$")


def check_device_name(name: object) -> None:
    """Raise ValueError unless ``name`` is ``auto``, ``cpu``, ``cuda`` or ``cuda:N``."""
    if not isinstance(name, str) or not _DEVICE_NAME.match(name):
        raise ValueError(f"device must be auto, cpu, cuda or cuda:N, got {name!r}")


def resolve_device(name: str) -> torch.device:
    """The torch device for a device name; ``auto`` is CUDA when available, else the CPU."""
    import torch

    check_device_name(name)
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    device = torch.device(name)
    if device.type == "cuda":
        if not torch.cuda.is_available():
            why = "this torch has no CUDA" if torch.version.cuda is None else "no GPU is visible"
            raise ValueError(f"device {name!r} requested but CUDA is not available ({why})")
        index = device.index or 0
        if index >= torch.cuda.device_count():
            raise ValueError(
                f"device {name!r} requested but only {torch.cuda.device_count()} GPU(s) are visible"
            )
        return torch.device("cuda", index)
    return device


def describe_device(device: torch.device) -> str:
    """``cpu`` or e.g. ``cuda:0 (NVIDIA H100 80GB HBM3)``: the tag a run records."""
    import torch

    if device.type == "cuda":
        index = device.index or 0
        return f"cuda:{index} ({torch.cuda.get_device_name(index)})"
    return str(device)


def to_cpu(value):
    """A copy of nested dicts/lists/tuples with every tensor on the CPU (checkpoints load
    anywhere, even with a plain ``torch.load``)."""
    import torch

    if isinstance(value, torch.Tensor):
        return value.detach().cpu()
    if isinstance(value, dict):
        return {k: to_cpu(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return type(value)(to_cpu(v) for v in value)
    return value


# Environment variables that force the CPU kernels onto narrower instruction paths (what
# another kind of CPU would take); a run records which were set (`cpu_tags`).
KERNEL_PATH_VARIABLES = ("ATEN_CPU_CAPABILITY", "MKL_ENABLE_INSTRUCTIONS", "NUMBA_CPU_NAME")


def cpu_tags() -> dict[str, str]:
    """What a run's floats depend on beyond its code and config: the CPU's model, the vector
    instructions torch's kernels use on it, and any variable set to narrow the kernels' paths
    ("native" when none is). Training is bit-identical only where these agree."""
    import os
    import platform

    import torch

    model = platform.processor() or "unknown"
    try:
        with open("/proc/cpuinfo") as info:
            model = next(
                line.split(":", 1)[1].strip() for line in info if line.startswith("model name")
            )
    except (OSError, StopIteration):
        pass
    forced = [f"{name}={os.environ[name]}" for name in KERNEL_PATH_VARIABLES if name in os.environ]
    return {
        "cpu": model,
        "cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "kernel_paths": ", ".join(forced) or "native",
    }
