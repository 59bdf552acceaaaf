"""Learning: the weight-sharing history policy, TRPO with parameter sharing, GAE, the trainer."""

from swarmcomm.learn.config import BUDGETS, TrainConfig, budget
from swarmcomm.learn.evaluate import evaluate_policy, evaluate_random
from swarmcomm.learn.gae import gae
from swarmcomm.learn.policy import HistoryNet, HistoryPolicy, ValueNet
from swarmcomm.learn.trainer import Trainer, load_policy
from swarmcomm.learn.trpo import conjugate_gradient, fisher_vector_product, trpo_step

__all__ = [
    "BUDGETS",
    "HistoryNet",
    "HistoryPolicy",
    "TrainConfig",
    "Trainer",
    "ValueNet",
    "budget",
    "conjugate_gradient",
    "evaluate_policy",
    "evaluate_random",
    "fisher_vector_product",
    "gae",
    "load_policy",
    "trpo_step",
]
