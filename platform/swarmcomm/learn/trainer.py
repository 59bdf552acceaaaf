"""The training loop: collect whole episodes from the batched swarm, then one TRPO update.

Parameter sharing as in the paper: every robot's transitions are samples of the one policy, and
every robot receives the arena's global reward.

Placement (`swarmcomm.learn.devices`): the simulation runs on the CPU; the policy and value
networks live on ``config.device``; the rollout moves there once per iteration, after which
GAE, the TRPO step and the value fit run there. Collection acts with ``actor``, the policy
itself or a copy on ``config.rollout_device`` refreshed after every update. Exploration noise
comes from one CPU generator, so a run samples the same noise on every device.
"""

import copy
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from swarmcomm.env import SwarmEnv
from swarmcomm.host_memory import keep_large_blocks
from swarmcomm.learn.backends import choose_backend
from swarmcomm.learn.config import OBS_NORM_CLIP, TrainConfig
from swarmcomm.learn.devices import resolve_device, to_cpu
from swarmcomm.learn.models.policy import HistoryPolicy
from swarmcomm.learn.models.value import CentralValueNet, StandardizedValue, ValueNet
from swarmcomm.learn.update.advantages import gae
from swarmcomm.learn.update.backend import UpdateBackend
from swarmcomm.learn.update.trpo import Batch, TRPOStats, trpo_step
from swarmcomm.learn.update.value_fit import explained_variance, fit_value
from swarmcomm.tasks import metric_names


@dataclass
class Rollout:
    """Whole episodes of one swarm size: ``T`` steps x ``M`` arenas x ``N`` robots."""

    histories: np.ndarray  # [T, M, N, H, D] float32
    actions: np.ndarray  # [T, M, N, 2] float32 (unclipped samples)
    rewards: np.ndarray  # [T, M] float32
    final_histories: np.ndarray  # [M, N, H, D] float32
    episode_returns: np.ndarray  # [M]
    episode_metrics: dict[str, np.ndarray]  # name -> [M], per-step averages
    states: np.ndarray | None = None  # [T, M, G] global states (centralized critic only)
    final_states: np.ndarray | None = None  # [M, G]

    @property
    def n_agents(self) -> int:
        return self.histories.shape[2]

    @property
    def final_windows(self) -> np.ndarray:
        """The episodes' last windows robot by robot, ``[M * N, H, D]``."""
        return self.final_histories.reshape(-1, *self.final_histories.shape[2:])


class RunningMoments:
    """Running mean and variance of ``[n, D]`` samples (Chan et al.'s parallel update)."""

    def __init__(self, dim: int, device: torch.device | str = "cpu") -> None:
        self.count = 0.0
        self.mean = torch.zeros(dim, dtype=torch.float64, device=device)
        self.var = torch.ones(dim, dtype=torch.float64, device=device)

    def update(self, samples: torch.Tensor) -> None:
        samples = samples.double()
        n = samples.shape[0]
        mean, var = samples.mean(0), samples.var(0, unbiased=False)
        total = self.count + n
        delta = mean - self.mean
        m2 = self.var * self.count + var * n + delta**2 * self.count * n / total
        self.mean = self.mean + delta * n / total
        self.var = m2 / total
        self.count = total

    @property
    def std(self) -> torch.Tensor:
        return self.var.sqrt().clamp_min(1e-4)

    def state_dict(self) -> dict:
        return {"count": self.count, "mean": self.mean, "var": self.var}

    def load_state_dict(self, state: dict) -> None:
        device = self.mean.device
        self.count = float(state["count"])
        self.mean, self.var = state["mean"].to(device), state["var"].to(device)


def _never_stop() -> None:
    pass


