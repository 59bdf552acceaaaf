"""The training loop: collect whole episodes from the batched swarm, then one TRPO update.

Parameter sharing as in the paper: every robot's transitions are samples of the one policy, and
every robot receives the arena's global reward.
"""

import math
import time
from dataclasses import dataclass

import numpy as np
import torch

from swarmcomm.env import SwarmEnv
from swarmcomm.learn.config import TrainConfig
from swarmcomm.learn.gae import gae
from swarmcomm.learn.policy import HistoryPolicy, ValueNet
from swarmcomm.learn.trpo import Batch, explained_variance, fit_value, trpo_step


@dataclass
class Rollout:
    """Whole episodes: ``T`` steps x ``M`` arenas x ``N`` robots."""

    histories: np.ndarray  # [T, M, N, H, D] float32
    actions: np.ndarray  # [T, M, N, 2] float32 (unclipped samples)
    rewards: np.ndarray  # [T, M] float32
    final_histories: np.ndarray  # [M, N, H, D] float32
    episode_returns: np.ndarray  # [M]
    episode_metrics: dict[str, np.ndarray]  # name -> [M], per-step averages


class Trainer:
    """Shared-policy TRPO on one task x protocol x history configuration."""

    def __init__(self, config: TrainConfig) -> None:
        self.config = config
        torch.set_num_threads(config.torch_threads)
        self.env = SwarmEnv(config.env_config())
        torch.manual_seed(config.seed)  # network initialization
        history, pair_dim = self.env.observation_shape
        sizes = {
            "pair_hidden": config.pair_hidden,
            "pair_embedding": config.pair_embedding,
            "head_hidden": config.head_hidden,
        }
        self.policy = HistoryPolicy(
            history, pair_dim, self.env.act_dim, init_log_std=config.init_log_std, **sizes
        )
        self.value = ValueNet(history, pair_dim, **sizes)
        self.optimizer = torch.optim.Adam(self.value.parameters(), lr=config.value_lr)
        self.generator = torch.Generator().manual_seed(config.seed)
        self.iteration = 0
        self.env_steps = 0

    # -- sampling ---------------------------------------------------------------------------
    def collect(self) -> Rollout:
        """``episodes_per_iter`` whole episodes, ``n_envs`` at a time."""
        rounds = [
            self._collect_round()
            for _ in range(self.config.episodes_per_iter // self.config.n_envs)
        ]
        if len(rounds) == 1:
            return rounds[0]
        return Rollout(
            histories=np.concatenate([r.histories for r in rounds], axis=1),
            actions=np.concatenate([r.actions for r in rounds], axis=1),
            rewards=np.concatenate([r.rewards for r in rounds], axis=1),
            final_histories=np.concatenate([r.final_histories for r in rounds]),
            episode_returns=np.concatenate([r.episode_returns for r in rounds]),
            episode_metrics={
                k: np.concatenate([r.episode_metrics[k] for r in rounds])
                for k in rounds[0].episode_metrics
            },
        )

    def _collect_round(self) -> Rollout:
        env, steps = self.env, self.config.episode_steps
        obs = env.reset()
        histories = np.empty((steps, *obs.shape), dtype=np.float32)
        actions = np.empty((steps, env.n_envs, env.n_agents, env.act_dim), dtype=np.float32)
        rewards = np.empty((steps, env.n_envs), dtype=np.float32)
        std = self.policy.log_std.detach().exp()
        for t in range(steps):
            histories[t] = obs
            with torch.no_grad():
                mean = self.policy.mean_action(torch.from_numpy(obs))
                noise = torch.randn(mean.shape, generator=self.generator)
                action = (mean + std * noise).numpy()
            actions[t] = action
            obs, rewards[t], done, info = env.step(action)
        if not done.all():
            raise RuntimeError("episodes of all arenas must end together")
        episode = info["episode"]
        metrics = {name: episode[name] for name in env.task.metric_names}
        self.env_steps += steps * env.n_envs
        return Rollout(histories, actions, rewards, info["final_obs"], episode["return"], metrics)

    # -- learning ---------------------------------------------------------------------------
    def update(self, rollout: Rollout) -> dict[str, float]:
        cfg = self.config
        n_steps, n_arenas, n_agents = rollout.histories.shape[:3]
        # Robots side by side: trajectories [T, B = arenas x robots, ...].
        pairs = torch.from_numpy(rollout.histories[:, :, :, -1]).reshape(
            n_steps, -1, self.env.pair_dim
        )
        with torch.no_grad():
            values = self.value.trajectories(pairs)  # [T, B]
            last_values = self.value(torch.from_numpy(rollout.final_histories)).reshape(-1)
        rewards = torch.from_numpy(rollout.rewards).repeat_interleave(n_agents, dim=1)
        advantages, returns = gae(rewards, values, last_values, cfg.gamma, cfg.gae_lambda)
        ev = explained_variance(values.reshape(-1), returns.reshape(-1))
        if cfg.normalize_advantages:
            advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
        actions = torch.from_numpy(rollout.actions).reshape(n_steps, -1, self.env.act_dim)
        batch = Batch(pairs, actions, advantages, returns)
        stats = trpo_step(
            self.policy,
            batch,
            cfg.max_kl,
            cfg.cg_iters,
            cfg.cg_damping,
            cfg.fvp_subsample,
            cfg.line_search_steps,
            cfg.line_search_backtrack,
            self.generator,
        )
        value_loss = fit_value(
            self.value,
            self.optimizer,
            pairs,
            returns,
            cfg.value_epochs,
            cfg.value_minibatch,
            self.generator,
        )
        return {
            "kl": stats.kl,
            "entropy": stats.entropy,
            "surrogate_gain": stats.surrogate_gain,
            "line_search_steps": float(stats.line_search_steps),
            "step_accepted": float(stats.step_accepted),
            "value_loss": value_loss,
            "explained_variance": ev,
        }

    def iterate(self) -> dict[str, float]:
        """One learning iteration; returns its metrics (logged with step = iteration)."""
        start = time.perf_counter()
        rollout = self.collect()
        collected = time.perf_counter()
        metrics = self.update(rollout)
        done = time.perf_counter()
        self.iteration += 1
        agent_steps = rollout.rewards.size * self.env.n_agents
        metrics = {
            "return_mean": float(rollout.episode_returns.mean()),
            "return_std": float(rollout.episode_returns.std()),
            **{name: float(v.mean()) for name, v in rollout.episode_metrics.items()},
            **metrics,
            "env_steps": float(self.env_steps),
            "agent_steps_per_s": agent_steps / (done - start),
            "time_collect_s": collected - start,
            "time_update_s": done - collected,
        }
        self._check_finite(metrics)
        return metrics

    def _check_finite(self, metrics: dict[str, float]) -> None:
        bad = [k for k, v in metrics.items() if k != "explained_variance" and not math.isfinite(v)]
        params = torch.cat(
            [p.detach().reshape(-1) for p in (*self.policy.parameters(), *self.value.parameters())]
        )
        if bad or not torch.isfinite(params).all():
            what = f"metrics {bad}" if bad else "network parameters"
            raise FloatingPointError(
                f"training diverged at iteration {self.iteration}: non-finite {what}"
            )

    # -- checkpoints ------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """Everything needed to continue exactly; loadable with ``weights_only=True``."""
        return {
            "config": self.config.to_dict(),
            "iteration": self.iteration,
            "env_steps": self.env_steps,
            "policy": self.policy.state_dict(),
            "value": self.value.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "torch_generator": self.generator.get_state(),
            "env_rng": self.env.rng.bit_generator.state,
        }

    def load_state_dict(self, state: dict) -> None:
        self.iteration = int(state["iteration"])
        self.env_steps = int(state["env_steps"])
        self.policy.load_state_dict(state["policy"])
        self.value.load_state_dict(state["value"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.generator.set_state(state["torch_generator"])
        self.env.rng.bit_generator.state = state["env_rng"]


def load_policy(state: dict) -> tuple[TrainConfig, HistoryPolicy]:
    """The config and policy stored in a checkpoint (see `Trainer.state_dict`)."""
    config = TrainConfig.from_dict(state["config"])
    env = SwarmEnv(config.env_config(n_envs=1))
    history, pair_dim = env.observation_shape
    policy = HistoryPolicy(
        history,
        pair_dim,
        env.act_dim,
        config.pair_hidden,
        config.pair_embedding,
        config.head_hidden,
        config.init_log_std,
    )
    policy.load_state_dict(state["policy"])
    return config, policy
