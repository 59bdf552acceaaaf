"""``platform reproduce``: the paper's grid trained, evaluated and written up in one command.

1. the ``paper`` sweep (edge-history + edge-obs + link-obs) at a budget and number of seeds;
2. the final policies of the 2d and 2dsp cells run on other swarm sizes, next to random actions;
3. the three panels (mean +/- std) exported as PNG and SVG, with curve and final-value CSVs;
4. the report's generated blocks (setup, final tables, claims, swarm sizes) rewritten.

Supplementary sweeps (``--supplement link-long``) are trained after the grid at their own
files' budget and seeds, and get their own figure, table and claims.

Every step reads and writes the MLflow store only, so it resumes: finished cells are not
trained again and policies already evaluated on a size are not evaluated again.
"""

import re
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import pandas as pd
from mlflow.tracking import MlflowClient

from swarmcomm.analysis import (
    check_supplement_claims,
    final_trend,
    final_values,
    learning_curves,
    metric_histories,
    paper_claims,
    sweep_runs,
)
from swarmcomm.analysis.claims import Claim
from swarmcomm.analysis.figures import save_panels
from swarmcomm.analysis.report import (
    ablation_table,
    beats_random_everywhere,
    block_content,
    bounds_table,
    claims_table,
    config_changes,
    duration,
    final_table,
    replace_blocks,
    swarm_size_table,
    task_metrics,
)
from swarmcomm.learn import TrainConfig, evaluate_random
from swarmcomm.learn.evaluate import evaluate_scripted
from swarmcomm.learn.scripted import scripted_controllers
from swarmcomm.runs import train as runs_train
from swarmcomm.runs.paths import results_dir
from swarmcomm.runs.registry import Sweep, load_sweep, unique_cells
from swarmcomm.runs.sweep import SWEEP_EXPERIMENT, run_sweep
from swarmcomm.runs.tracking import open_store

SWEEP = "paper"
# The cells whose final policies are run on other swarm sizes: (panel, variant).
SIZE_CELLS = [("edge-obs", "2d"), ("link-obs", "2d"), ("link-obs", "2dsp")]
EVAL_SEED = 12345
ABLATION_EPISODES = 20  # each ablation run's mean actions on this many fresh placements
TEMPLATE = """# Reproducing the paper

Regenerate everything below with `platform reproduce` (see the commands in the README).
"""


@dataclass
class Options:
    budget: str = "quick"
    seeds: int = 8
    workers: int | None = None
    backend: str = "local"
    ray_address: str | None = None
    sizes: list[int] = field(default_factory=lambda: [5, 10, 20, 40])
    episodes: int = 10
    report: Path = Path("REPRODUCTION.md")
    figures: Path | None = None  # default: results/figures
    tracking_uri: str | None = None
    experiment: str = SWEEP_EXPERIMENT
    retries: int = 2
    train: bool = True  # False: write up what the store holds, train nothing
    supplements: list[str] = field(default_factory=list)  # more sweeps, at their files' settings
    force: bool = False  # rewrite blocks even from a store with fewer finished runs
    device: str | None = None  # where cells learn (default: each file's, else auto)
    rollout_device: str | None = None
    gpus_per_cell: float = 0.0  # with the Ray backend


