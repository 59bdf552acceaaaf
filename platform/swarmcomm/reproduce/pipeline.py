"""The report pipeline: train the grid and its supplements, evaluate policies on other swarm
sizes, export the figures, rewrite the report's generated blocks. Generic over a `ReportSpec`.

Every step reads and writes the MLflow store only, so it resumes: finished cells are not
trained again and policies already evaluated on a size are not evaluated again.
"""

import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd
from mlflow.tracking import MlflowClient

from swarmcomm.analysis import (
    final_values,
    learning_curves,
    plateau_gains,
)
from swarmcomm.analysis.figures import save_panels
from swarmcomm.analysis.report import block_content, task_metrics
from swarmcomm.learn import TrainConfig
from swarmcomm.reproduce.spec import PAPER, ReportSpec
from swarmcomm.runs import train as runs_train
from swarmcomm.runs.baselines import (
    RANDOM,
    Baseline,
    baseline_episodes,
    baseline_row,
    recorded_baseline,
)
from swarmcomm.runs.cell_states import SWEEP_EXPERIMENT
from swarmcomm.runs.registry import Sweep, unique_cells
from swarmcomm.runs.sweep import run_sweep


@dataclass
class Options:
    budget: str | None = "quick"  # None: each experiment file's own
    seeds: int = 8
    workers: int | None = None
    backend: str = "local"
    ray_address: str | None = None
    sizes: list[int] = field(default_factory=lambda: [5, 10, 20, 40])
    episodes: int = 10
    report: Path = Path("REPRODUCTION.md")
    figures: Path | None = None  # default: results/figures beside the report (its links' folder)
    tracking_uri: str | None = None
    experiment: str = SWEEP_EXPERIMENT
    retries: int = 2
    train: bool = True  # False: write up what the store holds, train nothing
    simulate: bool = True  # False: evaluate nothing either (`MissingEvaluation` where one lacks)
    supplements: list[str] = field(default_factory=list)  # more sweeps, at their files' settings
    force: bool = False  # rewrite blocks even from a store with fewer finished runs
    device: str | None = None  # where cells learn (default: each file's, else auto)
    rollout_device: str | None = None
    gpus_per_cell: float = 0.0  # with the Ray backend


class MissingEvaluation(ValueError):
    """An evaluation the report needs that the store does not hold, with ``simulate`` off: an
    archive that lacks it regenerates its block only by simulating, on this CPU's floats."""

    def __init__(self, what: str) -> None:
        super().__init__(
            f"{what}: the store (and the archive it was imported from) lacks it; run without "
            "--no-simulate to evaluate it, then `platform archive` the runs to keep it"
        )


@dataclass
class Context:
    """What every step of one reproduction reads: the store, the options, the specification,
    where to log, and the metric histories of every run reported (once they are read)."""

    client: MlflowClient
    options: Options
    spec: ReportSpec = PAPER
    log: Callable[[str], None] = print
    histories: pd.DataFrame = field(default_factory=pd.DataFrame)


FINISHED_RUNS = re.compile(r"finished runs: (\d+) of")


def keeps_record(
    ctx: Context, text: str, block_name: str, runs: pd.DataFrame, sweep_name: str
) -> bool:
    """May the report's block be rewritten from ``runs``? Not from fewer finished runs."""
    reported = FINISHED_RUNS.search(block_content(text, block_name) or "")
    in_store = runs.dropna(subset=["run_id"]).drop_duplicates("key").shape[0]
    if ctx.options.force or reported is None or in_store >= int(reported.group(1)):
        return True
    ctx.log(
        f"  keeping the report's {sweep_name} results: the store holds {in_store} finished runs "
        f"of it, the report shows {reported.group(1)} (--force rewrites them)"
    )
    return False


def train_grids(
    sweeps: list[Sweep], options: Options, show_sweep: Callable | None, log: Callable[[str], None]
) -> None:
    """Each sweep in turn on one set of workers: a worker's start (imports, compiled kernels)
    takes seconds, paid once instead of once per sweep."""
    from swarmcomm.runs.executors import make_executor

    executor = make_executor(
        options.backend, options.ray_address, options.workers, options.gpus_per_cell
    )
    try:
        for sweep in sweeps:
            log(f"[1/4] sweep {sweep.name}: {len(unique_cells(sweep))} cells")
            counts = run_sweep(
                sweep,
                executor,
                options.tracking_uri,
                options.experiment,
                options.retries,
                show_sweep,
            )
            if counts["failed"]:
                # The report is still written from what finished; failed cells show as fewer seeds.
                print(f"warning: {counts['failed']} cell(s) of {sweep.name} failed")
    finally:
        executor.shutdown()


def evaluate_sizes(
    ctx: Context, sweep: Sweep, finished: pd.DataFrame
) -> tuple[dict[str, pd.DataFrame], dict[str, pd.DataFrame]]:
    """Per task: trained rows (variant, seed, agents, metrics) and random-action rows."""
    configs = {cell.key: cell.config for cell in sweep.cells}
    trained: dict[str, list[dict]] = {}
    random: dict[str, pd.DataFrame] = {}
    for part, variant in ctx.spec.size_cells:
        if part not in sweep.parts:
            continue
        task = part_task(sweep, part)
        cells = finished[(finished.part == part) & (finished.variant == variant)]
        for _, cell in cells.iterrows():
            for row in evaluated_rows(ctx, cell.run_id):
                trained.setdefault(task, []).append(
                    {"part": part, "variant": variant, "seed": cell.seed, **row}
                )
            if task not in random:
                random[task] = random_rows(ctx, configs[cell.key])
    return {task: pd.DataFrame(rows) for task, rows in trained.items()}, random


