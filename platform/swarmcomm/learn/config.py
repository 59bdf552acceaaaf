"""The resolved configuration of one training run, and the budget profiles."""

import ast
import copy
import inspect
from collections.abc import Sequence
from dataclasses import dataclass, field, fields, replace
from functools import cache
from typing import TYPE_CHECKING

from swarmcomm.learn.devices import check_device_name, kernel_paths_environment
from swarmcomm.learn.models.registry import check_fit, get_network

if TYPE_CHECKING:  # the environment (the simulator, numba, scipy) loads on first use
    from swarmcomm.env import EnvConfig

CRITICS = ("local", "central")
UPDATE_BACKENDS = ("auto", "autograd", "fast")
KEYED_FROM_DEFAULT = {
    "network": "history",
    "network_options": {},
    "update_backend": "auto",
    "max_neighbours": 32,
    "kernel_paths": "native",
}
"""Fields added after run keys were first recorded: a run key leaves each out at this default
value, so every cell recorded before keeps its key (`swarmcomm.runs.registry.run_key`)."""
OBS_NORM_CLIP = 5.0  # standardized inputs are clipped to +-5, as in OpenAI baselines
GROUP_SEED_STRIDE = 10_000
"""With several swarm sizes, the arenas of size number ``g`` (0, 1, ...) draw their placements
from seed ``seed + g * GROUP_SEED_STRIDE``: the first size's arenas from the run's seed."""


def swarm_sizes(value: int | str | Sequence[int]) -> int | tuple[int, ...]:
    """``n_agents`` as `TrainConfig` keeps it: one size as an int, several as a tuple of
    distinct sizes, smallest first (a list of one size is that size: its run key is the
    single size's).

    Accepts ``10``, ``"10"``, ``[5, 10, 20, 40]``, ``"5,10,20,40"`` and a range ``"5-40"``,
    read as sizes doubling from its low end, its high end the last: 5-40 is 5, 10, 20, 40 and
    5-30 is 5, 10, 20, 30 (doubling spreads the sizes evenly over the density scales).
    """
    if isinstance(value, str):
        value = _sizes_of_text(value)
    if isinstance(value, int | float) and not isinstance(value, bool):
        value = [value]
    sizes = list(value) if isinstance(value, Sequence) else None
    if not sizes or not all(isinstance(n, int) and not isinstance(n, bool) for n in sizes):
        raise ValueError(
            f"n_agents must be a swarm size, a list of sizes or a range such as 5-40, got {value!r}"
        )
    if min(sizes) < 1:
        raise ValueError(f"n_agents: swarm sizes must be >= 1, got {value!r}")
    distinct = tuple(sorted(set(sizes)))
    return distinct[0] if len(distinct) == 1 else distinct


def _sizes_of_text(text: str) -> list[int]:
    low, dash, high = text.strip().partition("-")
    try:
        if not dash:
            return [int(n) for n in text.split(",") if n.strip()]
        low, high = int(low), int(high)
    except ValueError:
        raise ValueError(
            f"n_agents must be a size (10), sizes (5,10,20,40) or a range (5-40), got {text!r}"
        ) from None
    if not 1 <= low <= high:
        raise ValueError(f"n_agents: a range runs from a size >= 1 up, got {text!r}")
    sizes = [low]
    while sizes[-1] * 2 < high:
        sizes.append(sizes[-1] * 2)
    return [*sizes, high] if high != low else sizes


