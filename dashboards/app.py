"""The swarmcomm results dashboard (Streamlit). Reads MLflow only through swarmcomm.analysis.

platform dashboard [--port 8501] [--tracking-uri URI]
"""

import argparse
import io
import json
import os
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import streamlit as st

from swarmcomm.analysis import (
    HistoryCache,
    final_performance,
    final_values,
    has_runs,
    learning_curves,
    metric_histories,
    paper_claims,
    sweep_runs,
)
from swarmcomm.analysis.figures import PANEL_TITLES, curve_figure, save_panels
from swarmcomm.runs.archive import ArchiveError, archive_files, import_archive
from swarmcomm.runs.invocations import recorded_invocations
from swarmcomm.runs.paths import reference_dir
from swarmcomm.runs.registry import (
    ExperimentError,
    Sweep,
    experiments_dir,
    list_sweeps,
    load_sweep,
)
from swarmcomm.runs.sweep import SWEEP_EXPERIMENT
from swarmcomm.runs.tracking import (
    CHECKPOINT_DIR,
    LAST_CHECKPOINT,
    default_tracking_uri,
    load_checkpoint,
    open_store,
)
from swarmcomm.tasks import Metric, get_task

PAGES = ["Sweeps", "Learning curves", "Comparison", "Run", "Replay", "Export"]
RUN_METRICS = [
    "return_mean",
    "kl",
    "value_loss",
    "agent_steps_per_s",
    "line_search_steps",
    "surrogate_gain",
]
# Why a run does (not) learn: (metric, what it tells), per iteration.
DIAGNOSTICS = [
    (
        "explained_variance",
        "explained variance of the returns by the value (1 perfect, <= 0 no better than a mean)",
    ),
    ("rewarded_fraction", "fraction of the batch's arena-steps with a nonzero reward"),
    ("entropy", "policy entropy (nats per robot-step; falls as the policy commits)"),
    ("policy_std", "policy standard deviation of the wheel commands (mean over both wheels)"),
]


def tracking_uri() -> str:
    """``--tracking-uri`` after ``--``, else ``$SWARMCOMM_TRACKING_URI``, else results/."""
    parser = argparse.ArgumentParser()
    parser.add_argument("--tracking-uri", default=os.environ.get("SWARMCOMM_TRACKING_URI"))
    args, _ = parser.parse_known_args()
    return args.tracking_uri or default_tracking_uri()


@st.cache_resource
def client(uri: str):
    return open_store(uri)


NOT_RUN = " (not run yet)"


@st.cache_data(ttl=10, show_spinner=False)
def sweep_choices(uri: str, experiments: str) -> dict[str, Sweep]:
    """Label -> sweep: every invocation recorded in the store (latest first), then the
    experiment files never run, at their own settings. ``experiments`` keys the cache only."""
    recorded = recorded_invocations(client(uri), SWEEP_EXPERIMENT)
    choices = {inv.sweep.label: inv.sweep for inv in reversed(recorded)}
    ran = {sweep.name for sweep in choices.values()}
    for name in list_sweeps():
        if name in ran:
            continue
        try:
            sweep = load_sweep(name)
        except ExperimentError:
            continue  # shown with its error on the Sweeps page
        choices[f"{sweep.label}{NOT_RUN}"] = sweep
    return choices


def choices(uri: str) -> dict[str, Sweep]:
    return sweep_choices(uri, str(experiments_dir().resolve()))


LIVE_EVERY_S = 5.0  # refresh period of a page while its sweep has running cells


@st.cache_resource
def history_cache(uri: str) -> HistoryCache:
    return HistoryCache(client(uri))


def sweep_metrics(sweep: Sweep) -> list[Metric]:
    """The per-step metrics the sweep's tasks declare, each once, in the tasks' order."""
    tasks = dict.fromkeys(cell.config.task for cell in sweep.cells)
    found = {m.name: m for task in tasks for m in get_task(task).metrics}
    return list(found.values())