def reproduce(
    options: Options, show_sweep: Callable | None = None, log: Callable[[str], None] = print
) -> Path:
    """Run every step; returns the report's path.

    Nothing recorded is lost: a sweep whose part of the report shows more finished runs than
    the store holds (a fresh clone's empty store, say) keeps its blocks and figures as they are,
    unless ``options.force``.
    """
    placement = (options.device, options.rollout_device)
    sweep = load_sweep(SWEEP, options.seeds, options.budget, *placement)
    supplements = [load_sweep(name, None, None, *placement) for name in options.supplements]
    client = open_store(options.tracking_uri)
    if options.train:
        for grid in (sweep, *supplements):
            log(f"[1/4] sweep {grid.name}: {len(unique_cells(grid))} cells")
            train_grid(grid, options, show_sweep)
    text = options.report.read_text() if options.report.exists() else TEMPLATE
    runs = finished_only(sweep_runs(client, sweep, options.experiment))
    write_paper = keeps_record(text, "setup", runs, options, log, sweep.name)
    # A supplement may be cut short: report its finished runs only, never partial curves.
    extra = []
    for supplement in supplements:
        supplement_runs = finished_only(sweep_runs(client, supplement, options.experiment))
        name = f"{'ablation' if supplement.baseline else 'final'}-{supplement.name}"
        if keeps_record(text, name, supplement_runs, options, log, supplement.name):
            extra.append((supplement, supplement_runs))
    if write_paper:
        finished = runs[runs.status == "FINISHED"]
        log(f"[2/4] swarm sizes {options.sizes}: {len(SIZE_CELLS)} variants x their seeds")
        trained, random = evaluate_sizes(client, sweep, finished, options, log)
    all_runs = pd.concat([runs, *(r for _, r in extra)], ignore_index=True)
    histories = metric_histories(client, list(all_runs["run_id"].dropna()))
    figures = options.figures or results_dir() / "figures"
    log(f"[3/4] figures -> {figures}")
    paper_runs = runs if write_paper else runs.iloc[:0]
    for path in export_figures(paper_runs, histories, figures, [r for _, r in extra]):
        log(f"  {path}")
    log(f"[4/4] report -> {options.report}")
    blocks = {}
    if write_paper:
        blocks = report_blocks(client, sweep, runs, histories, trained, random, options)
    supplement_sweeps = [s for s, _ in extra]
    supplement_runs = [r for _, r in extra]
    blocks.update(
        supplement_blocks(client, supplement_sweeps, supplement_runs, histories, options, log)
    )
    options.report.write_text(replace_blocks(text, blocks))
    return options.report


FINISHED_RUNS = re.compile(r"finished runs: (\d+) of")


def keeps_record(
    text: str,
    block_name: str,
    runs: pd.DataFrame,
    options: Options,
    log: Callable[[str], None],
    sweep_name: str,
) -> bool:
    """May the report's block be rewritten from ``runs``? Not from fewer finished runs."""
    reported = FINISHED_RUNS.search(block_content(text, block_name) or "")
    in_store = runs.dropna(subset=["run_id"]).drop_duplicates("key").shape[0]
    if options.force or reported is None or in_store >= int(reported.group(1)):
        return True
    log(
        f"  keeping the report's {sweep_name} results: the store holds {in_store} finished runs "
        f"of it, the report shows {reported.group(1)} (--force rewrites them)"
    )
    return False


def train_grid(sweep: Sweep, options: Options, show_sweep: Callable | None) -> None:
    from swarmcomm.runs.executors import make_executor

    executor = make_executor(
        options.backend, options.ray_address, options.workers, options.gpus_per_cell
    )
    try:
        counts = run_sweep(
            sweep, executor, options.tracking_uri, options.experiment, options.retries, show_sweep
        )
    finally:
        executor.shutdown()
    if counts["failed"]:
        # The report is still written from what finished; the failed cells show as fewer seeds.
        print(f"warning: {counts['failed']} cell(s) of {sweep.name} failed")


def evaluate_sizes(
    client: MlflowClient,
    sweep: Sweep,
    finished: pd.DataFrame,
    options: Options,
    log: Callable[[str], None],
) -> tuple[dict[str, pd.DataFrame], dict[str, pd.DataFrame]]:
    """Per task: trained rows (variant, seed, agents, metrics) and random-action rows."""
    configs = {cell.key: cell.config for cell in sweep.cells}
    trained: dict[str, list[dict]] = {}
    random: dict[str, pd.DataFrame] = {}
    for part, variant in SIZE_CELLS:
        if part not in sweep.parts:
            continue
        task = part_task(sweep, part)
        cells = finished[(finished.part == part) & (finished.variant == variant)]
        for _, cell in cells.iterrows():
            for row in evaluated_rows(client, cell.run_id, options, log):
                trained.setdefault(task, []).append(
                    {"part": part, "variant": variant, "seed": cell.seed, **row}
                )
            if task not in random:
                random[task] = random_rows(configs[cell.key], options)
    return {task: pd.DataFrame(rows) for task, rows in trained.items()}, random