class Trainer:
    """Shared-policy TRPO on one task x protocol x history configuration.

    ``stop_point`` is called where an iteration may be abandoned safely: after every simulation
    step and between the update's phases, in plain Python with no library call in progress. A
    stop raised there leaves nothing half-done (an exception raised from a signal handler in
    the middle of torch or numba code can be turned into another error, or leave torch's grad
    mode switched off); `swarmcomm.runs.train` sets it to `swarmcomm.runs.stopping.check`.

    ``backend`` computes the update (`swarmcomm.learn.backends`: ``config.update_backend``
    for these networks; ``backend_reason`` says why it was chosen).
    """

    def __init__(self, config: TrainConfig) -> None:
        self.config = config
        self.stop_point: Callable[[], None] = _never_stop
        keep_large_blocks()
        self.device = resolve_device(config.device)
        self.rollout_device = resolve_device(config.rollout_device)
        torch.set_num_threads(config.torch_threads)
        self.envs = [SwarmEnv(env) for env in config.env_configs()]  # one per swarm size
        self.env = self.envs[0]  # the observation's shapes are every size's (checked)
        shapes = {env.observation_shape for env in self.envs}
        if len(shapes) > 1:
            raise ValueError(
                f"protocol {config.protocol!r} observes in shapes that depend on the swarm size "
                f"({sorted(shapes)}): train it on one size"
            )
        torch.manual_seed(config.seed)  # network initialization
        self.policy, self.value = build_networks(config, self.env)
        self.backend, self.backend_reason = choose_backend(
            config.update_backend, self.policy, self.value, config.network
        )
        if config.obs_norm and not hasattr(self.policy.net, "set_input_statistics"):
            raise ValueError(f"obs_norm: network {config.network!r} cannot standardize inputs")
        # Initialized on the CPU from the seed, then moved: the same initial weights everywhere.
        self.policy.to(self.device)
        self.value.to(self.device)
        self.actor = self.policy
        if self.rollout_device != self.device:
            self.actor = copy.deepcopy(self.policy).to(self.rollout_device).requires_grad_(False)
        moments = RunningMoments(self.env.pair_dim, self.device) if config.obs_norm else None
        self.input_moments = moments
        # Adam's step as one fused kernel where torch has one (CPU, CUDA), else multi-tensor ops
        kernel = {"fused": True} if self.device.type in ("cpu", "cuda") else {"foreach": True}
        self.optimizer = torch.optim.Adam(self.value.parameters(), lr=config.value_lr, **kernel)
        self.generator = torch.Generator().manual_seed(config.seed)
        self.iteration = 0
        self.env_steps = 0

    # -- sampling ---------------------------------------------------------------------------
    def collect(self) -> list[Rollout]:
        """``episodes_per_iter`` whole episodes, ``n_envs`` at a time: one `Rollout` per swarm
        size (`TrainConfig.arena_groups`; one for a run of a single size)."""
        rounds = [
            self._collect_round()
            for _ in range(self.config.episodes_per_iter // self.config.n_envs)
        ]
        return [_concat_rounds(list(group)) for group in zip(*rounds, strict=True)]

    def _collect_round(self) -> list[Rollout]:
        """One episode in every arena of every size; the policy acts for all robots at once."""
        envs, steps = self.envs, self.config.episode_steps
        central = self.config.critic == "central"
        obs = [env.reset() for env in envs]
        histories = [np.empty((steps, *o.shape), dtype=np.float32) for o in obs]
        actions = [np.empty((steps, e.n_envs, e.n_agents, e.act_dim), np.float32) for e in envs]
        rewards = [np.empty((steps, env.n_envs), dtype=np.float32) for env in envs]
        states = (
            np.empty((steps, envs[0].n_envs, envs[0].state_dim), np.float32) if central else None
        )
        robots = np.cumsum([0] + [env.n_envs * env.n_agents for env in envs])
        done, infos = [None] * len(envs), [None] * len(envs)
        std = self.actor.log_std.detach().cpu().exp()
        actor = self.backend.actor(self.actor)
        for t in range(steps):
            for history, o in zip(histories, obs, strict=True):
                history[t] = o
            if central:
                states[t] = envs[0].global_state()
            windows = np.concatenate([o.reshape(-1, *o.shape[2:]) for o in obs])  # [B, H, D]
            with torch.no_grad():  # on a CPU actor .to() and .cpu() return their input
                mean = actor.mean_action(torch.from_numpy(windows).to(self.rollout_device)).cpu()
                noise = torch.randn(mean.shape, generator=self.generator)
                action = (mean + std * noise).numpy()
            for g, env in enumerate(envs):
                wheels = action[robots[g] : robots[g + 1]].reshape(actions[g].shape[1:])
                actions[g][t] = wheels
                obs[g], rewards[g][t], done[g], infos[g] = env.step(wheels)
            self.stop_point()
        if not all(d.all() for d in done):
            raise RuntimeError("episodes of all arenas must end together")
        self.env_steps += steps * self.config.n_envs
        parts = zip(envs, histories, actions, rewards, infos, strict=True)
        return [_episodes(env, h, a, r, info, states) for env, h, a, r, info in parts]

    # -- learning ---------------------------------------------------------------------------
    def _to_device(self, array: np.ndarray) -> torch.Tensor:
        return torch.from_numpy(np.ascontiguousarray(array)).to(self.device)

    def _side_by_side(self, arrays: list[np.ndarray]) -> torch.Tensor:
        """Per-size arrays ``[T, M_g, N_g, ...]`` as one trajectory tensor ``[T, B, ...]`` on
        the device: B = every size's arenas x robots, the sizes one after another."""
        steps, tail = arrays[0].shape[0], arrays[0].shape[3:]
        return torch.cat([self._to_device(a).reshape(steps, -1, *tail) for a in arrays], dim=1)

    def update(self, rollouts: list[Rollout]) -> dict[str, float]:
        """One TRPO step and value fit on the episodes of every swarm size (`collect`)."""
        cfg = self.config
        # Robots side by side: trajectories [T, B = arenas x robots, ...]. A window's older
        # pairs are earlier steps' newest pairs, so only the newest pair moves to the device.
        pairs = self._side_by_side([r.histories[:, :, :, -1] for r in rollouts])
        if self.input_moments is not None:
            self._update_input_statistics(pairs)
        value_inputs, values, last_values = self._values(rollouts, pairs)
        rewards = torch.cat(
            [self._to_device(r.rewards).repeat_interleave(r.n_agents, dim=1) for r in rollouts],
            dim=1,
        )
        advantages, returns = gae(rewards, values, last_values, cfg.gamma, cfg.gae_lambda)
        ev = explained_variance(values.reshape(-1), returns.reshape(-1))
        if cfg.normalize_advantages:
            advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
        actions = self._side_by_side([r.actions for r in rollouts])
        batch = Batch(pairs, actions, advantages, returns)
        rewarded = float(np.mean(np.concatenate([r.rewards for r in rollouts], axis=1) != 0))
        skipped = cfg.skip_unrewarded and rewarded == 0
        if skipped:
            entropy = self.backend.distribution(self.policy, pairs).entropy().sum(-1).mean()
            stats = TRPOStats(0.0, float(entropy), 0.0, 0, False)
        else:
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
                self.backend,
            )
        self.stop_point()
        if cfg.critic == "central":  # one value per arena: its robots share the return
            returns = returns[:, :: rollouts[0].n_agents]  # (one swarm size: TrainConfig)
        value_loss = fit_value(
            self.value,
            self.optimizer,
            value_inputs,
            returns,
            cfg.value_epochs,
            cfg.value_minibatch,
            self.generator,
            self.backend,
        )
        self._refresh_actor()
        return {
            "kl": stats.kl,
            "entropy": stats.entropy,
            "policy_std": float(self.policy.log_std.detach().exp().mean()),
            "surrogate_gain": stats.surrogate_gain,
            "line_search_steps": float(stats.line_search_steps),
            "step_accepted": float(stats.step_accepted),
            "update_skipped": float(skipped),
            "rewarded_fraction": rewarded,
            "value_loss": value_loss,
            "explained_variance": ev,
        }

    def _values(
        self, rollouts: list[Rollout], pairs: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The value's inputs, its values ``[T, B]`` and bootstrap values ``[B]`` per robot."""
        backend = self.backend
        if self.config.critic == "central":  # one swarm size (TrainConfig refuses several)
            (rollout,) = rollouts
            n_agents = rollout.n_agents
            states = self._to_device(rollout.states)  # [T, M, G]
            values = backend.values(self.value, states).repeat_interleave(n_agents, dim=1)
            last = backend.value_of(self.value, self._to_device(rollout.final_states))
            return states, values, last.repeat_interleave(n_agents)
        values = backend.values(self.value, pairs)
        final = np.concatenate([r.final_windows for r in rollouts])
        last = backend.value_of(self.value, self._to_device(final))
        return pairs, values, last

    def _update_input_statistics(self, pairs: torch.Tensor) -> None:
        """Fold this batch into the running input moments; both networks standardize with them."""
        self.input_moments.update(pairs.reshape(-1, pairs.shape[-1]))
        mean = self.input_moments.mean.float()
        std = self.input_moments.std.float()
        self.policy.net.set_input_statistics(mean, std, OBS_NORM_CLIP)
        if isinstance(self.value, ValueNet):
            self.value.net.set_input_statistics(mean, std, OBS_NORM_CLIP)

    def _refresh_actor(self) -> None:
        """Copy the policy (weights and input statistics) into the collecting copy, if any."""
        if self.actor is not self.policy:
            self.actor.load_state_dict(self.policy.state_dict())

    def iterate(self) -> dict[str, float]:
        """One learning iteration; returns its metrics (logged with step = iteration)."""
        self._check_finite({})  # a diverged policy is reported as such, before it acts
        start = time.perf_counter()
        rollouts = self.collect()
        collected = time.perf_counter()
        metrics = self.update(rollouts)
        done = time.perf_counter()
        self.iteration += 1
        agent_steps = sum(r.rewards.size * r.n_agents for r in rollouts)
        returns = np.concatenate([r.episode_returns for r in rollouts])
        episode_metrics = {
            name: np.concatenate([r.episode_metrics[name] for r in rollouts])
            for name in rollouts[0].episode_metrics
        }
        metrics = {
            "return_mean": float(returns.mean()),
            "return_std": float(returns.std()),
            **{name: float(v.mean()) for name, v in episode_metrics.items()},
            **(per_size_returns(rollouts) if len(rollouts) > 1 else {}),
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
        """Everything needed to continue exactly, every tensor on the CPU (a checkpoint loads
        on any device); loadable with ``weights_only=True``."""
        return to_cpu(
            {
                "config": self.config.to_dict(),
                "iteration": self.iteration,
                "env_steps": self.env_steps,
                "policy": self.policy.state_dict(),
                "value": self.value.state_dict(),
                "optimizer": self.optimizer.state_dict(),
                "torch_generator": self.generator.get_state(),
                "env_rng": self.env.rng.bit_generator.state,
                **(
                    {"size_env_rngs": [e.rng.bit_generator.state for e in self.envs[1:]]}
                    if len(self.envs) > 1
                    else {}
                ),
                **(
                    {"input_moments": self.input_moments.state_dict()} if self.input_moments else {}
                ),
            }
        )

    def load_state_dict(self, state: dict) -> None:
        self.iteration = int(state["iteration"])
        self.env_steps = int(state["env_steps"])
        self.policy.load_state_dict(state["policy"])
        self.value.load_state_dict(state["value"])
        self.optimizer.load_state_dict(state["optimizer"])  # moves its moments to the params'
        self.generator.set_state(state["torch_generator"].cpu())
        self.env.rng.bit_generator.state = state["env_rng"]
        for env, rng in zip(self.envs[1:], state.get("size_env_rngs", []), strict=True):
            env.rng.bit_generator.state = rng
        if self.input_moments is not None:
            self.input_moments.load_state_dict(state["input_moments"])
        self._refresh_actor()


def per_size_returns(rollouts: list[Rollout]) -> dict[str, float]:
    """``return_mean_nN``: the mean episode return of the arenas of ``N`` robots, per size."""
    return {f"return_mean_n{r.n_agents}": float(r.episode_returns.mean()) for r in rollouts}


def _episodes(
    env: SwarmEnv,
    histories: np.ndarray,
    actions: np.ndarray,
    rewards: np.ndarray,
    info: dict,
    states: np.ndarray | None,
) -> Rollout:
    """The `Rollout` of one batch of episodes of ``env`` from the arrays filled step by step
    and the last step's ``info`` (`SwarmEnv.step`); ``states`` for the central critic."""
    episode = info["episode"]
    return Rollout(
        histories,
        actions,
        rewards,
        info["final_obs"],
        episode["return"],
        {name: episode[name] for name in metric_names(env.task)},
        states,
        info["final_state"] if states is not None else None,
    )


def _concat_rounds(rounds: list[Rollout]) -> Rollout:
    """Rounds of episodes of one swarm size as one `Rollout`, arenas side by side."""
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
        states=_concat_or_none([r.states for r in rounds], axis=1),
        final_states=_concat_or_none([r.final_states for r in rounds], axis=0),
    )


def _concat_or_none(arrays: list[np.ndarray | None], axis: int) -> np.ndarray | None:
    return None if arrays[0] is None else np.concatenate(arrays, axis=axis)


def build_networks(config: TrainConfig, env: SwarmEnv) -> tuple[HistoryPolicy, StandardizedValue]:
    """The run's policy and value networks for ``env``'s shapes, initialized from torch's
    global generator (the trainer seeds it first)."""
    history, pair_dim = env.observation_shape
    sizes = {**config.network_args(), "neighbours": env.neighbour_rows}
    policy = HistoryPolicy(
        history, pair_dim, env.act_dim, init_log_std=config.init_log_std, **sizes
    )
    if config.critic == "central":
        return policy, CentralValueNet(env.state_dim, config.pair_hidden, config.head_hidden)
    return policy, ValueNet(history, pair_dim, **sizes)


def planned_backend(config: TrainConfig) -> tuple[UpdateBackend, str]:
    """The update backend `Trainer` chooses for ``config``, and why, found before training:
    the networks are built for one arena's observation shape (no episode is run).

    Raises:
        Unsupported: ``update_backend`` is ``fast`` and the network is not supported.
    """
    policy, value = build_networks(
        config, SwarmEnv(config.env_config(n_envs=1, n_agents=config.sizes[0]))
    )
    return choose_backend(config.update_backend, policy, value, config.network)


def load_policy(state: dict) -> tuple[TrainConfig, HistoryPolicy]:
    """The config and policy stored in a checkpoint (see `Trainer.state_dict`)."""
    config = TrainConfig.from_dict(state["config"])
    env = SwarmEnv(config.env_config(n_envs=1, n_agents=config.sizes[0]))
    history, pair_dim = env.observation_shape
    sizes = {**config.network_args(), "neighbours": env.neighbour_rows}
    policy = HistoryPolicy(
        history, pair_dim, env.act_dim, init_log_std=config.init_log_std, **sizes
    )
    policy.load_state_dict(state["policy"])
    return config, policy
