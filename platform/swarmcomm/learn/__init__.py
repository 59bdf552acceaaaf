"""Learning: the weight-sharing history policy, TRPO with parameter sharing, GAE, the trainer.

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
    "gae": "swarmcomm.learn.advantages",
    "HistoryNet": "swarmcomm.learn.policy",
    "HistoryPolicy": "swarmcomm.learn.policy",
    "ValueNet": "swarmcomm.learn.policy",
    "Trainer": "swarmcomm.learn.trainer",
    "load_policy": "swarmcomm.learn.trainer",
    "conjugate_gradient": "swarmcomm.learn.trpo",
    "fisher_vector_product": "swarmcomm.learn.trpo",
    "trpo_step": "swarmcomm.learn.trpo",
}


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'swarmcomm.learn' has no attribute {name!r}")


__all__ = ["BUDGETS", "TrainConfig", "budget", *_LAZY]