def metric_label(metric: Metric | None) -> str:
    if metric is None:
        return "return_mean: mean episode return"
    arrow = "↑" if metric.higher_is_better else "↓"
    return f"{metric.name}: {metric.description} ({arrow})"


def load(uri: str, sweep: Sweep) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The sweep's runs and their curve metrics; finished runs' histories are read only once."""
    runs = sweep_runs(client(uri), sweep)
    return runs, history_cache(uri).histories(runs)


def live_every(runs: pd.DataFrame, key: str) -> float | None:
    """While cells run, a toggle (on by default) refreshes the page every few seconds."""
    if not (runs["status"] == "RUNNING").any():
        return None
    live = st.toggle(f"live: refresh every {LIVE_EVERY_S:.0f} s while cells run", True, key=key)
    return LIVE_EVERY_S if live else None


def wanted_label(options: dict[str, Sweep]) -> str | None:
    """The option a link asks for: ``?sweep=paper&budget=quick&seeds=8`` (budget and seeds
    optional); without one, the latest ``paper`` sweep run, else the latest sweep run."""
    params = st.query_params
    if "sweep" not in params:
        recorded = [label for label in options if not label.endswith(NOT_RUN)]
        papers = [label for label in recorded if options[label].name == "paper"]
        return next(iter(papers + recorded), None)
    name = params["sweep"]
    matches = [
        label
        for label, sweep in options.items()
        if sweep.name == name
        and params.get("budget") in (None, sweep.budget)
        and params.get("seeds") in (None, str(sweep.seeds))
    ]
    return matches[0] if matches else None


def pick_sweep(uri: str, key: str) -> Sweep | None:
    options = choices(uri)
    if not options:
        st.info("No sweep recorded in the store and no experiment files in experiments/.")
        return None
    labels = list(options)
    wanted = wanted_label(options)
    index = labels.index(wanted) if wanted else 0
    return options[st.selectbox("Sweep", labels, index=index, key=key)]


def chosen_sweep(uri: str, key: str) -> tuple[Sweep, pd.DataFrame, pd.DataFrame] | None:
    """The sweep picked on this page with its runs and histories, or None (and a message)."""
    sweep = pick_sweep(uri, key)
    if sweep is None:
        return None
    runs, histories = load(uri, sweep)
    if runs["run_id"].isna().all():
        no_runs_message(sweep.name)
        return None
    return sweep, runs, histories


def no_runs_message(sweep_name: str) -> None:
    st.info(
        f"No runs recorded for sweep **{sweep_name}** yet. Start it with "
        f"`platform sweep {sweep_name}` (or try `platform sweep smoke`)."
    )


def page_sweeps(uri: str) -> None:
    st.header("Sweeps")
    st.caption("Every sweep invocation recorded in the store, then the experiment files not run.")
    options = choices(uri)
    tables = {label: sweep_runs(client(uri), sweep) for label, sweep in options.items()}
    every = live_every(pd.concat(tables.values()), "live_sweeps") if tables else None

    @st.fragment(run_every=every)
    def table() -> None:
        rows = []
        for label, sweep in options.items():
            runs = sweep_runs(client(uri), sweep)
            counts = runs.drop_duplicates("key")["status"].value_counts()
            rows.append(
                {
                    "sweep": label,
                    "cells": len(runs),
                    "unique": runs["key"].nunique(),
                    **{
                        s.lower(): int(counts.get(s, 0))
                        for s in ("FINISHED", "RUNNING", "FAILED", "KILLED", "PENDING")
                    },
                }
            )
        for name in list_sweeps():
            try:
                load_sweep(name)
            except ExperimentError as error:
                rows.append({"sweep": name, "error": str(error)})
        st.dataframe(pd.DataFrame(rows), hide_index=True, width="stretch")

    table()


def page_curves(uri: str) -> None:
    st.header("Learning curves")
    chosen = chosen_sweep(uri, "curves_sweep")
    if chosen is None:
        return
    sweep, runs, _ = chosen
    c1, c2, c3 = st.columns(3)
    x = c1.radio("x axis", ["iteration", "env_steps"], horizontal=True)
    declared = {m.name: m for m in sweep_metrics(sweep)}
    metric = c2.selectbox(
        "metric",
        ["return_mean", *declared],
        format_func=lambda name: metric_label(declared.get(name)),
    )
    smoothing = c3.slider("smoothing (iterations)", 1, 25, 1)
    every = live_every(runs, "live_curves")

    @st.fragment(run_every=every)
    def charts() -> None:
        fresh, histories = load(uri, sweep)  # finished runs come from the cache
        curves = learning_curves(fresh, histories, metric, x, smoothing)
        if curves.empty:
            st.info(f"No `{metric}` recorded for these runs.")
            return
        parts = list(dict.fromkeys(curves["part"]))
        columns = st.columns(len(parts))
        for column, part in zip(columns, parts, strict=True):
            figure = curve_figure(
                curves[curves.part == part],
                x,
                PANEL_TITLES.get(part, part),
                metric.replace("_", " "),
            )
            column.plotly_chart(figure, width="stretch", key=f"curve-{part}")
        latest = int(histories["step"].max()) if len(histories) else 0
        st.caption(f"latest iteration recorded: {latest}")

    charts()


def page_comparison(uri: str) -> None:
    st.header("Comparison")
    chosen = chosen_sweep(uri, "comparison_sweep")
    if chosen is None:
        return
    sweep, runs, histories = chosen
    last = st.slider("final performance: mean of the last iterations", 1, 50, 10)
    finals = final_values(runs, histories, last=last)
    st.subheader("Final performance (average return)")
    st.dataframe(final_performance(finals).round(2), hide_index=True, width="stretch")
    metrics = sweep_metrics(sweep)
    if metrics:
        st.subheader("Final task metrics (mean over seeds)")
        table = final_metric_table(runs, histories, metrics, last)
        st.dataframe(table, hide_index=True, width="stretch")
        st.caption(" · ".join(metric_label(m) for m in metrics))
    st.subheader("The paper's claims")
    claims = paper_claims(lambda metric: final_values(runs, histories, metric, last))
    if not claims:
        st.info("This sweep has none of the paper's panels (edge-history, edge-obs, link-obs).")
        return
    for claim in claims:
        mark = {"supported": "✅", "not supported": "❌"}.get(claim.verdict, "❔")
        st.markdown(
            f"{mark} **{claim.panel}: {claim.statement}** — {claim.verdict}  \n"
            f"<small>{claim.evidence}</small>",
            unsafe_allow_html=True,
        )


def final_metric_table(
    runs: pd.DataFrame, histories: pd.DataFrame, metrics: list[Metric], last: int
) -> pd.DataFrame:
    """Per part and variant, the mean over seeds of each metric's final value."""
    keys = ["part", "variant"]
    frames = [
        final_values(runs, histories, m.name, last).groupby(keys, sort=False)["value"].mean()
        for m in metrics
    ]
    table = pd.concat(frames, axis=1, keys=[m.name for m in metrics])
    return table.reset_index().round(3)


