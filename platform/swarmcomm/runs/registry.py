"""Named sweeps: experiment files and their expansion into grid cells (the files' schema is
declared in `swarmcomm.runs.experiment_file`).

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

or includes other sweeps: ``include = ["edge-history", "edge-obs"]``. Either may say where its
cells train, ``device = "cuda"`` and ``rollout_device = "cpu"`` (`swarmcomm.learn.devices`;
``--device`` overrides them, an including file's overrides its parts'; placement is not part of
a cell's run key, so it is a top-level field, never a grid axis). Either may name modules to
import first, ``imports = ["my_tasks"]`` (found next to the file or on the Python path): a task
or protocol registered there is then known to the sweep and to every worker that trains it.

A sweep is named by its file's stem (``experiments/NAME.toml``) or given as a path to a file
anywhere (``platform sweep ./my-sweep.toml``); included names resolve next to the including file
first, then in the experiments folder.

A cell is one training run: the resolved config (defaults < budget < overrides < arm < grid
values < seed) and its run key, a stable hash of that config. Cells with the same key are the same
training, whichever sweeps they belong to.
"""

import hashlib
import itertools
import json
import math
import os
from dataclasses import dataclass, replace
from pathlib import Path

from swarmcomm.learn import TrainConfig, budget
from swarmcomm.learn.config import KEYED_FROM_DEFAULT
from swarmcomm.learn.devices import PLACEMENT_FIELDS
from swarmcomm.plugins import PluginError, import_modules
from swarmcomm.runs.experiment_file import (
    ExperimentError,
    ExperimentFile,
    read_experiment_file,
)

