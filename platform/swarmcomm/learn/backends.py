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
    setting: str, policy: nn.Module, value: nn.Module | None = None, network: str = ""
) -> tuple[UpdateBackend, str]:
    """The backend for ``setting`` and the networks, and one line saying why (``network``:
    the networks' registered name, for the messages).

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
    named = f"network {network!r}" if network else "this network"
    if setting == "fast":
        raise Unsupported(f"update_backend fast does not support {named}: {problems}")
    return AUTOGRAD, f"autograd: the fast path does not support {named} ({problems})"


def unsupported(policy: nn.Module, value: nn.Module | None) -> str:
    """What the accelerators do not support in the policy and a history value, as one line
    (empty when both are supported); layers of one kind are named together."""
    problems = [f"policy: {problem}" for problem in supports(policy)]
    if isinstance(value, ValueNet):
        problems += [f"value: {problem}" for problem in supports(value)]
    return summarize(problems)


def summarize(problems: list[str]) -> str:
    """``["policy: head[1] is ReLU", "value: head[1] is ReLU"]`` -> ``"ReLU layers (head[1] of
    the policy and the value); ..."``; other problems as they are, each once."""
    by_kind: dict[str, dict[str, list[str]]] = {}  # kind -> owner -> places
    others: list[str] = []
    for problem in problems:
        owner, _, rest = problem.partition(": ")
        where, _, kind = rest.partition(" is ")
        if kind and " " not in kind:  # "NAME is KIND": a module the accelerators do not know
            by_kind.setdefault(kind, {}).setdefault(owner, []).append(where)
        elif rest not in others:
            others.append(rest)
    parts = []
    for kind, owners in by_kind.items():
        places = list(owners.values())
        if all(p == places[0] for p in places):
            parts.append(
                f"{kind} layers ({', '.join(places[0])} of the {' and the '.join(owners)})"
            )
        else:
            listed = "; ".join(f"{', '.join(p)} of the {o}" for o, p in owners.items())
            parts.append(f"{kind} layers ({listed})")
    if by_kind:
        parts[-1] += "; the fast path implements Linear and Tanh layers only"
    return "; ".join(parts + others)