def run_task_metrics(task: str | None) -> tuple[Metric, ...]:
    """The metrics a run's task declares (none when the task is not installed here)."""
    try:
        return get_task(task).metrics if task else ()
    except ValueError:
        return ()


def _finished_runs(uri: str, key: str) -> pd.DataFrame | None:
    chosen = chosen_sweep(uri, key)
    if chosen is None:
        return None
    return chosen[1].dropna(subset=["run_id"]).drop_duplicates("run_id")


def _run_label(row) -> str:
    return f"{row.part}/{row.variant} seed {row.seed} ({row.status.lower()}) {row.run_id[:8]}"


def page_run(uri: str) -> None:
    st.header("Run")
    runs = _finished_runs(uri, "run_sweep")
    if runs is None:
        return
    labels = {_run_label(r): r.run_id for r in runs.itertuples()}
    run_id = labels[st.selectbox("Run", list(labels))]
    run = client(uri).get_run(run_id)
    left, right = st.columns([1, 2])
    left.subheader("Config")
    if "device" in run.data.tags:  # where it trained (its latest start or resume)
        rollout = run.data.tags.get("rollout_device", "?")
        left.caption(f"trained on {run.data.tags['device']}, acting on {rollout}")
    if source := run.data.tags.get("imported_from"):
        original = run.data.tags.get("source_run_id", "?")
        left.caption(f"imported from the archive {source} (run {original} where it trained)")
    left.dataframe(
        pd.DataFrame(sorted(run.data.params.items()), columns=["param", "value"]),
        hide_index=True,
        height=420,
    )
    diagnostics = [metric for metric, _ in DIAGNOSTICS]
    task_metrics = [m.name for m in run_task_metrics(run.data.params.get("task"))]
    history = metric_histories(client(uri), [run_id], (*RUN_METRICS, *task_metrics, *diagnostics))
    right.subheader("Metrics")
    if history.empty:
        right.info("No metrics yet.")
    else:
        wide = history.pivot_table(index="step", columns="metric", values="value")
        for metric in [m for m in (*RUN_METRICS, *task_metrics) if m in wide]:
            right.caption(metric)
            right.line_chart(wide[metric], height=160)
        st.subheader("Diagnostics")
        columns = st.columns(2)
        shown = [(m, text) for m, text in DIAGNOSTICS if m in wide]
        for index, (metric, text) in enumerate(shown):
            column = columns[index % 2]
            column.caption(f"**{metric}**: {text}")
            column.line_chart(wide[metric], height=160)
    evaluation = _artifact_json(uri, run_id, "evaluation.json")
    st.subheader("Evaluation across swarm sizes")
    if evaluation:
        st.dataframe(pd.DataFrame(evaluation["rows"]), hide_index=True)
    else:
        st.info(f"Not evaluated yet: `platform evaluate {run_id} --agents 5,10,20,40`.")