@dataclass(frozen=True)
class TrainConfig:
    """Everything that defines a training run. Every field is logged to MLflow as a param.

    Environment (see `swarmcomm.env.EnvConfig`): ``task`` ... ``substeps``.
    Policy (paper, Section 4.3): each (action, observation) pair -> ``pair_hidden`` ->
    ``pair_embedding`` units (shared weights), the ``history`` embeddings concatenated ->
    ``head_hidden`` -> 2 wheel means; tanh activations; state-independent log-std: the
    ``network`` ``history``; others are registered (`swarmcomm.learn.models`, `platform list`).
    ``update_backend`` says how the update is computed (`swarmcomm.learn.backends`).
    TRPO defaults follow the authors' later code (max_kl 0.01, cg_iters 10, cg_damping 0.1,
    gamma 0.99, lambda 0.98, 5 value epochs).

    Departures from the paper, each off by default (see REPRODUCTION.md, "What makes the link
    task learnable"): ``critic = "central"`` (a value of the arena's global state; the policy
    stays decentralized), ``obs_norm`` (running standardization of the policy's and value's
    inputs), ``skip_unrewarded`` (no policy step on a batch without a single nonzero reward).

    Placement (`swarmcomm.learn.devices`): ``device`` runs the update, value fit and GAE,
    ``rollout_device`` the policy's inference during collection. Neither is part of the run key.
    """

    task: str = "edge"
    """the task: what the swarm is rewarded for (`platform list`)"""
    protocol: str = "2d"
    """the observation protocol: what each robot senses of its neighbours (`platform list`)"""
    history: int = 2
    """(action, observation) pairs each robot's policy sees (eta in the paper)"""
    seed: int = 0
    """seed of the placements, the exploration noise and the networks' initial weights"""
    n_agents: int | tuple[int, ...] = 10
    """robots per arena: one size, or several (a list, or a range such as 5-40: 5, 10, 20, 40,
    doubling); with several, each round's arenas are shared out over the sizes, smallest
    first, and one policy learns from all of them"""
    arena_size: float = 1.0
    """side of the square arena in metres"""
    radius: float = 0.2
    """communication radius in metres (the link task needs 0.1875 <= r < 0.25)"""
    n_distance: int = 4
    """distance bins of the neighbour histograms, over [0, radius]"""
    n_bearing: int = 8
    """bearing bins of the neighbour histograms, over [-pi, pi)"""
    max_neighbours: int = 32
    """rows of the neighbour-set protocols: the nearest this many neighbours within the radius"""
    episode_steps: int = 500
    """control steps of 0.1 s per episode"""
    substeps: int = 5
    """physics steps per control step"""
    iterations: int = 200
    """TRPO iterations (policy updates)"""
    n_envs: int = 16
    """arenas simulated at once"""
    episodes_per_iter: int = 16
    """episodes per iteration (a multiple of n_envs)"""
    network: str = "history"
    """the policy's and the local value's network (`platform list`)"""
    network_options: dict = field(default_factory=dict)
    """the network's own options, NAME=VALUE (`platform list` shows each network's)"""
    pair_hidden: int = 128
    """units of the first layer applied to each (action, observation) pair"""
    pair_embedding: int = 16
    """units of each pair's embedding"""
    head_hidden: int = 64
    """units of the layer over the concatenated embeddings"""
    init_log_std: float = -0.5
    """initial log standard deviation of the wheel actions"""
    max_kl: float = 0.01
    """TRPO's bound on the mean KL divergence of an update"""
    cg_iters: int = 10
    """conjugate-gradient iterations per update"""
    cg_damping: float = 0.1
    """damping added to the Fisher-vector product"""
    fvp_subsample: float = 0.2
    """share of the batch the Fisher-vector product reads"""
    line_search_steps: int = 10
    """backtracking steps of the line search"""
    line_search_backtrack: float = 0.5
    """step shrink factor of the line search"""
    gamma: float = 0.99
    """discount factor"""
    gae_lambda: float = 0.98
    """GAE's lambda"""
    normalize_advantages: bool = True
    """standardize the advantages of each batch"""
    value_lr: float = 1e-3
    """learning rate of the value network (Adam)"""
    value_epochs: int = 5
    """passes of the value fit over each batch"""
    value_minibatch: int = 4096
    """samples per value-fit step"""
    critic: str = "local"
    """local: V(robot history), as in the paper; central: V(arena state)"""
    obs_norm: bool = False
    """running standardization of the policy's and value's inputs (a departure)"""
    skip_unrewarded: bool = False
    """no policy step on a batch without a single nonzero reward (a departure)"""
    update_backend: str = "auto"
    """how the update is computed: autograd (any network), fast (the accelerators, for the
    networks they support), auto (fast where supported, else autograd)"""
    kernel_paths: str = "native"
    """the CPU kernels' instruction paths: native (the CPU's widest), narrow (those of a CPU
    without AVX2, on any x86-64; `swarmcomm.learn.devices.KERNEL_PATHS`). Floats differ
    between the two, so it is part of a run's key; the training process is started with it"""
    checkpoint_every: int = 10
    """iterations between checkpoints"""
    torch_threads: int = 1
    """torch threads of the training process"""
    device: str = "auto"
    """where the update learns: auto (CUDA if available; the default), cpu, cuda, cuda:N"""
    rollout_device: str = "cpu"
    """where the policy acts during collection (default: cpu; see benchmarks/)"""

    def __post_init__(self) -> None:
        object.__setattr__(self, "n_agents", swarm_sizes(self.n_agents))
        self.env_config(n_agents=self.sizes[0])  # validates the environment fields
        positive_ints = (
            "iterations",
            "n_envs",
            "episodes_per_iter",
            "pair_hidden",
            "pair_embedding",
            "head_hidden",
            "cg_iters",
            "line_search_steps",
            "value_epochs",
            "value_minibatch",
            "checkpoint_every",
            "torch_threads",
        )
        for name in positive_ints:
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        if self.episodes_per_iter % self.n_envs:
            raise ValueError(
                f"episodes_per_iter ({self.episodes_per_iter}) must be a multiple of n_envs "
                f"({self.n_envs}): every arena runs whole episodes"
            )
        for name in ("max_kl", "value_lr"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("gamma", "gae_lambda", "fvp_subsample", "line_search_backtrack"):
            value = getattr(self, name)
            if not 0 < value <= 1:
                raise ValueError(f"{name} must be in (0, 1], got {value!r}")
        if self.update_backend not in UPDATE_BACKENDS:
            raise ValueError(
                f"update_backend must be one of {', '.join(UPDATE_BACKENDS)}, "
                f"got {self.update_backend!r}"
            )
        kernel_paths_environment(self.kernel_paths)  # a known name
        if not isinstance(self.network, str):
            raise ValueError(f"network must be a network's name, got {self.network!r}")
        if not isinstance(self.network_options, dict):
            raise ValueError(f"network_options must be a table, got {self.network_options!r}")
        get_network(self.network).resolve(self.network_options)  # names and types checked
        check_fit(self.network, self.protocol)  # a set network needs a neighbour-set protocol
        if self.critic not in CRITICS:
            raise ValueError(f"critic must be one of {', '.join(CRITICS)}, got {self.critic!r}")
        for name in ("obs_norm", "skip_unrewarded"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be true or false, got {getattr(self, name)!r}")
        check_device_name(self.device)
        check_device_name(self.rollout_device)
        if self.cg_damping < 0:
            raise ValueError(f"cg_damping must be >= 0, got {self.cg_damping!r}")
        self._check_sizes()

    def _check_sizes(self) -> None:
        sizes = self.sizes
        if len(sizes) == 1:
            return
        if self.critic == "central":
            raise ValueError(
                "critic central reads the arena's state, whose size is the swarm's: "
                f"train one swarm size with it (n_agents = {sizes[0]}), or critic local"
            )
        if self.n_envs < len(sizes):
            raise ValueError(
                f"n_envs ({self.n_envs}) must be at least the number of swarm sizes "
                f"({len(sizes)}): every size needs an arena in every round"
            )

    @property
    def sizes(self) -> tuple[int, ...]:
        """The swarm sizes trained on, smallest first (one for most runs)."""
        return self.n_agents if isinstance(self.n_agents, tuple) else (self.n_agents,)

    def arena_groups(self) -> list[tuple[int, int]]:
        """``(robots, arenas)`` per swarm size: a round's ``n_envs`` arenas shared out evenly,
        the smaller sizes taking one more where they do not divide."""
        sizes = self.sizes
        share, extra = divmod(self.n_envs, len(sizes))
        return [(n, share + (g < extra)) for g, n in enumerate(sizes)]

    def env_configs(self) -> list["EnvConfig"]:
        """One environment per swarm size (`arena_groups`), seeded as `GROUP_SEED_STRIDE`
        says: a single size's is `env_config`'s."""
        return [
            self.env_config(n_envs=arenas, n_agents=n, seed=self.seed + g * GROUP_SEED_STRIDE)
            for g, (n, arenas) in enumerate(self.arena_groups())
        ]

    def env_config(
        self, n_envs: int | None = None, n_agents: int | None = None, seed: int | None = None
    ) -> "EnvConfig":
        """The environment of these settings; ``n_agents`` is needed where the config trains
        several swarm sizes (`env_configs` gives one per size)."""
        from swarmcomm.env import EnvConfig

        if n_agents is None and len(self.sizes) > 1:
            raise ValueError(
                f"this config trains swarm sizes {list(self.sizes)}: name one (n_agents=...)"
            )
        return EnvConfig(
            task=self.task,
            protocol=self.protocol,
            history=self.history,
            n_agents=self.sizes[0] if n_agents is None else n_agents,
            n_envs=self.n_envs if n_envs is None else n_envs,
            seed=self.seed if seed is None else seed,
            arena_size=self.arena_size,
            radius=self.radius,
            n_distance=self.n_distance,
            n_bearing=self.n_bearing,
            max_neighbours=self.max_neighbours,
            episode_steps=self.episode_steps,
            substeps=self.substeps,
        )

    def network_args(self) -> dict:
        """The keyword arguments that make a `HistoryPolicy` or a `ValueNet` of this run's
        network: its name, options and the layer sizes."""
        return {
            "pair_hidden": self.pair_hidden,
            "pair_embedding": self.pair_embedding,
            "head_hidden": self.head_hidden,
            "network": self.network,
            "network_options": self.network_options,
        }

    def to_dict(self) -> dict:
        """The fields as JSON would keep them (several swarm sizes as a list), copied: what
        `dataclasses.asdict` gives for fields of scalars, tuples and tables, in a tenth of its
        time (a sweep's run keys hash it once per cell)."""
        values = {f.name: plain_copy(getattr(self, f.name)) for f in fields(self)}
        if isinstance(self.n_agents, tuple):
            values["n_agents"] = list(self.n_agents)
        return values

    @classmethod
    def from_dict(cls, values: dict) -> "TrainConfig":
        known = {f.name for f in fields(cls)}
        unknown = set(values) - known
        if unknown:
            raise ValueError(f"unknown config field(s) {sorted(unknown)}; allowed: {sorted(known)}")
        return cls(**values)

    def with_overrides(self, **overrides) -> "TrainConfig":
        """A copy with the given fields replaced (None values are ignored)."""
        given = {k: v for k, v in overrides.items() if v is not None}
        known = {f.name for f in fields(self)}
        unknown = set(given) - known
        if unknown:
            raise ValueError(f"unknown config field(s) {sorted(unknown)}; allowed: {sorted(known)}")
        return replace(self, **given)


def plain_copy(value):
    """A copy of a field's value: tables and sequences rebuilt, item by item, scalars as they
    are (immutable); anything else deep-copied, as `dataclasses.asdict` does."""
    if isinstance(value, dict):
        return type(value)((plain_copy(k), plain_copy(v)) for k, v in value.items())
    if isinstance(value, list | tuple):
        return type(value)(plain_copy(v) for v in value)
    if value is None or isinstance(value, str | int | float | bool):
        return value
    return copy.deepcopy(value)


@cache
def field_docs(cls: type) -> dict[str, str]:
    """Field name -> its documentation: the string literal under the field in the class body
    (an attribute docstring)."""
    body = ast.parse(inspect.getsource(cls)).body[0].body
    docs = {}
    for statement, after in zip(body, body[1:], strict=False):
        is_doc = isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant)
        if isinstance(statement, ast.AnnAssign) and is_doc and isinstance(after.value.value, str):
            docs[statement.target.id] = after.value.value
    return docs


# Budget profiles: how much experience a run gets. An iteration of the last four is 16 episodes
# of 500 steps, 8,000 environment steps (80,000 robot-steps with 10 robots). smoke runs in
# seconds (CI); quick (0.48 M steps) shows the shape of a curve in minutes; paper (1.6 M) is the
# budget the first reproduction chose, where the edge curves are still rising; 5M and 10M are
# named by their environment steps: 10M is the budget of the authors' later public code
# (10 M steps per run), 5M half of it, where the edge task's curves level off.
BUDGETS: dict[str, dict] = {
    "smoke": {
        "iterations": 2,
        "n_envs": 2,
        "episodes_per_iter": 2,
        "episode_steps": 50,
        "checkpoint_every": 1,
    },
    "quick": {"iterations": 60, "n_envs": 16, "episodes_per_iter": 16},
    "paper": {"iterations": 200, "n_envs": 16, "episodes_per_iter": 16},
    "5M": {"iterations": 625, "n_envs": 16, "episodes_per_iter": 16},
    "10M": {"iterations": 1250, "n_envs": 16, "episodes_per_iter": 16},
}


def budget(name: str) -> dict:
    if name not in BUDGETS:
        raise ValueError(f"unknown budget {name!r}; allowed: {', '.join(BUDGETS)}")
    return dict(BUDGETS[name])
