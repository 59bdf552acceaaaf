"""The report's generated blocks: the grid's setup, final tables, claims and swarm sizes; each
supplement's table and claims; an ablation's table and its task's reference controllers."""

import json
import time
from collections.abc import Callable
from dataclasses import replace

import pandas as pd
from mlflow import MlflowClient

from swarmcomm.analysis import departures, final_values, metric_histories
from swarmcomm.analysis.claims import (
    Claim,
    margin_sensitivity,
    representation_claims,
    representation_of,
)
from swarmcomm.analysis.report import (
    ablation_table,
    beats_random_everywhere,
    bounds_table,
    claims_table,
    config_changes,
    departures_text,
    duration,
    final_table,
    markdown_table,
    measures_table,
    swarm_size_table,
    weight_sharing_table,
)
from swarmcomm.learn import TrainConfig
from swarmcomm.learn.scripted import scripted_controllers
from swarmcomm.reproduce.pipeline import (
    Context,
    baseline_values,
    evaluate_sizes,
    evaluated_rows,
    final_frames,
    part_task,
    part_variants,
)
from swarmcomm.reproduce.spec import PAPER, ReportSpec
from swarmcomm.runs.baselines import RANDOM, baseline_row
from swarmcomm.runs.registry import Sweep, unique_cells
from swarmcomm.tasks import get_task

Sizes = dict[str, pd.DataFrame]  # task -> evaluation rows


def grid_blocks(
    ctx: Context, sweep: Sweep, runs: pd.DataFrame, trained: Sizes, random: Sizes
) -> dict[str, str]:
    """The grid's generated blocks, by name: setup, ``final-PART``, claims, ``sizes-TASK``."""
    finals = final_frames(ctx, runs, sorted({cell.config.task for cell in sweep.cells}))
    finals.update(baseline_frames(ctx, sweep))
    blocks = {"setup": setup_text(ctx, sweep, runs)}
    for part in sweep.parts:
        blocks[f"final-{part}"] = final_table(
            finals, part, part_variants(sweep, part), part_task(sweep, part)
        )
    claims = ctx.spec.claims(lambda metric: finals.get(metric))
    blocks["claims"] = claims_table(claims, finals["plateau"])
    if ctx.spec.claims_at_margin is not None:
        blocks["margins"] = margins_table(ctx, finals)
    blocks.update(measures_blocks(ctx, sweep, runs))
    if ctx.spec.weight_sharing:
        record = ctx.options.report.parent / ctx.spec.weight_sharing
        if record.exists():
            blocks["weight-sharing"] = weight_sharing_table(json.loads(record.read_text()))
    blocks.update(sizes_blocks(trained, random))
    return blocks


def margins_table(ctx: Context, finals: dict[str, pd.DataFrame]) -> str:
    """The equivalence claims' verdicts at margins of 5, 10 and 20 % (`margin_sensitivity`)."""
    table = margin_sensitivity(lambda margin: ctx.spec.claims_at_margin(finals.get, margin))
    if table.empty:
        return "No equivalence claim could be tested."
    return markdown_table(table.to_dict("records"), list(table.columns))


def measures_blocks(ctx: Context, sweep: Sweep, runs: pd.DataFrame) -> dict[str, str]:
    """Per panel, block ``measures-PART``: every finished run's final policy on fresh placements
    with the training swarm size (success, spread, coverage) against random commands."""
    blocks = {}
    finished = runs.dropna(subset=["run_id"])
    for part in sweep.parts:
        cells = finished[finished.part == part].drop_duplicates("key")  # a cell in two parts too
        if cells.empty:
            continue
        config = next(cell.config for cell in sweep.cells if cell.sweep == part)
        n = config.n_agents
        rows = [
            {"variant": cell.variant, "seed": cell.seed, **evaluated_rows(ctx, cell.run_id, [n])[0]}
            for cell in cells.itertuples()
        ]
        random = baseline_values(ctx, config, RANDOM, n)
        rule = get_task(config.task).fulfilled_rule
        blocks[f"measures-{part}"] = (
            measures_table(pd.DataFrame(rows), random, part_variants(sweep, part))
            + f"\n\n{n} robots, {ctx.options.episodes} episodes per run (placements from seed "
            f"{ctx.spec.eval_seed}), mean actions. Success: the task is fulfilled ({rule}) in "
            f"at least half of the episode's last 100 steps; spread: the mean distance between "
            f"two robots over those steps"
            + ("; coverage: the share of the segment between the points within the radius of "
               "a robot" if "coverage" in random else "")
            + "."
        )  # fmt: skip
    return blocks


