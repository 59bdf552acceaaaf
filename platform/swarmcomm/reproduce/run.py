"""``platform reproduce`` as one function: the steps of `pipeline`, then the report's blocks."""

from collections.abc import Callable
from pathlib import Path

import pandas as pd

from swarmcomm.analysis import metric_histories, sweep_runs
from swarmcomm.analysis.report import block_content, replace_blocks
from swarmcomm.reproduce.blocks import grid_blocks, supplement_blocks
from swarmcomm.reproduce.pipeline import (
    Context,
    Options,
    evaluate_sizes,
    export_figures,
    finished_only,
    keeps_record,
    train_grids,
)
from swarmcomm.reproduce.spec import PAPER, ReportSpec
from swarmcomm.runs.registry import load_sweep
from swarmcomm.runs.tracking import open_store


def reproduce(
    options: Options,
    show_sweep: Callable | None = None,
    log: Callable[[str], None] = print,
    spec: ReportSpec = PAPER,
) -> Path:
    """Run every step; returns the report's path.

    Nothing recorded is lost: a sweep whose part of the report shows more finished runs than
    the store holds (a fresh clone's empty store, say) keeps its blocks and figures as they are,
    unless ``options.force``.
    """
    placement = (options.device, options.rollout_device)
    sweep = load_sweep(spec.sweep, options.seeds, options.budget, *placement)
    supplements = [load_sweep(name, None, None, *placement) for name in options.supplements]
    ctx = Context(open_store(options.tracking_uri), options, spec, log)
    if options.train:
        train_grids([sweep, *supplements], options, show_sweep, log)
    text = options.report.read_text() if options.report.exists() else spec.template
    appendices = {
        path: path.read_text()
        for path in (options.report.parent / name for name in spec.appendices)
        if path.exists()
    }
    every_text = "\n".join([text, *appendices.values()])  # where each block lives, to keep it
    runs = finished_only(sweep_runs(ctx.client, sweep, options.experiment))
    write_grid = keeps_record(ctx, every_text, "setup", runs, sweep.name)
    # A supplement may be cut short: report its finished runs only, never partial curves.
    extra = []
    for supplement in supplements:
        supplement_runs = finished_only(sweep_runs(ctx.client, supplement, options.experiment))
        name = f"{'ablation' if supplement.baseline else 'final'}-{supplement.name}"
        if keeps_record(ctx, every_text, name, supplement_runs, supplement.name):
            extra.append((supplement, supplement_runs))
    if write_grid:
        finished = runs[runs.status == "FINISHED"]
        log(f"[2/4] swarm sizes {options.sizes}: {len(spec.size_cells)} variants x their seeds")
        sizes = evaluate_sizes(ctx, sweep, finished)
    all_runs = pd.concat([runs, *(r for _, r in extra)], ignore_index=True)
    ctx.histories = metric_histories(ctx.client, list(all_runs["run_id"].dropna()))
    # The report links its figures as results/figures/..., wherever the store is.
    figures = options.figures or options.report.parent / "results" / "figures"
    log(f"[3/4] figures -> {figures}")
    grid_runs = runs if write_grid else runs.iloc[:0]
    for path in export_figures(ctx, grid_runs, figures, [r for _, r in extra]):
        log(f"  {path}")
    log(f"[4/4] report -> {options.report}")
    blocks = grid_blocks(ctx, sweep, runs, *sizes) if write_grid else {}
    blocks.update(supplement_blocks(ctx, extra))
    for path, appendix in appendices.items():  # a block an appendix holds is written there
        held = {name: body for name, body in blocks.items() if block_content(appendix, name)}
        if held:
            path.write_text(replace_blocks(appendix, held))
        blocks = {name: body for name, body in blocks.items() if name not in held}
    options.report.write_text(replace_blocks(text, blocks))
    return options.report
