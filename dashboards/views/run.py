"""Run: one run's config, metrics, learning diagnostics and its evaluation across swarm sizes."""

import pandas as pd
import streamlit as st
from pickers import client, pick_run, tracking_uri

from swarmcomm.analysis import artifact_json, metric_histories, run_details
from swarmcomm.tasks import Metric, get_task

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


def run_task_metrics(task: str | None) -> tuple[Metric, ...]:
    """The metrics a run's task declares (none when the task is not installed here)."""
    try:
        return get_task(task).metrics if task else ()
    except ValueError:
        return ()


def show(uri: str) -> None:
    st.header("Run")
    run_id = pick_run(uri, "run")
    if run_id is None:
        return
    run = run_details(client(uri), run_id)
    left, right = st.columns([1, 2])
    left.subheader("Config")
    if "device" in run.tags:  # where it trained (its latest start or resume)
        left.caption(
            f"trained on {run.tags['device']}, acting on {run.tags.get('rollout_device', '?')}"
        )
    if source := run.tags.get("imported_from"):
        original = run.tags.get("source_run_id", "?")
        left.caption(f"imported from the archive {source} (run {original} where it trained)")
    left.dataframe(
        pd.DataFrame(sorted(run.params.items()), columns=["param", "value"]),
        hide_index=True,
        height=420,
    )
    show_metrics(uri, run_id, run.params.get("task"), right)
    evaluation = artifact_json(client(uri), run_id, "evaluation.json")
    st.subheader("Evaluation across swarm sizes")
    if evaluation:
        st.dataframe(pd.DataFrame(evaluation["rows"]), hide_index=True)
    else:
        st.info(f"Not evaluated yet: `platform evaluate {run_id} --agents 5,10,20,40`.")


def show_metrics(uri: str, run_id: str, task: str | None, column) -> None:
    """The run's curves in ``column``, then its diagnostics below, two a row."""
    diagnostics = [metric for metric, _ in DIAGNOSTICS]
    task_metrics = [m.name for m in run_task_metrics(task)]
    history = metric_histories(client(uri), [run_id], (*RUN_METRICS, *task_metrics, *diagnostics))
    column.subheader("Metrics")
    if history.empty:
        column.info("No metrics yet.")
        return
    wide = history.pivot_table(index="step", columns="metric", values="value")
    for metric in [m for m in (*RUN_METRICS, *task_metrics) if m in wide]:
        column.caption(metric)
        column.line_chart(wide[metric], height=180, x_label="iteration", y_label=metric)
    st.subheader("Diagnostics")
    columns = st.columns(2)
    shown = [(m, text) for m, text in DIAGNOSTICS if m in wide]
    for index, (metric, text) in enumerate(shown):
        columns[index % 2].caption(f"**{metric}**: {text}")
        columns[index % 2].line_chart(wide[metric], height=180, x_label="iteration", y_label=metric)


show(tracking_uri())