def baseline_frames(ctx: Context, sweep: Sweep) -> dict[str, pd.DataFrame]:
    """The specification's baseline values the claims read (`ReportSpec.baselines`): per name,
    random commands' per-episode values of a metric on a part's arena, as a ``value`` column."""
    frames = {}
    as_panel = dict(ctx.spec.panels_at_other_settings)
    for name, part, metric in ctx.spec.baselines:
        cells = [cell for cell in sweep.cells if as_panel.get(cell.sweep, cell.sweep) == part]
        if not cells:
            continue
        config = cells[0].config
        values = baseline_values(ctx, config, RANDOM, config.n_agents, ctx.spec.baseline_episodes)
        frames[name] = pd.DataFrame({"value": values[metric]})
    return frames


def sizes_blocks(trained: Sizes, random: Sizes, sweep: str | None = None) -> dict[str, str]:
    """Per task, the swarm-size table and its verdict: block ``sizes-TASK`` (the grid's) or,
    for a supplementary sweep, ``sizes-SWEEP`` (``sizes-SWEEP-TASK`` with several tasks)."""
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


def supplement_blocks(ctx: Context, supplements: list[tuple[Sweep, pd.DataFrame]]) -> dict:
    """Per supplementary sweep (and its runs): its settings, final table and the claims it can
    test, and, for a sweep that includes an evaluated panel (a file that includes
    ``link-obs``), that panel's swarm-size table.

    A sweep with a ``baseline`` (an ablation) gets the ablation table instead: every arm next
    to the baseline, with each run's mean actions on fresh placements, plus the reference
    controllers (scripted chain, random actions) of its task.
    """
    blocks = {}
    for sweep, runs in supplements:
        config = sweep.cells[0].config
        finals = final_frames(ctx, runs, list(dict.fromkeys(c.config.task for c in sweep.cells)))
        finals.update(baseline_frames(ctx, sweep))
        lines = [
            f"Sweep `{sweep.name}` ({sweep.description}): {config.iterations} iterations x "
            f"{config.episodes_per_iter} episodes, finished runs: "
            f"{runs.run_id.notna().sum()} of {len(unique_cells(sweep))}, trained by commit "
            f"{commits_text(runs)}.",
            "",
        ]
        if sweep.name in ctx.spec.representations:
            blocks.update(representation_blocks(ctx, sweep, runs, finals, lines))
            continue
        if sweep.baseline:
            blocks[f"ablation-{sweep.name}"] = "\n".join(
                lines + [ablation_block(ctx, sweep, runs, finals)]
            )
            if scripted_controllers(config.task):
                blocks[f"bounds-{sweep.name}"] = bounds_block(ctx, config)
            continue
        for part in sweep.parts:
            variants = part_variants(sweep, part)
            lines.append(final_table(finals, part, variants, part_task(sweep, part)))
        claims = supplement_claims(finals, sweep.parts, ctx.spec)
        if claims:
            lines += ["", claims_table(claims, finals["plateau"])]
        blocks[f"final-{sweep.name}"] = "\n".join(lines)
        if any(part in sweep.parts for part, _ in ctx.spec.size_cells):
            ctx.log(f"  {sweep.name}: swarm sizes {ctx.options.sizes}")
            trained, random = evaluate_sizes(ctx, sweep, runs.dropna(subset=["run_id"]))
            blocks.update(sizes_blocks(trained, random, sweep.name))
    return blocks