MAX_CELLS = 100_000  # more cells than any machine could train: a typo, refused before expansion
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
    "network": "",
    "network_options": "",
    "update_backend": "",
}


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
    imports: tuple[str, ...] = ()  # modules every process imports before building a cell
    import_paths: tuple[str, ...] = ()  # folders searched first for them (the files' folders)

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
    """A stable hash of the resolved config (16 hex digits), placement excluded: a cell trained
    on a GPU is the same cell as on a CPU. A field added since keys were first recorded is
    left out at its default (`KEYED_FROM_DEFAULT`), so a cell keeps the key it had."""
    what = {
        name: value
        for name, value in config.to_dict().items()
        if name not in PLACEMENT_FIELDS and not _at_unkeyed_default(name, value)
    }
    canonical = json.dumps(what, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()[:16]


def _value_name(value) -> str:
    """A grid value in a variant's name: a table (network_options) as its items, a list (swarm
    sizes) as its values joined by dashes."""
    if isinstance(value, dict):
        return "-".join(f"{k}{v}" for k, v in value.items()) or "defaults"
    if isinstance(value, list | tuple):
        return "-".join(str(v) for v in value)
    return str(value)


def _at_unkeyed_default(name: str, value) -> bool:
    return name in KEYED_FROM_DEFAULT and KEYED_FROM_DEFAULT[name] == value


def is_sweep_file(name: str) -> bool:
    """Does ``name`` give a file (``path/to/x.toml``) rather than a sweep's name?"""
    return name.endswith(".toml") or os.sep in name or "/" in name


def sweep_name(name: str) -> str:
    """The sweep's name for a name or a file path (its stem)."""
    return Path(name).stem if is_sweep_file(name) else name


def load_sweep(
    name: str,
    seeds: int | None = None,
    budget_name: str | None = None,
    device: str | None = None,
    rollout_device: str | None = None,
) -> Sweep:
    """Load and expand a sweep by name or file path; ``seeds``, ``budget_name``, ``device`` and
    ``rollout_device`` override the file's."""
    placement = {"device": device, "rollout_device": rollout_device}
    placement = {k: v for k, v in placement.items() if v is not None}  # checked by each cell
    if is_sweep_file(name):
        path = Path(name)
        if not path.is_file():
            raise ExperimentError(f"no sweep file {name!r}")
        return _load(path.stem, seeds, budget_name, placement, stack=(), path=path.resolve())
    return _load(name, seeds, budget_name, placement, stack=())


def _sweep_path(name: str, near: Path | None) -> Path:
    """``NAME.toml`` next to the including file if there, else in the experiments folder."""
    if near is not None and (near / f"{name}.toml").is_file():
        return near / f"{name}.toml"
    return experiments_dir() / f"{name}.toml"


def _load(
    name: str,
    seeds: int | None,
    budget_name: str | None,
    placement: dict[str, str],
    stack: tuple[str, ...],
    path: Path | None = None,
    near: Path | None = None,
) -> Sweep:
    path = path or _sweep_path(name, near)
    if not path.is_file():
        raise ExperimentError(f"unknown sweep {name!r}; allowed: {', '.join(list_sweeps())}")
    if name in stack:
        raise ExperimentError(f"{path}: include cycle {' -> '.join((*stack, name))}")
    spec = read_experiment_file(path)
    imports = _imports(path, spec.imports)
    given = {field: getattr(spec, field) for field in PLACEMENT_FIELDS}
    placement = {**{k: v for k, v in given.items() if v is not None}, **placement}
    if spec.include is not None:
        sweep = _load_include(path, name, spec, seeds, budget_name, placement, stack)
    else:
        sweep = _load_grid(path, name, spec, seeds, budget_name, placement)
    return replace(
        sweep,
        imports=tuple(dict.fromkeys((*imports, *sweep.imports))),
        import_paths=tuple(dict.fromkeys((*_folders(imports, path), *sweep.import_paths))),
    )


def _folders(imports: tuple[str, ...], path: Path) -> tuple[str, ...]:
    return (str(path.parent.resolve()),) if imports else ()


def _imports(path: Path, imports: list[str]) -> tuple[str, ...]:
    """Import the file's ``imports`` (before its cells are validated); returns their names."""
    try:
        import_modules(tuple(imports), _folders(tuple(imports), path))
    except PluginError as error:
        raise ExperimentError(f"{path}: field 'imports': {error}") from None
    return tuple(imports)


def _load_include(path, name, spec: ExperimentFile, seeds, budget_name, placement, stack) -> Sweep:
    parts = [
        _load(part, seeds, budget_name, placement, (*stack, name), near=path.parent)
        for part in spec.include
    ]
    cells = tuple(cell for part in parts for cell in part.cells)
    budgets = "+".join(dict.fromkeys(part.budget for part in parts))
    part_seeds = {part.seeds for part in parts}
    n_seeds = part_seeds.pop() if len(part_seeds) == 1 else 0
    names = tuple(p for part in parts for p in part.parts)
    imports = tuple(dict.fromkeys(i for part in parts for i in part.imports))
    folders = tuple(dict.fromkeys(f for part in parts for f in part.import_paths))
    return Sweep(
        name,
        spec.description,
        cells,
        names,
        budget=budgets,
        seeds=n_seeds,
        imports=imports,
        import_paths=folders,
    )


def _load_grid(path, name, spec: ExperimentFile, seeds, budget_name, placement) -> Sweep:
    grid, arms = spec.grid, spec.arms
    chosen_budget = budget_name or spec.budget
    n_seeds = seeds if seeds is not None else spec.seeds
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
        names += [f"{SHORT_NAMES.get(a, a)}{_value_name(values[a])}" for a in varying]
        variant = "-".join(names) or "default"
        for seed in range(n_seeds):
            settings = {**budget(chosen_budget), **spec.overrides, **arms.get(arm, {}), **values}
            settings.update(seed=seed, **placement)
            try:
                given = {k: v for k, v in settings.items() if v is not None}
                config = TrainConfig.from_dict(given)  # the defaults but for what is given
            except (ValueError, TypeError) as error:
                raise ExperimentError(f"{path}: cell {variant} (seed {seed}): {error}") from None
            cells.append(Cell(name, variant, seed, config, run_key(config)))
    variants = list(dict.fromkeys(cell.variant for cell in cells))
    if spec.baseline is not None and spec.baseline not in variants:
        raise ExperimentError(
            f"{path}: field 'baseline' is {spec.baseline!r}; allowed: {', '.join(variants)}"
        )
    return Sweep(
        name, spec.description, tuple(cells), (name,), spec.baseline, chosen_budget, n_seeds
    )


def unique_cells(sweep: Sweep) -> list[Cell]:
    """One cell per run key (the first occurrence), in sweep order."""
    seen: dict[str, Cell] = {}
    for cell in sweep.cells:
        seen.setdefault(cell.key, cell)
    return list(seen.values())
