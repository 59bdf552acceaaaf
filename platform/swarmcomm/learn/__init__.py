"""Learning, by job: `models` (the networks, plain modules, by name), `update` (TRPO, the value
fit, GAE: defined by autograd), `accelerate` (the fast path for the networks it supports),
`backends` (which of the two a run uses), and the trainer.

The configuration is imported at once; everything that needs torch on first use, so that
reading the store (the dashboard, ``platform status``) does not pay for importing torch. (No
lazy name may equal its module's name: importing ``swarmcomm.learn.X`` binds ``X`` on this
package to the module.)
"""

import importlib

from swarmcomm.learn.config import BUDGETS, TrainConfig, budget

_LAZY = {
    "evaluate_policy": "swarmcomm.learn.evaluate",
    "evaluate_random": "swarmcomm.learn.evaluate",
    "gae": "swarmcomm.learn.update.advantages",
    "HistoryNet": "swarmcomm.learn.models.history",
    "HistoryPolicy": "swarmcomm.learn.models.policy",
    "ValueNet": "swarmcomm.learn.models.value",
    "Trainer": "swarmcomm.learn.trainer",
    "load_policy": "swarmcomm.learn.trainer",
    "choose_backend": "swarmcomm.learn.backends",
    "supports": "swarmcomm.learn.accelerate.stages",
    "conjugate_gradient": "swarmcomm.learn.update.trpo",
    "fisher_vector_product": "swarmcomm.learn.update.trpo",
    "trpo_step": "swarmcomm.learn.update.trpo",
}


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'swarmcomm.learn' has no attribute {name!r}")


__all__ = ["BUDGETS", "TrainConfig", "budget", *_LAZY]
