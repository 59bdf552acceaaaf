"""Comparison: final performance with its statistics, task metrics and the paper's claims."""

import pandas as pd
import streamlit as st
from pickers import chosen_sweep, metric_label, sweep_metrics, tracking_uri

from swarmcomm.analysis import final_performance, final_values, paper_claims
from swarmcomm.tasks import Metric

EVIDENCE = (
    "How to read the evidence: `A vs B: diff D [low, high], bound X, p P` is the mean over "
    "seeds of A's final return minus B's, its Welch 95 % interval, what the difference must "
    'exceed for the claim (for "as good as": minus 10 % of B\'s mean; none shown: 0) and the '
    "one-sided p-value. A claim is supported when its Holm-corrected p is below 0.05, not "
    "supported when the data show the opposite, inconclusive otherwise."
)


def show(uri: str) -> None:
    st.header("Comparison")
    chosen = chosen_sweep(uri, "comparison_sweep")
    if chosen is None:
        return
    sweep, runs, histories = chosen
    last = st.slider("final performance: mean of the last iterations", 1, 50, 10)
    finals = final_values(runs, histories, last=last)
    st.subheader("Final performance (average return)")
    table = final_performance(finals).round(2)
    height = 38 + 35 * len(table) + 2  # every row shown, none cut
    st.dataframe(table, hide_index=True, width="stretch", height=height)
    metrics = sweep_metrics(sweep)
    if metrics:
        st.subheader("Final task metrics (mean over seeds)")
        table = final_metric_table(runs, histories, metrics, last)
        st.dataframe(table, hide_index=True, width="stretch")
        st.caption(" · ".join(metric_label(m) for m in metrics))
    st.subheader("The paper's claims")
    st.caption(EVIDENCE)
    claims = paper_claims(lambda metric: final_values(runs, histories, metric, last))
    if not claims:
        st.info("This sweep has none of the paper's panels (edge-history, edge-obs, link-obs).")
        return
    for claim in claims:
        mark = {"supported": "✅", "not supported": "❌"}.get(claim.verdict, "❔")
        st.markdown(
            f"{mark} **{claim.panel}: {claim.statement}** — {claim.verdict}  \n"
            f"<small>{f'{claim.test}: ' if claim.test else ''}{claim.evidence}</small>",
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


show(tracking_uri())