def _artifact_json(uri: str, run_id: str, name: str) -> dict | None:
    with tempfile.TemporaryDirectory() as tmp:
        try:
            path = client(uri).download_artifacts(run_id, name, tmp)
        except Exception:  # noqa: BLE001 - a missing artifact is an ordinary state here
            return None
        return json.loads(Path(path).read_text())


def checkpoints(uri: str, run_id: str) -> list[str]:
    """The run's checkpoint files, newest first (``last.pt`` on top)."""
    try:
        files = client(uri).list_artifacts(run_id, CHECKPOINT_DIR)
    except Exception:  # noqa: BLE001 - no artifacts yet
        return []
    names = sorted((Path(f.path).name for f in files), reverse=True)
    return sorted(names, key=lambda n: n != LAST_CHECKPOINT)


@st.cache_data(show_spinner="Playing an episode ...")
def replay(
    uri: str, run_id: str, checkpoint: str, seed: int, every: int
) -> tuple[bytes, list[float]]:
    """One episode of a checkpoint's policy (mean actions): GIF bytes and reward per step."""
    import torch  # here, not at the top: the other pages never need it

    from swarmcomm.env import SwarmEnv
    from swarmcomm.learn import load_policy
    from swarmcomm.render import write_gif

    config, policy = load_policy(load_checkpoint(client(uri), run_id, checkpoint))
    env = SwarmEnv(config.env_config(n_envs=1, seed=seed))
    obs = env.reset()
    frames, rewards = [env.render(size=360)], []
    for step in range(config.episode_steps):
        with torch.no_grad():
            action = policy.mean_action(torch.from_numpy(obs)).numpy()
        obs, reward, _, _ = env.step(action)
        rewards.append(float(reward[0]))
        if (step + 1) % every == 0 and step + 1 < config.episode_steps:
            frames.append(env.render(size=360))
    with tempfile.TemporaryDirectory() as tmp:
        path = write_gif(frames, Path(tmp) / "episode.gif", fps=10)
        return path.read_bytes(), rewards