def representation_blocks(
    ctx: Context,
    sweep: Sweep,
    runs: pd.DataFrame,
    finals: dict[str, pd.DataFrame],
    lines: list[str],
) -> dict[str, str]:
    """A representation grid (`ReportSpec.representations`): block ``final-NAME`` (``lines``,
    each part's final table and the follow-up's claims) and per part ``sizes-PART``: every
    final policy, mean actions, on each of ``representation_sizes`` robots next to random
    commands (the returns of arenas of other sizes are not comparable: rewards sum over
    robots or pairs, so the table compares within a size)."""
    sizes = list(ctx.spec.representation_sizes)
    finished = runs.dropna(subset=["run_id"]).drop_duplicates("key")
    ctx.log(f"  {sweep.name}: every final policy on {sizes} robots")
    evaluated, random_returns, blocks = [], {}, {}
    for part in sweep.parts:
        config = next(cell.config for cell in sweep.cells if cell.sweep == part)
        rows = [
            {"part": part, "variant": cell.variant, "seed": cell.seed, **row}
            for cell in finished[finished.part == part].itertuples()
            for row in evaluated_rows(ctx, cell.run_id, sizes)
        ]
        if rows:  # random commands only beside finished policies (nothing to simulate else)
            random = {n: baseline_values(ctx, config, RANDOM, n) for n in sizes}
            random_returns.update({(part, n): values["return"] for n, values in random.items()})
            frame = pd.DataFrame(rows)
            frame["trained_on"] = [representation_of(v)[1] for v in frame.variant]
            table = pd.DataFrame([baseline_row(random[n], n) for n in sizes])
            blocks[f"sizes-{part}"] = (
                swarm_size_table(frame, table, config.task)
                + f"\n\n{ctx.options.episodes} episodes per run and size (placements from seed "
                f"{ctx.spec.eval_seed}); beats random: the lower end of the bootstrap 95 % CI "
                "of the mean return over seeds lies above random commands' return."
            )
            evaluated += rows
        lines.append(final_table(finals, part, part_variants(sweep, part), config.task))
    columns = ["part", "variant", "seed", "agents", "return_mean"]
    evaluated_frame = pd.DataFrame(evaluated) if evaluated else pd.DataFrame(columns=columns)
    claims = representation_claims(
        finals["return_mean"], evaluated_frame, random_returns, sweep.parts
    )
    if claims:
        lines += ["", claims_table(claims, finals["plateau"])]
    blocks[f"final-{sweep.name}"] = "\n".join(lines)
    return blocks


def supplement_claims(
    finals: dict[str, pd.DataFrame], parts: tuple[str, ...], spec: ReportSpec = PAPER
) -> list[Claim]:
    """The specification's claims about those of ``parts`` that are its panels (a supplement
    that includes, e.g., ``link-obs`` at other settings) or train one of its panels at other
    settings (``edge-obs-long``: the panel's claims, under the part's name), and its other
    claims (2dsp vs 1d / 2d) for the rest."""
    grid = [c for c in spec.claims(lambda metric: finals.get(metric)) if c.panel in parts]
    claims, covered = list(grid), {c.panel for c in grid}
    for part, panel in spec.panels_at_other_settings:
        if part in parts and part not in covered:
            as_panel = [c for c in spec.claims(_renamed(finals, part, panel)) if c.panel == panel]
            claims += [replace(claim, panel=part) for claim in as_panel]
            covered.add(part)
    claims += [
        claim
        for part in parts
        if part not in covered
        for claim in spec.other_claims(finals["return_mean"], part)
    ]
    return claims


def _renamed(finals: dict[str, pd.DataFrame], part: str, panel: str) -> Callable:
    """``metric -> final values`` of ``part``'s runs only, labelled as ``panel``'s."""

    def finals_of(metric: str) -> pd.DataFrame | None:
        frame = finals.get(metric)
        if frame is None or "part" not in frame.columns:  # a baseline's values: no parts
            return frame
        return frame[frame.part == part].assign(part=panel)

    return finals_of


def ablation_block(
    ctx: Context, sweep: Sweep, runs: pd.DataFrame, finals: dict[str, pd.DataFrame]
) -> str:
    """The ablation table of a sweep with a baseline (see `ablation_table`)."""
    configs = {cell.variant: cell.config.to_dict() for cell in sweep.cells if cell.seed == 0}
    baseline = configs[sweep.baseline]
    changes = {variant: config_changes(c, baseline) for variant, c in configs.items()}
    diagnostics = ("explained_variance", "policy_std")
    ids = list(runs["run_id"].dropna())
    extra = metric_histories(ctx.client, ids, diagnostics)
    extra = pd.concat([ctx.histories, extra], ignore_index=True)
    for metric in diagnostics:
        finals[metric] = final_values(runs, extra, metric)
    rows = []
    finished = runs.dropna(subset=["run_id"]).drop_duplicates("key")
    episodes = max(ctx.options.episodes, ctx.spec.ablation_episodes)
    for cell in finished.itertuples():
        evaluated = evaluated_rows(ctx, cell.run_id, [baseline["n_agents"]], episodes)
        rows.append({"variant": cell.variant, "seed": cell.seed, **evaluated[0]})
    variants = part_variants(sweep, sweep.name)
    task = baseline["task"]
    table = ablation_table(
        finals, sweep.name, variants, sweep.baseline, changes, pd.DataFrame(rows), task
    )
    if sweep.name not in ctx.spec.departure_sweeps:
        return table
    parted = {
        metric: departures(finished, extra, sweep.baseline, metric)
        for metric in ("policy_std", "return_mean")
    }
    text = departures_text(parted, sweep.baseline)
    return f"{table}\n\n{text}" if text else table