def evaluated_rows(
    ctx: Context, run_id: str, sizes: list[int] | None = None, episodes: int | None = None
) -> list[dict[str, float]]:
    """The run's evaluation on every size: read back from its metrics, or run now."""
    sizes = sizes or ctx.options.sizes
    metrics = ctx.client.get_run(run_id).data.metrics
    # (an evaluation recorded before the measures existed has no spread: evaluated again)
    if all(f"eval_return_mean_n{n}" in metrics and f"eval_spread_n{n}" in metrics for n in sizes):
        rows = []
        for n in sizes:
            suffix = f"_n{n}"
            row = {"agents": float(n)}
            row.update(
                {
                    key.removeprefix("eval_").removesuffix(suffix): value
                    for key, value in metrics.items()
                    if key.startswith("eval_") and key.endswith(suffix)
                }
            )
            rows.append(row)
        return rows
    if not ctx.options.simulate:
        name = ctx.client.get_run(run_id).info.run_name
        raise MissingEvaluation(f"run {run_id} ({name}) has no evaluation on {sizes} robots")
    ctx.log(f"  evaluating run {run_id} on {sizes} robots")
    episodes = episodes or ctx.options.episodes
    uri = ctx.options.tracking_uri
    return runs_train.evaluate_run(run_id, sizes, episodes, uri, ctx.spec.eval_seed)


def random_rows(ctx: Context, config: TrainConfig) -> pd.DataFrame:
    """Uniformly random wheel commands on every size, same episodes and seed as the policies
    (baseline runs of the store, evaluated and recorded when missing)."""
    return pd.DataFrame(
        [baseline_row(baseline_values(ctx, config, RANDOM, n), n) for n in ctx.options.sizes]
    )


def baseline_values(
    ctx: Context, config: TrainConfig, controller: str, n_agents: int, episodes: int | None = None
) -> dict:
    """A reference controller's per-episode values on ``config``'s arena (`baseline_episodes`),
    with the report's evaluation seed and, unless given, its episodes per evaluation."""
    baseline = Baseline(controller, n_agents, episodes or ctx.options.episodes, ctx.spec.eval_seed)
    if not ctx.options.simulate:
        values = recorded_baseline(ctx.client, config, baseline)
        if values is None:
            raise MissingEvaluation(
                f"no evaluation of {controller} commands on {config.task} ({n_agents} robots, "
                f"{baseline.episodes} episodes)"
            )
        return values
    return baseline_episodes(ctx.client, config, baseline, ctx.log)


def finished_only(runs: pd.DataFrame) -> pd.DataFrame:
    """The rows of finished runs; the others keep their cell but lose their run id."""
    return runs.assign(run_id=runs.run_id.where(runs.status == "FINISHED"))


def part_task(sweep: Sweep, part: str) -> str:
    return next(cell.config.task for cell in sweep.cells if cell.sweep == part)


def part_variants(sweep: Sweep, part: str) -> list[str]:
    return list(dict.fromkeys(cell.variant for cell in sweep.cells if cell.sweep == part))


def export_figures(
    ctx: Context, runs: pd.DataFrame, out: Path, extra: list[pd.DataFrame] = ()
) -> list[Path]:
    """Each panel, and all of the grid's side by side, as PNG and SVG; the curves and finals as
    CSV. ``extra``: supplementary sweeps' runs, one figure per sweep. A sweep without finished
    runs writes nothing (a committed figure is never replaced by an empty one)."""
    written = []
    curves = learning_curves(runs, ctx.histories)
    for frame in [runs, *extra]:
        for part in dict.fromkeys(frame["part"]):
            part_runs = frame[frame.part == part]
            x = figure_x(part_runs, ctx.histories)
            panel = learning_curves(part_runs, ctx.histories, x=x)
            if panel.empty:
                continue
            for suffix in ("png", "svg"):
                written.append(save_panels(panel, out / f"{part}.{suffix}", x))
    if not curves.empty:
        name = ctx.spec.sweep
        x = figure_x(runs, ctx.histories)
        written.append(
            save_panels(learning_curves(runs, ctx.histories, x=x), out / f"{name}.png", x)
        )
        curves.to_csv(out / f"{name}-curves.csv", index=False)
        final_values(runs, ctx.histories).to_csv(out / f"{name}-final.csv", index=False)
        written += [out / f"{name}-curves.csv", out / f"{name}-final.csv"]
    return written


def figure_x(runs: pd.DataFrame, histories: pd.DataFrame) -> str:
    """A figure's x axis: iterations where its runs' iterations are all alike in environment
    steps, else environment steps (an arm with half-size iterations plots at its experience)."""
    steps = histories[(histories.metric == "env_steps") & histories.run_id.isin(runs.run_id)]
    per_iteration = (steps["value"] / steps["step"]).round(6).unique()
    return "iteration" if len(per_iteration) <= 1 else "env_steps"


def final_frames(ctx: Context, runs: pd.DataFrame, tasks: list[str]) -> dict[str, pd.DataFrame]:
    """`final_values` of the return and of the tasks' metrics, and ``plateau`` of the return
    (`plateau_gains`: is each curve at its plateau?)."""
    metrics = ["return_mean"] + [m for task in tasks for m, _, _ in task_metrics(task)]
    finals = {m: final_values(runs, ctx.histories, m) for m in metrics}
    finals["plateau"] = plateau_gains(runs, ctx.histories)
    return finals