def page_replay(uri: str) -> None:
    st.header("Replay")
    runs = _finished_runs(uri, "replay_sweep")
    if runs is None:
        return
    labels = {_run_label(r): r.run_id for r in runs.itertuples()}
    run_id = labels[st.selectbox("Run", list(labels), key="replay_run")]
    names = checkpoints(uri, run_id)
    if not names:
        st.info("This run has no checkpoint yet.")
        return
    c1, c2, c3 = st.columns(3)
    checkpoint = c1.selectbox("checkpoint", names)
    seed = c2.number_input("episode seed", 0, 10_000, 0)
    every = c3.slider("render every k-th step", 1, 20, 5)
    try:
        gif, rewards = replay(uri, run_id, checkpoint, int(seed), every)
    except ValueError as error:
        st.info(f"Nothing to replay: {error}")
        return
    left, right = st.columns(2)
    left.image(gif, caption="the trained policy (mean actions)")
    right.caption(f"reward per step (return {np.sum(rewards):.1f})")
    right.line_chart(pd.Series(rewards, name="reward"), height=300)


def page_export(uri: str) -> None:
    st.header("Export")
    chosen = chosen_sweep(uri, "export_sweep")
    if chosen is None:
        return
    sweep, runs, histories = chosen
    name = sweep.name
    curves = learning_curves(runs, histories)
    st.download_button(
        "aggregated curves (CSV)",
        curves.to_csv(index=False),
        file_name=f"{name}-curves.csv",
        mime="text/csv",
    )
    for suffix, mime in (("png", "image/png"), ("svg", "image/svg+xml")):
        with tempfile.TemporaryDirectory() as tmp:
            data = save_panels(curves, Path(tmp) / f"{name}.{suffix}").read_bytes()
        st.download_button(
            f"learning curves ({suffix.upper()})", data, file_name=f"{name}.{suffix}", mime=mime
        )
    finals = final_performance(final_values(runs, histories))
    buffer = io.StringIO()
    finals.to_csv(buffer, index=False)
    st.download_button(
        "final performance (CSV)", buffer.getvalue(), file_name=f"{name}-final.csv", mime="text/csv"
    )


def offer_reference(uri: str) -> None:
    """On an empty store, say how to load the committed reference results, with a button."""
    if has_runs(client(uri)):
        return
    reference = reference_dir()
    try:
        runs = archive_files(reference).runs
    except ArchiveError:
        return  # no reference archive next to this checkout
    st.info(
        f"This store holds no runs yet. The {len(runs)} runs behind REPRODUCTION.md are "
        f"archived in `{reference}`: load them with `platform import {reference}`, or here."
    )
    if st.button("Import the reference results", key="import_reference"):
        with st.spinner(f"importing {len(runs)} runs ..."):
            try:
                report = import_archive(client(uri), reference)
            except ArchiveError as error:
                st.error(str(error))
                return
        st.cache_data.clear()
        st.success(f"imported {len(report.runs)} runs")
        st.rerun()


def main() -> None:
    st.set_page_config(page_title="swarmcomm", layout="wide")
    st.sidebar.title("swarmcomm")
    wanted = st.query_params.get("page", PAGES[0])
    page = st.sidebar.radio(
        "Page", PAGES, index=PAGES.index(wanted) if wanted in PAGES else 0, key="page"
    )
    uri = tracking_uri()
    st.sidebar.caption(f"store: {client(uri).tracking_uri}")
    offer_reference(uri)
    {
        "Sweeps": page_sweeps,
        "Learning curves": page_curves,
        "Comparison": page_comparison,
        "Run": page_run,
        "Replay": page_replay,
        "Export": page_export,
    }[page](uri)


main()