def bounds_block(ctx: Context, config: TrainConfig) -> str:
    """The task's scripted controllers and random actions on every evaluated swarm size."""
    sizes = sorted({5, 10, 20, *ctx.options.sizes})
    episodes, seed = max(ctx.options.episodes, 20), ctx.spec.eval_seed
    rows = []
    for name in [*scripted_controllers(config.task), RANDOM]:
        label = "random actions" if name == RANDOM else f"scripted {name}"
        for n in sizes:
            values = baseline_values(ctx, config, name, n, episodes)
            rows.append({"controller": label, **baseline_row(values, n)})
    return (
        bounds_table(rows, config.task)
        + f"\n\n{episodes} episodes per row, placements from evaluation seed {seed}."
    )


ITERATION_TIMES = ("time_collect_s", "time_update_s")
"""The metrics that time an iteration (`swarmcomm.learn.trainer`), in seconds."""


def training_seconds(client: MlflowClient, run_ids: list[str]) -> float:
    """Seconds the runs spent in their iterations: robust to runs stopped and resumed across
    sittings (their start-to-end span includes the pause) and to continued runs (their copied
    history keeps the shorter run's times). NaN without runs."""
    if not run_ids:
        return float("nan")
    histories = metric_histories(client, run_ids, ITERATION_TIMES)
    return float(histories["value"].sum())


def setup_text(ctx: Context, sweep: Sweep, runs: pd.DataFrame) -> str:
    """Each part's budget, the seeds, the cells, the commits that trained them and the
    training time of the sweep's finished runs."""
    options = ctx.options
    finished = runs[runs.status == "FINISHED"].drop_duplicates("key")
    compute = training_seconds(ctx.client, list(finished["run_id"]))
    trained_by = commits_text(finished)
    return "\n".join(
        [
            *budget_lines(sweep),
            f"- seeds per variant: {options.seeds}; finished runs: "
            f"{len(finished)} of {len(unique_cells(sweep))}",
            f"- trained by commit {trained_by}",
            f"- training time summed over runs (their iterations' collection and update): "
            f"{duration(compute)}, {duration(compute / max(len(finished), 1))} per run",
            f"- final value of a run: its mean return over the last 10 iterations; evaluations: "
            f"{options.episodes} episodes per run and swarm size, evaluation seed "
            f"{ctx.spec.eval_seed}",
            f"- written {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}",
        ]
    )


def commits_text(runs: pd.DataFrame) -> str:
    """ "`e389e3066250` (40 runs), ...": the commits that trained the finished runs, most first."""
    finished = runs.dropna(subset=["run_id"]).drop_duplicates("key")
    commits = finished["git_commit"].fillna("unknown").value_counts()
    return ", ".join(f"`{commit[:12]}` ({n} runs)" for commit, n in commits.items()) or "none"


def budget_lines(sweep: Sweep) -> list[str]:
    """One line per distinct budget of the sweep's parts: iterations, episodes, steps."""
    budgets: dict[tuple, list[str]] = {}
    for part in sweep.parts:
        config = next(cell.config for cell in sweep.cells if cell.sweep == part)
        robots = sum(n * arenas for n, arenas in config.arena_groups()) / config.n_envs
        shape = (config.iterations, config.episodes_per_iter, config.episode_steps, robots)
        budgets.setdefault(shape, []).append(part)
    lines = []
    for (iterations, episodes, steps, agents), parts in budgets.items():
        env_steps = iterations * episodes * steps
        lines.append(
            f"- {', '.join(parts)}: {iterations} iterations x {episodes} episodes of {steps} "
            f"steps = {env_steps:,} environment steps ({round(env_steps * agents):,} robot-steps) "
            "per run"
        )
    return lines
