"""Learning curves: one curve per variant, mean +/- 1 std over seeds; the paper's panels."""

import streamlit as st
from pickers import chosen_sweep, live_every, load, metric_label, sweep_metrics, tracking_uri

from swarmcomm.analysis import learning_curves, size_return_metrics
from swarmcomm.analysis.figures import PANEL_TITLES, curve_figure, return_label


def show(uri: str) -> None:
    st.header("Learning curves")
    chosen = chosen_sweep(uri, "curves_sweep")
    if chosen is None:
        return
    sweep, runs, _ = chosen
    c1, c2, c3 = st.columns(3)
    x = c1.radio("x axis", ["iteration", "env_steps"], horizontal=True)
    declared = {m.name: m for m in sweep_metrics(sweep)}
    per_size = size_return_metrics(sweep)  # cells trained on several swarm sizes at once
    labels = {"return_mean": None, **dict(zip(per_size, per_size, strict=True)), **declared}
    metric = c2.selectbox("metric", list(labels), format_func=lambda n: metric_label(labels[n]))
    smoothing = c3.slider("smoothing (iterations)", 1, 25, 1)
    if metric == "return_mean" or metric in per_size:
        y_label = return_label(sweep)
    else:  # a task metric: its description holds its unit
        y_label = f"{declared[metric].description}, mean per step"
    every = live_every(bool((runs["status"] == "RUNNING").any()), "live_curves")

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
                y_label,
            )
            column.plotly_chart(figure, width="stretch", key=f"curve-{part}")
        latest = int(histories["step"].max()) if len(histories) else 0
        st.caption(f"latest iteration recorded: {latest}")

    charts()


show(tracking_uri())
