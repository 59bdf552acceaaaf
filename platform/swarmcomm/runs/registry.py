"""Named sweeps: experiment files, their validation and their expansion into grid cells.

An experiment file ``experiments/NAME.toml`` either lists grid axes::

    description = "..."
    budget = "paper"          # smoke | quick | paper
    seeds = 8                 # seeds 0 .. seeds-1
    [grid]                    # every TrainConfig field but seed; lists of values
    task = ["edge"]
    protocol = ["2d", "1d"]
    history = [2]
    [overrides]               # optional: fixed values for every cell
    max_kl = 0.02
    [arms.logstd0]            # optional: named variants, each a table of its own settings
    init_log_std = 0.0        # (an empty table is the defaults); arms x grid values x seeds
    baseline = "faithful"     # optional: the variant every other is compared with (an ablation)

or includes other sweeps: ``include = ["edge-history", "edge-obs"]``.

A cell is one training run: the resolved config (defaults < budget < overrides < arm < grid
values < seed) and its run key, a stable hash of that config. Cells with the same key are the same
training, whichever sweeps they belong to.
"""

import hashlib
import itertools
import json
import math
import os
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path

from swarmcomm.learn import BUDGETS, TrainConfig, budget

MAX_CELLS = 100_000  # more cells than any machine could train: a typo, refused before expansion
TOP_LEVEL = ("description", "budget", "seeds", "grid", "overrides", "arms", "baseline", "include")
# Explicit short names for variant names (what varies, seed excluded).
SHORT_NAMES = {
    "task": "",
    "protocol": "",
    "history": "h",
    "max_kl": "kl",
    "gamma": "g",
    "gae_lambda": "lam",
    "value_lr": "vlr",
    "n_agents": "n",
    "radius": "r",
    "episodes_per_iter": "ep",
    "n_envs": "env",
    "pair_hidden": "ph",
    "pair_embedding": "pe",
    "head_hidden": "hh",
    "iterations": "it",
}


class ExperimentError(ValueError):
    """A malformed experiment file; the message names the file and the field."""


@dataclass(frozen=True)
class Cell:
    sweep: str
    variant: str
    seed: int
    config: TrainConfig
    key: str


@dataclass(frozen=True)
class Sweep:
    name: str
    description: str
    cells: tuple[Cell, ...]
    parts: tuple[str, ...]  # the sweeps it consists of (itself for a grid file)
    baseline: str | None = None  # the variant the others are compared with, if any
    budget: str = ""  # the resolved budget ("paper", or "paper+quick" for mixed parts)
    seeds: int = 0  # seeds per variant (0 when the parts differ)

    @property
    def label(self) -> str:
        """How a person names this invocation, e.g. ``paper · quick · 8 seeds``."""
        seeds = f"{self.seeds} seeds" if self.seeds else "mixed seeds"
        return f"{self.name} · {self.budget} · {seeds}"

    def variants(self) -> list[str]:
        """Variant names, qualified by their part (``edge-obs/2d``) in a multi-part sweep."""
        if len(self.parts) == 1:
            return list(dict.fromkeys(cell.variant for cell in self.cells))
        return list(dict.fromkeys(f"{cell.sweep}/{cell.variant}" for cell in self.cells))


def experiments_dir() -> Path:
    """``$SWARMCOMM_EXPERIMENTS``, else ``./experiments``, else the repository's experiments/."""
    if "SWARMCOMM_EXPERIMENTS" in os.environ:
        return Path(os.environ["SWARMCOMM_EXPERIMENTS"])
    local = Path("experiments")
    if local.is_dir():
        return local
    return Path(__file__).resolve().parents[3] / "experiments"


def list_sweeps() -> list[str]:
    return sorted(path.stem for path in experiments_dir().glob("*.toml"))