def evaluated_rows(
    client: MlflowClient,
    run_id: str,
    options: Options,
    log: Callable[[str], None],
    sizes: list[int] | None = None,
) -> list[dict[str, float]]:
    """The run's evaluation on every size: read back from its metrics, or run now."""
    sizes = sizes or options.sizes
    metrics = client.get_run(run_id).data.metrics
    if all(f"eval_return_mean_n{n}" in metrics for n in sizes):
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
    log(f"  evaluating run {run_id} on {sizes} robots")
    return runs_train.evaluate_run(run_id, sizes, options.episodes, options.tracking_uri, EVAL_SEED)


def random_rows(config: TrainConfig, options: Options) -> pd.DataFrame:
    """Uniformly random wheel commands on every size, same episodes and seed as the policies."""
    return pd.DataFrame(
        [evaluate_random(config, n, options.episodes, EVAL_SEED) for n in options.sizes]
    )


def finished_only(runs: pd.DataFrame) -> pd.DataFrame:
    """The rows of finished runs; the others keep their cell but lose their run id."""
    return runs.assign(run_id=runs.run_id.where(runs.status == "FINISHED"))


def part_task(sweep: Sweep, part: str) -> str:
    return next(cell.config.task for cell in sweep.cells if cell.sweep == part)


def part_variants(sweep: Sweep, part: str) -> list[str]:
    return list(dict.fromkeys(cell.variant for cell in sweep.cells if cell.sweep == part))


def export_figures(
    runs: pd.DataFrame, histories: pd.DataFrame, out: Path, extra: list[pd.DataFrame] = ()
) -> list[Path]:
    """Each panel, and all three side by side, as PNG and SVG; the curves and finals as CSV.

    ``extra``: supplementary sweeps' runs, one figure per sweep. A sweep without finished runs
    writes nothing (a committed figure is never replaced by an empty one).
    """
    written = []
    curves = learning_curves(runs, histories)
    panels = [curves, *(learning_curves(e, histories) for e in extra)]
    for part_curves in panels:
        for part in dict.fromkeys(part_curves["part"]):
            for suffix in ("png", "svg"):
                panel = part_curves[part_curves.part == part]
                written.append(save_panels(panel, out / f"{part}.{suffix}"))
    if not curves.empty:
        written.append(save_panels(curves, out / f"{SWEEP}.png"))
        curves.to_csv(out / f"{SWEEP}-curves.csv", index=False)
        final_values(runs, histories).to_csv(out / f"{SWEEP}-final.csv", index=False)
        written += [out / f"{SWEEP}-curves.csv", out / f"{SWEEP}-final.csv"]
    return written


def final_frames(
    runs: pd.DataFrame, histories: pd.DataFrame, tasks: list[str]
) -> dict[str, pd.DataFrame]:
    """`final_values` of the return and of the tasks' metrics, and ``trend`` of the return."""
    metrics = ["return_mean"] + [m for task in tasks for m, _, _ in task_metrics(task)]
    finals = {m: final_values(runs, histories, m) for m in metrics}
    finals["trend"] = final_trend(runs, histories)
    return finals


def report_blocks(
    client: MlflowClient,
    sweep: Sweep,
    runs: pd.DataFrame,
    histories: pd.DataFrame,
    trained: dict[str, pd.DataFrame],
    random: dict[str, pd.DataFrame],
    options: Options,
) -> dict[str, str]:
    """The generated blocks of the report, by name."""
    finals = final_frames(runs, histories, sorted({cell.config.task for cell in sweep.cells}))
    blocks = {"setup": setup_text(client, sweep, runs, options)}
    for part in sweep.parts:
        blocks[f"final-{part}"] = final_table(
            finals, part, part_variants(sweep, part), part_task(sweep, part)
        )
    claims = paper_claims(lambda metric: finals.get(metric))
    blocks["claims"] = claims_table(claims)
    blocks.update(sizes_blocks(trained, random))
    return blocks


