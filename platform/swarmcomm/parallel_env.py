"""A PettingZoo `ParallelEnv` over one arena of `SwarmEnv`, for other MARL libraries."""

import functools

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from swarmcomm.env import make_env


class SwarmParallelEnv(ParallelEnv):
    """One arena; agents ``robot_0 ... robot_{N-1}``; every robot receives the global reward.

    Observations are each robot's history window ``[history, act_dim + obs_dim]`` float32;
    actions are wheel commands ``[2]`` in [-1, 1]. Episodes end by truncation after
    ``episode_steps`` steps.
    """

    metadata = {"name": "swarmcomm_v0", "render_modes": ["rgb_array"], "is_parallelizable": True}

    def __init__(
        self,
        task: str,
        protocol: str,
        history: int,
        n_agents: int = 10,
        seed: int = 0,
        render_mode: str | None = None,
        **params,
    ) -> None:
        self.swarm = make_env(
            task,
            protocol,
            history,
            n_agents=n_agents,
            n_envs=1,
            seed=seed,
            auto_reset=False,
            **params,
        )
        self.render_mode = render_mode
        self.possible_agents = [f"robot_{i}" for i in range(n_agents)]
        self.agents: list[str] = []
        self._index = {name: i for i, name in enumerate(self.possible_agents)}

    @functools.cache  # noqa: B019 - one space object per agent, as PettingZoo expects
    def observation_space(self, agent: str) -> spaces.Box:
        shape = self.swarm.observation_shape
        return spaces.Box(-np.inf, np.inf, shape=shape, dtype=np.float32)

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Box:
        return spaces.Box(-1.0, 1.0, shape=(self.swarm.act_dim,), dtype=np.float32)

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self.swarm.seed(seed)
        obs = self.swarm.reset()[0]
        self.agents = list(self.possible_agents)
        return self._split(obs), {agent: {} for agent in self.agents}

    def step(self, actions: dict[str, np.ndarray]):
        wheels = np.zeros((1, self.swarm.n_agents, self.swarm.act_dim), dtype=np.float32)
        for agent, action in actions.items():
            wheels[0, self._index[agent]] = action
        obs, reward, done, info = self.swarm.step(wheels)
        agents = self.agents
        rewards = {agent: float(reward[0]) for agent in agents}
        terminations = {agent: False for agent in agents}
        truncations = {agent: bool(done[0]) for agent in agents}
        metrics = {name: float(value[0]) for name, value in info["metrics"].items()}
        infos = {agent: dict(metrics) for agent in agents}
        observations = self._split(obs[0])
        if done[0]:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def render(self) -> np.ndarray | None:
        if self.render_mode == "rgb_array":
            return self.swarm.render()
        return None

    def state(self) -> np.ndarray:
        """Global state: every robot's ``[x, y, angle]``, ``[N, 3]`` float32."""
        return np.concatenate(
            [self.swarm.positions[0], self.swarm.angles[0][:, None]], axis=1
        ).astype(np.float32)

    def _split(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        return {agent: obs[self._index[agent]] for agent in self.agents}
