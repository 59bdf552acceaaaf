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

import os
import re
import sys
from collections.abc import Mapping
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
KERNEL_PATH_VARIABLES = (
    "ATEN_CPU_CAPABILITY",
    "MKL_CBWR",
    "MKL_ENABLE_INSTRUCTIONS",
    "NUMBA_CPU_NAME",
)
KERNEL_PATHS: dict[str, dict[str, str]] = {
    "native": {},
    "narrow": {
        "ATEN_CPU_CAPABILITY": "default",
        "MKL_CBWR": "COMPATIBLE",
        "NUMBA_CPU_NAME": "generic",
    },
}
"""`TrainConfig.kernel_paths` -> the variables its training process starts with. ``native``:
none, every kernel takes the widest path of the CPU. ``narrow``: torch's elementwise kernels
unvectorized, MKL's products on its SSE2 path (conditional numerical reproducibility,
"compatible") and numba's kernels for a generic x86-64: the floats of a CPU without AVX2, on
any x86-64 CPU. (``MKL_ENABLE_INSTRUCTIONS`` changes no float of training with torch 2.13.)"""


class KernelPathError(RuntimeError):
    """A run's kernel paths (`KERNEL_PATHS`) are not those of the process that would train it."""


def kernel_paths_environment(name: str) -> dict[str, str]:
    """The environment variables a process needs before torch, MKL and numba load, for runs of
    ``kernel_paths = name``."""
    if name not in KERNEL_PATHS:
        raise ValueError(f"kernel_paths must be one of {', '.join(KERNEL_PATHS)}, got {name!r}")
    return dict(KERNEL_PATHS[name])


def process_kernel_paths(environ: Mapping[str, str] | None = None) -> str | None:
    """The `KERNEL_PATHS` name whose variables are exactly those set in ``environ`` (this
    process's environment by default), None when none is (a variable of another value)."""
    environ = os.environ if environ is None else environ
    forced = {name: environ[name] for name in KERNEL_PATH_VARIABLES if name in environ}
    return next((name for name, wanted in KERNEL_PATHS.items() if forced == wanted), None)


def require_kernel_paths(name: str) -> None:
    """Refuse to train a run of ``kernel_paths = name`` in a process started otherwise: its
    floats would be those of other kernel paths under its key."""
    if process_kernel_paths() == name:
        return
    wanted = " ".join(f"{k}={v}" for k, v in kernel_paths_environment(name).items())
    forced = cpu_tags()["kernel_paths"]
    raise KernelPathError(
        f"this run trains with kernel_paths={name!r}: its process must start with "
        f"{wanted or 'none of ' + ', '.join(KERNEL_PATH_VARIABLES)} set, this one has {forced} "
        "(`platform sweep` and `platform train` start their processes so)"
    )


def set_kernel_paths(name: str) -> None:
    """Set ``name``'s variables in this process (and clear the others), before torch, MKL or
    numba are imported: the first thing a worker process does. Refused once they are."""
    loaded = [module for module in ("torch", "numba") if module in sys.modules]
    if loaded and process_kernel_paths() != name:
        raise KernelPathError(
            f"kernel_paths={name!r} cannot be set in a process that has imported "
            f"{' and '.join(loaded)}: their kernels' paths are chosen when they load"
        )
    for variable in KERNEL_PATH_VARIABLES:
        os.environ.pop(variable, None)
    os.environ.update(kernel_paths_environment(name))


def cpu_tags() -> dict[str, str]:
    """What a run's floats depend on beyond its code and config: the CPU's model, the vector
    instructions torch's kernels use on it, and any variable set to narrow the kernels' paths
    ("native" when none is). Training is bit-identical only where these agree."""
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