def sizes_blocks(
    trained: dict[str, pd.DataFrame], random: dict[str, pd.DataFrame], sweep: str | None = None
) -> dict[str, str]:
    """Per task, the swarm-size table and its verdict: block ``sizes-TASK`` (the paper grid's)
    or, for a supplementary sweep, ``sizes-SWEEP`` (``sizes-SWEEP-TASK`` with several tasks)."""
    blocks = {}
    for task, frame in trained.items():
        verdict = "supported" if beats_random_everywhere(frame, random[task]) else "not supported"
        name = f"sizes-{task}" if sweep is None else f"sizes-{sweep}"
        if sweep is not None and len(trained) > 1:
            name += f"-{task}"
        blocks[name] = (
            swarm_size_table(frame, random[task], task)
            + f"\n\nA policy trained with 10 robots beats random actions on every size: "
            f'**{verdict}** ("beats random": the lower end of the bootstrap 95 % CI of the '
            f"mean return over seeds lies above the random return)."
        )
    return blocks


def supplement_blocks(
    client: MlflowClient,
    supplements: list[Sweep],
    extra: list[pd.DataFrame],
    histories: pd.DataFrame,
    options: Options,
    log: Callable[[str], None],
) -> dict[str, str]:
    """Per supplementary sweep: its settings, final table and the claims it can test, and,
    for a sweep that includes a paper panel (``link-panel``), that panel's swarm-size table.

    A sweep with a ``baseline`` (an ablation) gets the ablation table instead: every arm next
    to the baseline, with each run's mean actions on fresh placements, plus the reference
    controllers (scripted chain, random actions) of its task.
    """
    blocks = {}
    for sweep, runs in zip(supplements, extra, strict=True):
        config = sweep.cells[0].config
        finals = final_frames(
            runs, histories, list(dict.fromkeys(c.config.task for c in sweep.cells))
        )
        lines = [
            f"Sweep `{sweep.name}` ({sweep.description}): {config.iterations} iterations x "
            f"{config.episodes_per_iter} episodes, finished runs: "
            f"{runs.run_id.notna().sum()} of {len(unique_cells(sweep))}.",
            "",
        ]
        if sweep.baseline:
            blocks[f"ablation-{sweep.name}"] = "\n".join(
                lines + [ablation_block(client, sweep, runs, histories, finals, options, log)]
            )
            if scripted_controllers(config.task):
                blocks[f"bounds-{sweep.name}"] = bounds_block(config, options)
            continue
        for part in sweep.parts:
            variants = part_variants(sweep, part)
            lines.append(final_table(finals, part, variants, part_task(sweep, part)))
        claims = supplement_claims(finals, sweep.parts)
        if claims:
            lines += ["", claims_table(claims)]
        blocks[f"final-{sweep.name}"] = "\n".join(lines)
        if any(part in sweep.parts for part, _ in SIZE_CELLS):
            finished = runs.dropna(subset=["run_id"])
            log(f"  {sweep.name}: swarm sizes {options.sizes}")
            trained, random = evaluate_sizes(client, sweep, finished, options, log)
            blocks.update(sizes_blocks(trained, random, sweep.name))
    return blocks


def supplement_claims(finals: dict[str, pd.DataFrame], parts: tuple[str, ...]) -> list[Claim]:
    """The paper's claims about those of ``parts`` that are its panels (a supplement that
    includes, e.g., ``link-obs`` at other settings), and 2dsp vs 1d / 2d for the other parts."""
    paper = [c for c in paper_claims(lambda metric: finals.get(metric)) if c.panel in parts]
    panels = {c.panel for c in paper}
    others = [
        claim
        for part in parts
        if part not in panels
        for claim in check_supplement_claims(finals["return_mean"], part)
    ]
    return paper + others