def run_key(config: TrainConfig) -> str:
    """A stable hash of the resolved config (16 hex digits)."""
    canonical = json.dumps(config.to_dict(), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()[:16]


def load_sweep(name: str, seeds: int | None = None, budget_name: str | None = None) -> Sweep:
    """Load and expand a named sweep; ``seeds`` and ``budget_name`` override the file's."""
    return _load(name, seeds, budget_name, stack=())


def _load(name: str, seeds: int | None, budget_name: str | None, stack: tuple[str, ...]) -> Sweep:
    path = experiments_dir() / f"{name}.toml"
    if not path.is_file():
        raise ExperimentError(f"unknown sweep {name!r}; allowed: {', '.join(list_sweeps())}")
    if name in stack:
        raise ExperimentError(f"{path}: include cycle {' -> '.join((*stack, name))}")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as error:
        raise ExperimentError(f"{path}: not valid TOML: {error}") from None
    unknown = set(data) - set(TOP_LEVEL)
    if unknown:
        raise ExperimentError(
            f"{path}: unknown field(s) {sorted(unknown)}; allowed: {', '.join(TOP_LEVEL)}"
        )
    description = str(data.get("description", ""))
    if "include" in data:
        return _load_include(path, name, description, data, seeds, budget_name, stack)
    return _load_grid(path, name, description, data, seeds, budget_name)


def _load_include(path, name, description, data, seeds, budget_name, stack) -> Sweep:
    if "grid" in data or "arms" in data or "baseline" in data:
        raise ExperimentError(f"{path}: give either 'include' or 'grid'/'arms', not both")
    include = data["include"]
    if not isinstance(include, list) or not include or not all(isinstance(i, str) for i in include):
        raise ExperimentError(f"{path}: field 'include' must be a non-empty list of sweep names")
    parts = [_load(part, seeds, budget_name, (*stack, name)) for part in include]
    cells = tuple(cell for part in parts for cell in part.cells)
    budgets = "+".join(dict.fromkeys(part.budget for part in parts))
    part_seeds = {part.seeds for part in parts}
    n_seeds = part_seeds.pop() if len(part_seeds) == 1 else 0
    names = tuple(p for part in parts for p in part.parts)
    return Sweep(name, description, cells, names, budget=budgets, seeds=n_seeds)


def _load_grid(path, name, description, data, seeds, budget_name) -> Sweep:
    config_fields = {f.name for f in fields(TrainConfig)} - {"seed"}
    grid = data.get("grid", {})
    arms = _arms(path, data, config_fields)
    if not isinstance(grid, dict):
        raise ExperimentError(f"{path}: field 'grid' must be a table of lists")
    for axis, values in grid.items():
        if axis not in config_fields:
            raise ExperimentError(
                f"{path}: field 'grid.{axis}' is not a config field; "
                f"allowed: {', '.join(sorted(config_fields))}"
            )
        if not isinstance(values, list) or not values:
            raise ExperimentError(f"{path}: field 'grid.{axis}' must be a non-empty list")
    overrides = data.get("overrides", {})
    if not isinstance(overrides, dict):
        raise ExperimentError(f"{path}: field 'overrides' must be a table")
    for field in overrides:
        if field not in config_fields:
            raise ExperimentError(
                f"{path}: field 'overrides.{field}' is not a config field; "
                f"allowed: {', '.join(sorted(config_fields))}"
            )
    chosen_budget = budget_name or data.get("budget", "paper")
    if chosen_budget not in BUDGETS:
        raise ExperimentError(
            f"{path}: field 'budget' is {chosen_budget!r}; allowed: {', '.join(BUDGETS)}"
        )
    n_seeds = seeds if seeds is not None else data.get("seeds", 1)
    if not isinstance(n_seeds, int) or isinstance(n_seeds, bool) or n_seeds < 1:
        raise ExperimentError(f"{path}: field 'seeds' must be an integer >= 1, got {n_seeds!r}")

    n_cells = max(1, len(arms)) * math.prod(len(values) for values in grid.values()) * n_seeds
    if n_cells > MAX_CELLS:
        raise ExperimentError(
            f"{path}: {n_cells:,} cells (arms x grid values x seeds) is more than any machine "
            f"could train (at most {MAX_CELLS:,}); check 'seeds' and the grid"
        )
    varying = [axis for axis, values in grid.items() if len(values) > 1]
    cells = []
    for arm, combo in itertools.product(arms or {"": {}}, itertools.product(*grid.values())):
        values = dict(zip(grid, combo, strict=True))
        names = [arm] if arm else []
        names += [f"{SHORT_NAMES.get(a, a)}{values[a]}" for a in varying]
        variant = "-".join(names) or "default"
        for seed in range(n_seeds):
            settings = {**budget(chosen_budget), **overrides, **arms.get(arm, {}), **values}
            settings["seed"] = seed
            try:
                config = TrainConfig().with_overrides(**settings)
            except (ValueError, TypeError) as error:
                raise ExperimentError(f"{path}: cell {variant} (seed {seed}): {error}") from None
            cells.append(Cell(name, variant, seed, config, run_key(config)))
    baseline = data.get("baseline")
    variants = list(dict.fromkeys(cell.variant for cell in cells))
    if baseline is not None and baseline not in variants:
        raise ExperimentError(
            f"{path}: field 'baseline' is {baseline!r}; allowed: {', '.join(variants)}"
        )
    return Sweep(name, description, tuple(cells), (name,), baseline, chosen_budget, n_seeds)


def _arms(path: Path, data: dict, config_fields: set[str]) -> dict[str, dict]:
    """The file's named arms ``{name: {field: value}}`` (empty when it has none)."""
    arms = data.get("arms", {})
    if not isinstance(arms, dict) or not all(isinstance(a, dict) for a in arms.values()):
        raise ExperimentError(f"{path}: field 'arms' must be a table of tables ([arms.NAME])")
    for arm, settings in arms.items():
        for field in settings:
            if field not in config_fields:
                raise ExperimentError(
                    f"{path}: field 'arms.{arm}.{field}' is not a config field; "
                    f"allowed: {', '.join(sorted(config_fields))}"
                )
    return arms


def unique_cells(sweep: Sweep) -> list[Cell]:
    """One cell per run key (the first occurrence), in sweep order."""
    seen: dict[str, Cell] = {}
    for cell in sweep.cells:
        seen.setdefault(cell.key, cell)
    return list(seen.values())
