"""Which update backend a run uses (``update_backend``: auto, autograd or fast).

``autograd`` (`swarmcomm.learn.update.backend.AutogradBackend`) is the definition and is
correct for every network; ``fast`` (`swarmcomm.learn.accelerate.backend.FastBackend`)
computes the same quantities for the networks the accelerators support, and refuses others;
``auto`` takes ``fast`` where the policy and the value network are both supported, else
``autograd``.
"""

from torch import nn

from swarmcomm.learn.accelerate.backend import FAST
from swarmcomm.learn.accelerate.stages import Unsupported, supports
from swarmcomm.learn.config import UPDATE_BACKENDS
from swarmcomm.learn.models.value import ValueNet
from swarmcomm.learn.update.backend import AUTOGRAD, UpdateBackend


def choose_backend(
    setting: str, policy: nn.Module, value: nn.Module | None = None
) -> tuple[UpdateBackend, str]:
    """The backend for ``setting`` and the networks, and one line saying why.

    A value that is not a history network (the centralized critic) is fitted by autograd under
    either backend and does not take part in the choice.

    Raises:
        Unsupported: ``setting`` is ``fast`` and the accelerators do not support a network.
    """
    if setting not in UPDATE_BACKENDS:
        raise ValueError(f"update_backend must be one of {', '.join(UPDATE_BACKENDS)}")
    if setting == "autograd":
        return AUTOGRAD, "autograd, as asked"
    problems = unsupported(policy, value)
    if not problems:
        return FAST, f"fast, as {'asked' if setting == 'fast' else 'the networks are supported'}"
    if setting == "fast":
        raise Unsupported(f"update_backend fast does not support this network: {problems}")
    return AUTOGRAD, f"autograd: the fast path does not support the network ({problems})"


def unsupported(policy: nn.Module, value: nn.Module | None) -> str:
    """What the accelerators do not support in the policy and a history value, as one line
    (empty when both are supported)."""
    policy_problems = supports(policy)
    value_problems = supports(value) if isinstance(value, ValueNet) else []
    if policy_problems == value_problems:
        return "; ".join(policy_problems) + (" (policy and value)" if policy_problems else "")
    problems = [f"policy: {problem}" for problem in policy_problems]
    problems += [f"value: {problem}" for problem in value_problems]
    return "; ".join(problems)


__all__ = ["Unsupported", "choose_backend", "unsupported"]
