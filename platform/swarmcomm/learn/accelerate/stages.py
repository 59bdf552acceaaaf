"""What the accelerators implement, read off the modules themselves, and the check that a
network is exactly that (`supports`).

The accelerators evaluate and differentiate a stack of affine maps, each followed by a tanh or
by nothing: `Stage`s. `stages_of` reads them from an `nn.Sequential` as it is at the moment of
the call (its `nn.Linear` weights and its `nn.Tanh` modules), so an edited stack is never
evaluated as the one it was. A module of any other type, a subclass of these (its forward may
differ), a hook, a missing bias: `stack_problems` names it, and the accelerators refuse.
"""

from typing import NamedTuple

import torch
from torch import nn
from torch.nn.modules import module as module_hooks

from swarmcomm.learn.models.history import HistoryNet
from swarmcomm.learn.models.policy import HistoryPolicy
from swarmcomm.learn.models.value import ValueNet


class Stage(NamedTuple):
    """One affine map ``x W^T + b`` and whether a tanh follows it."""

    weight: torch.Tensor
    bias: torch.Tensor
    tanh: bool


class Unsupported(ValueError):
    """A network the accelerators do not implement exactly; the message says what differs."""


def stack_problems(stack: nn.Module, where: str) -> list[str]:
    """What keeps ``stack`` (called ``where`` in messages) from being `Stage`s: empty when it
    is an `nn.Sequential` of `nn.Linear` layers with biases, each followed by at most one
    `nn.Tanh`, and `nn.Identity` layers anywhere, without hooks."""
    if type(stack) is not nn.Sequential:
        return [f"{where} is a {type(stack).__name__}, not an nn.Sequential"]
    problems = _hook_problems(stack, where)
    previous: type | None = None
    for index, layer in enumerate(stack):
        name = f"{where}[{index}]"
        kind = type(layer)
        if kind is nn.Linear:
            if layer.bias is None:
                problems.append(f"{name} is a Linear without a bias")
        elif kind is nn.Tanh:
            if previous in (None, nn.Tanh):
                problems.append(f"{name} is a Tanh that does not follow a Linear")
        elif kind is nn.Identity:
            kind = previous  # what follows it follows the layer before
        else:
            problems.append(f"{name} is {kind.__name__}")
        problems += _hook_problems(layer, name)
        previous = kind
    layers = [layer for layer in stack if type(layer) is not nn.Identity]
    if not layers or type(layers[0]) is not nn.Linear:
        problems.append(f"{where} does not begin with a Linear")
    return problems


def _hook_problems(module: nn.Module, name: str) -> list[str]:
    hooks = (module._forward_hooks, module._forward_pre_hooks, module._backward_hooks)
    return [f"{name} has a hook"] if any(hooks) else []


def stages_of(stack: nn.Sequential, where: str = "stack") -> list[Stage]:
    """The stack's `Stage`s, read from its modules now (an `nn.Identity` is no stage;
    `Unsupported` if it is not such a stack: see `stack_problems`)."""
    problems = stack_problems(stack, where)
    if problems:
        raise Unsupported("; ".join(problems))
    return _read_stages(stack)


def history_stages(net: nn.Module) -> tuple[list[Stage], list[Stage]]:
    """A history network's encoder and head `Stage`s, read from its modules now
    (`Unsupported` if it is not the network the accelerators implement: `network_problems`)."""
    problems = network_problems(net)
    if problems:
        raise Unsupported("; ".join(problems))
    return _read_stages(net.pair_encoder), _read_stages(net.head)


def _read_stages(stack: nn.Sequential) -> list[Stage]:
    """The `Stage`s of a stack that `stack_problems` accepts."""
    stages: list[Stage] = []
    for layer in stack:
        if type(layer) is nn.Linear:
            stages.append(Stage(layer.weight, layer.bias, False))
        elif type(layer) is nn.Tanh:  # after the Linear before it
            stages[-1] = stages[-1]._replace(tanh=True)
    return stages


def network_problems(net: nn.Module) -> list[str]:
    """What keeps ``net`` from being the history network the accelerators implement: a
    `HistoryNet` itself (not a subclass, whose forward may differ) whose ``pair_encoder`` and
    ``head`` are `Stage` stacks (see `stack_problems`). Empty when it is one."""
    if type(net) is not HistoryNet:
        return [f"the network is a {type(net).__name__}, not a HistoryNet"]
    if module_hooks._global_forward_hooks or module_hooks._global_forward_pre_hooks:
        return ["a global module hook is registered"]
    return [
        *_hook_problems(net, "the network"),
        *stack_problems(net.pair_encoder, "pair_encoder"),
        *stack_problems(net.head, "head"),
    ]


def model_problems(module: nn.Module) -> list[str]:
    """What keeps a policy or a value from being a `HistoryPolicy` or a `ValueNet` itself
    (their networks aside: `network_problems`)."""
    if type(module) is HistoryPolicy or type(module) is ValueNet:
        return []
    if isinstance(module, HistoryPolicy | ValueNet):
        return [f"the model is a {type(module).__name__}, a subclass the accelerators do not know"]
    return [f"the model is a {type(module).__name__}, not a HistoryPolicy or a ValueNet"]


def supports(module: nn.Module) -> list[str]:
    """What the accelerators do not support in a policy, a value or a network: empty when
    they compute its update exactly (the same quantities as autograd, to float rounding).

    A policy must be a `HistoryPolicy` (the Gaussian with a state-independent log-std, whose
    update they write out in closed form), a value a `ValueNet` (`model_problems`); either's
    network is checked by `network_problems`.
    """
    if isinstance(module, HistoryPolicy | ValueNet):
        return model_problems(module) or network_problems(module.net)
    if hasattr(module, "log_std"):
        return [f"the policy is a {type(module).__name__}, not a HistoryPolicy"]
    return network_problems(module)
