"""SwarmEnv: the batched swarm world + a task + an observation protocol + a history window.

Shapes: ``n_envs`` independent arenas of ``n_agents`` robots. Each robot's observation is the last
``history`` pairs ``(a_{t-1}, o_t)`` of its previous wheel command and its protocol observation,
oldest first, zero-padded at the start of an episode (paper, Section 3.2).
"""

from dataclasses import dataclass, fields

import numpy as np

from swarmcomm.host_memory import keep_large_blocks
from swarmcomm.protocols import HistogramConfig, Protocol, SetLayout, get_protocol
from swarmcomm.protocols.scene_features import encode_path_length, shortest_paths
from swarmcomm.sim import COLIAS, SwarmWorld, random_placement
from swarmcomm.sim.scene import Scene
from swarmcomm.sim.sensors import ir_readings
from swarmcomm.tasks import Task, available_tasks, get_task, metric_names

ACT_DIM = 2  # left and right wheel


@dataclass(frozen=True)
class EnvConfig:
    """Everything that defines a swarm environment. Lengths in metres, times in seconds."""

    task: str
    protocol: str
    history: int
    n_agents: int = 10
    n_envs: int = 1
    seed: int = 0
    arena_size: float = 1.0
    radius: float = 0.2  # communication radius; the link task needs 0.1875 <= r < 0.25
    n_distance: int = 4
    n_bearing: int = 8
    max_neighbours: int = 32  # rows of the neighbour-set protocols
    episode_steps: int = 500
    control_dt: float = 0.1
    substeps: int = 5

    def __post_init__(self) -> None:
        get_task(self.task)
        protocol = get_protocol(self.protocol)
        for name in ("history", "n_agents", "n_envs", "episode_steps", "substeps"):
            value = getattr(self, name)
            if not isinstance(value, int | np.integer) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        for name in ("arena_size", "control_dt"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        self.histogram_config()  # validates radius and bins
        if protocol.points and get_task(self.task).n_points != protocol.points:
            tasks = available_tasks().items()
            allowed = [name for name, task in tasks if task.n_points == protocol.points]
            raise ValueError(
                f"protocol {self.protocol!r} reads {protocol.points} points of interest; "
                f"allowed tasks: {', '.join(allowed)} (got {self.task!r})"
            )

    def histogram_config(self) -> HistogramConfig:
        return HistogramConfig(self.radius, self.n_distance, self.n_bearing, self.max_neighbours)


class SwarmEnv:
    """A batch of swarm arenas with the paper's observation history.

    Use `make_env`. ``reset()`` returns observations ``[n_envs, n_agents, history, act_dim +
    obs_dim]`` float32; ``step(actions)`` takes wheel commands ``[n_envs, n_agents, 2]`` in
    [-1, 1] and returns ``(obs, reward [n_envs], done [n_envs], info)``. An arena is done after
    ``episode_steps`` steps; with ``auto_reset`` it then starts a new episode at once (the
    returned obs is the new episode's first) and ``info["episode"]`` reports the finished
    episodes: ``env_ids``, ``return`` (undiscounted sum of rewards), ``length`` and the task's
    metrics averaged over the steps; ``info["final_obs"]`` holds their last observations
    ``[len(env_ids), n_agents, history, act_dim + obs_dim]`` (episodes end by a time limit, so
    a learner may bootstrap from them) and ``info["final_state"]`` their `global_state` rows.
    """

    def __init__(self, config: EnvConfig, auto_reset: bool = True) -> None:
        self.config = config
        self.auto_reset = auto_reset
        keep_large_blocks()
        self.task: Task = get_task(config.task)
        self.protocol: Protocol = get_protocol(config.protocol)
        self.spec = COLIAS
        self.histograms = config.histogram_config()
        self.world = SwarmWorld(
            config.n_envs,
            config.n_agents,
            config.arena_size,
            self.spec,
            config.control_dt,
            config.substeps,
        )
        self.rng = np.random.default_rng(config.seed)
        self.obs_dim = self.spec.n_beams + self.protocol.size(self.histograms)
        self.act_dim = ACT_DIM
        self.pair_dim = ACT_DIM + self.obs_dim
        self.pair_cutoff = max(self.spec.sensing_reach, config.radius, self.task.min_cutoff)
        e, n = config.n_envs, config.n_agents
        self.points: np.ndarray | None = None
        self.task_state: np.ndarray | None = None  # `Task.episode_state` rows, one per arena
        self._history = np.zeros((e, n, config.history, self.pair_dim), dtype=np.float32)
        self._steps = np.zeros(e, dtype=np.int64)
        self._returns = np.zeros(e)
        self._metric_sums = {name: np.zeros(e) for name in metric_names(self.task)}
        self.scene: Scene | None = None

    # -- public state -----------------------------------------------------------------------
    @property
    def n_envs(self) -> int:
        return self.config.n_envs

    @property
    def n_agents(self) -> int:
        return self.config.n_agents

    @property
    def positions(self) -> np.ndarray:
        """``[n_envs, n_agents, 2]`` arena-local metres."""
        return self.world.positions

    @property
    def angles(self) -> np.ndarray:
        """``[n_envs, n_agents]`` headings in radians, [-pi, pi)."""
        return self.world.angles

    @property
    def observation_shape(self) -> tuple[int, int]:
        """Per-robot observation shape ``(history, act_dim + obs_dim)``."""
        return (self.config.history, self.pair_dim)

    @property
    def neighbour_rows(self) -> SetLayout | None:
        """Where a neighbour-set protocol's rows lie in a pair: its `SetLayout` with the
        previous action and the IR readings counted as own features; None for a protocol of
        fixed features."""
        if self.protocol.layout is None:
            return None
        layout = self.protocol.layout(self.histograms)
        own = ACT_DIM + self.spec.n_beams + layout.own
        return SetLayout(own, layout.rows, layout.row_dim)

    @property
    def state_dim(self) -> int:
        """Size of `global_state`: 4 per robot, 2 per point, 1 per robot and point."""
        n, p = self.n_agents, self.task.n_points
        return 4 * n + 2 * p + n * p

    def global_state(self) -> np.ndarray:
        """The whole arena as one vector, for a centralized critic: ``[n_envs, state_dim]``.

        Per robot (in index order) its pose ``x / L, y / L, cos(phi), sin(phi)`` (L the arena
        side); then each point ``x / L, y / L``; then, per robot and point, the encoded
        shortest-path length over the communication graph (see `encode_path_length`). No robot
        sees this: it is for learners that train decentralized policies with a central value.
        """
        if self.scene is None:
            raise RuntimeError("call reset() before global_state()")
        size = self.config.arena_size
        poses = np.concatenate(
            [
                self.scene.positions / size,
                np.cos(self.scene.angles)[..., None],
                np.sin(self.scene.angles)[..., None],
            ],
            axis=-1,
        ).reshape(self.n_envs, -1)
        parts = [poses]
        if self.task.n_points:
            lengths = shortest_paths(self.scene, self.config.radius)
            parts += [
                (self.points / size).reshape(self.n_envs, -1),
                encode_path_length(lengths, self.config.radius).reshape(self.n_envs, -1),
            ]
        return np.concatenate(parts, axis=1).astype(np.float32)

    def seed(self, seed: int) -> None:
        """Restart the random stream (placements of later resets)."""
        self.rng = np.random.default_rng(seed)

    # -- episode control --------------------------------------------------------------------
    def reset(
        self,
        positions: np.ndarray | None = None,
        angles: np.ndarray | None = None,
        points: np.ndarray | None = None,
    ) -> np.ndarray:
        """Start a new episode in every arena.

        Args:
            positions: optional ``[n_envs, n_agents, 2]`` placement (random when None).
            angles: optional ``[n_envs, n_agents]`` headings (random when None).
            points: optional ``[n_envs, n_points, 2]`` points of interest (random when None; a
                task with points only: the link task's two, the pursuit task's evader).
        Returns:
            observations ``[n_envs, n_agents, history, act_dim + obs_dim]`` float32.
        """
        self._start_episodes(np.arange(self.n_envs), positions, angles, points)
        return self._history.copy()

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
        """Apply wheel commands ``[n_envs, n_agents, 2]`` for one control step (0.1 s)."""
        if self.scene is None:
            raise RuntimeError("call reset() before step()")
        actions = np.asarray(actions, dtype=np.float32)
        expected = (self.n_envs, self.n_agents, ACT_DIM)
        if actions.shape != expected:
            raise ValueError(f"actions must have shape {expected}, got {actions.shape}")
        if self.auto_reset is False and (self._steps >= self.config.episode_steps).any():
            raise RuntimeError("episode is over: call reset()")
        actions = np.clip(actions, -1.0, 1.0)
        self.world.step(actions)
        self.points, self.task_state = self.task.advance(
            self.scene, self.world.positions, self.config.control_dt, self.config.arena_size
        )
        observation = self._observe()
        reward, metrics = self.task.reward(self.scene, self.config.radius)
        if self.task.action_cost:  # what the task charges for the commands applied
            reward = reward - self.task.action_cost * np.mean(actions**2, axis=(1, 2))
        self._push(actions, observation)
        self._steps += 1
        self._returns += reward
        for name, value in metrics.items():
            self._metric_sums[name] += value
        done = self._steps >= self.config.episode_steps
        info: dict = {"metrics": metrics}
        if done.any():
            finished = np.flatnonzero(done)
            info["episode"] = self._episode_summary(finished)
            info["final_obs"] = self._history[finished].copy()
            info["final_state"] = self.global_state()[finished]
            if self.auto_reset:
                self._start_episodes(finished)
        return self._history.copy(), reward.astype(np.float32), done, info

    def _episode_summary(self, env_ids: np.ndarray) -> dict[str, np.ndarray]:
        length = self._steps[env_ids].astype(np.float64)
        summary = {"env_ids": env_ids, "return": self._returns[env_ids].copy(), "length": length}
        for name, total in self._metric_sums.items():
            summary[name] = total[env_ids] / length
        return summary

    def _start_episodes(
        self,
        env_ids: np.ndarray,
        positions: np.ndarray | None = None,
        angles: np.ndarray | None = None,
        points: np.ndarray | None = None,
    ) -> None:
        n = len(env_ids)
        cfg = self.config
        if points is not None and not self.task.n_points:
            raise ValueError(f"task {cfg.task!r} has no points of interest; do not pass points")
        drawn_positions, drawn_angles = random_placement(
            self.rng, n, cfg.n_agents, cfg.arena_size, self.spec.radius
        )
        if positions is not None:
            drawn_positions = self._checked(positions, (n, cfg.n_agents, 2), "positions")
            low, high = self.spec.radius, cfg.arena_size - self.spec.radius
            if drawn_positions.min() < low or drawn_positions.max() > high:
                raise ValueError(
                    f"positions must lie in [{low}, {high}] metres (robot radius "
                    f"{self.spec.radius} m inside the walls)"
                )
        if angles is not None:
            drawn_angles = self._checked(angles, (n, cfg.n_agents), "angles")
        self.world.set_state(drawn_positions, drawn_angles, env_ids)
        if self.task.n_points:
            drawn_points = self.task.place_points(self.rng, n, cfg.arena_size)
            if points is not None:
                drawn_points = self._checked(points, (n, self.task.n_points, 2), "points")
            if self.points is None:
                self.points = np.zeros((self.n_envs, self.task.n_points, 2))
            self.points[env_ids] = drawn_points
        fresh_state = self.task.episode_state(n)
        if fresh_state is not None:
            if self.task_state is None:
                self.task_state = np.zeros((self.n_envs, *fresh_state.shape[1:]), fresh_state.dtype)
            self.task_state[env_ids] = fresh_state
        self._steps[env_ids] = 0
        self._returns[env_ids] = 0.0
        for total in self._metric_sums.values():
            total[env_ids] = 0.0
        observation = self._observe()
        self._history[env_ids] = 0.0
        self._history[env_ids, :, -1, ACT_DIM:] = observation[env_ids]

    @staticmethod
    def _checked(value: np.ndarray, shape: tuple[int, ...], name: str) -> np.ndarray:
        value = np.asarray(value, dtype=np.float64)
        if value.shape != shape:
            raise ValueError(f"{name} must have shape {shape}, got {value.shape}")
        return value

    # -- observation ------------------------------------------------------------------------
    def _observe(self) -> np.ndarray:
        """Build this step's scene and return observations ``[n_envs, n_agents, obs_dim]``."""
        self.scene = Scene.from_poses(
            self.world.positions, self.world.angles, self.pair_cutoff, self.points, self.task_state
        )
        ir = ir_readings(
            self.scene.positions,
            self.scene.angles,
            self.config.arena_size,
            self.spec,
            self.scene.pairs,
        )
        features = self.protocol.features(self.scene, self.histograms)
        observation = np.concatenate([ir.reshape(-1, self.spec.n_beams), features], axis=1)
        return observation.reshape(self.n_envs, self.n_agents, self.obs_dim).astype(np.float32)

    def _push(self, actions: np.ndarray, observation: np.ndarray) -> None:
        """Append the pair (a_{t-1}, o_t) to every robot's history window."""
        self._history[:, :, :-1] = self._history[:, :, 1:]
        self._history[:, :, -1, :ACT_DIM] = actions
        self._history[:, :, -1, ACT_DIM:] = observation

    # -- looking at it ----------------------------------------------------------------------
    def render(self, env_index: int = 0, size: int = 480) -> np.ndarray:
        """An RGB frame ``[size, size, 3]`` uint8 of one arena (see `swarmcomm.render`)."""
        from swarmcomm.render import render_arena

        if self.scene is None:
            raise RuntimeError("call reset() before render()")
        return render_arena(self, env_index, size)


def make_env(
    task: str,
    protocol: str,
    history: int,
    n_agents: int = 10,
    n_envs: int = 1,
    seed: int = 0,
    auto_reset: bool = True,
    **params: object,
) -> SwarmEnv:
    """Create a batched swarm environment.

    Args:
        task: a registered task's name, e.g. ``"edge"`` or ``"link"`` (`swarmcomm.tasks`).
        protocol: ``"sensor"``, ``"d"``, ``"b"``, ``"1d"``, ``"2d"`` or ``"2dsp"``.
        history: number of (action, observation) pairs per robot observation.
        **params: further `EnvConfig` fields (``radius``, ``arena_size``, ``substeps``, ...).
    """
    allowed = {f.name for f in fields(EnvConfig)} - {
        "task",
        "protocol",
        "history",
        "n_agents",
        "n_envs",
        "seed",
    }
    unknown = set(params) - allowed
    if unknown:
        raise ValueError(f"unknown parameter(s) {sorted(unknown)}; allowed: {sorted(allowed)}")
    config = EnvConfig(task, protocol, history, n_agents, n_envs, seed, **params)
    return SwarmEnv(config, auto_reset=auto_reset)


def compile_kernels() -> None:
    """Compile the simulator's kernels now (numba; each is compiled on first use and cached
    beside its source): one step of the edge task with ``2d`` and of the link task with
    ``2dsp`` reaches all of them. The container image runs this when it is built."""
    for task, protocol in (("edge", "2d"), ("link", "2dsp")):
        env = make_env(task, protocol, 1)
        env.reset()
        env.step(np.zeros((1, env.n_agents, ACT_DIM)))