def ablation_block(
    client: MlflowClient,
    sweep: Sweep,
    runs: pd.DataFrame,
    histories: pd.DataFrame,
    finals: dict[str, pd.DataFrame],
    options: Options,
    log: Callable[[str], None],
) -> str:
    """The ablation table of a sweep with a baseline (see `ablation_table`)."""
    configs = {cell.variant: cell.config.to_dict() for cell in sweep.cells if cell.seed == 0}
    baseline = configs[sweep.baseline]
    changes = {variant: config_changes(c, baseline) for variant, c in configs.items()}
    diagnostics = ("explained_variance", "policy_std")
    ids = list(runs["run_id"].dropna())
    extra = pd.concat([histories, metric_histories(client, ids, diagnostics)], ignore_index=True)
    for metric in diagnostics:
        finals[metric] = final_values(runs, extra, metric)
    rows = []
    finished = runs.dropna(subset=["run_id"]).drop_duplicates("key")
    at_least = replace(options, episodes=max(options.episodes, ABLATION_EPISODES))
    for cell in finished.itertuples():
        n_agents = baseline["n_agents"]
        evaluated = evaluated_rows(client, cell.run_id, at_least, log, sizes=[n_agents])
        rows.append({"variant": cell.variant, "seed": cell.seed, **evaluated[0]})
    variants = part_variants(sweep, sweep.name)
    task = baseline["task"]
    return ablation_table(
        finals, sweep.name, variants, sweep.baseline, changes, pd.DataFrame(rows), task
    )


def bounds_block(config: TrainConfig, options: Options) -> str:
    """The task's scripted controllers and random actions on every evaluated swarm size."""
    sizes = sorted({5, 10, 20, *options.sizes})
    episodes = max(options.episodes, 20)
    rows = []
    for name in scripted_controllers(config.task):
        for n in sizes:
            evaluated = evaluate_scripted(name, config, n, episodes, EVAL_SEED)
            rows.append({"controller": f"scripted {name}", **evaluated})
    for n in sizes:
        rows.append(
            {"controller": "random actions", **evaluate_random(config, n, episodes, EVAL_SEED)}
        )
    return (
        bounds_table(rows, config.task)
        + f"\n\n{episodes} episodes per row, placements from evaluation seed {EVAL_SEED}."
    )


def setup_text(client: MlflowClient, sweep: Sweep, runs: pd.DataFrame, options: Options) -> str:
    """Budget, seeds, cells and the measured wall time of the sweep."""
    config = sweep.cells[0].config
    finished = runs[runs.status == "FINISHED"].drop_duplicates("key")
    starts, ends = [], []
    for run_id in finished["run_id"]:
        info = client.get_run(run_id).info
        starts.append(info.start_time / 1000)
        ends.append((info.end_time or info.start_time) / 1000)
    wall = max(ends) - min(starts) if starts else float("nan")
    compute = sum(e - s for s, e in zip(starts, ends, strict=True)) if starts else float("nan")
    episodes = config.iterations * config.episodes_per_iter
    return "\n".join(
        [
            f"- budget `{options.budget}`: {config.iterations} iterations x "
            f"{config.episodes_per_iter} episodes of {config.episode_steps} steps "
            f"= {episodes} episodes, {episodes * config.episode_steps * config.n_agents:,} "
            f"robot-steps per run",
            f"- seeds per variant: {options.seeds}; finished runs: "
            f"{len(finished)} of {len(unique_cells(sweep))}",
            f"- sweep wall time (first start to last end): {duration(wall)}; "
            f"training time summed over runs: {duration(compute)}",
            f"- final value of a run: its mean return over the last 10 iterations; swarm sizes: "
            f"{options.episodes} episodes per size, evaluation seed {EVAL_SEED}",
            f"- written {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}",
        ]
    )
