"""Sweeps: every sweep invocation recorded in the store and its cells by state."""

import pandas as pd
import streamlit as st
from pickers import choices, client, experiment_errors, live_every, tracking_uri

from swarmcomm.analysis import cell_runs_by_key, runs_of

STATES = ("FINISHED", "RUNNING", "FAILED", "KILLED", "PENDING")


def sweep_table(uri: str) -> tuple[pd.DataFrame, bool]:
    """One row per sweep (cells, unique cells, cells by state), from one search of the store;
    and whether any cell is running."""
    by_key = cell_runs_by_key(client(uri))
    rows, running = [], False
    for label, sweep in choices(uri).items():
        runs = runs_of(sweep, by_key)
        counts = runs.drop_duplicates("key")["status"].value_counts()
        running = running or bool(counts.get("RUNNING", 0))
        rows.append(
            {
                "sweep": label,
                "cells": len(runs),
                "unique": runs["key"].nunique(),
                **{state.lower(): int(counts.get(state, 0)) for state in STATES},
            }
        )
    rows += [{"sweep": name, "error": error} for name, error in experiment_errors().items()]
    return pd.DataFrame(rows), running


def table_html(rows: pd.DataFrame) -> str:
    """The sweep table as one static HTML table, counts right-aligned and no error shown blank:
    every row in the page (none cut, no scrolling inside), drawn by the page's markdown.
    Streamlit's table and grid elements would first have a fresh browser fetch and parse their
    scripts and Arrow's decoder, about a second of the first view."""
    counts = [column for column in rows.columns if column not in ("sweep", "error")]
    cells = {"selector": "th, td", "props": "padding: 0.25rem 0.75rem; font-size: 0.875rem"}
    styled = (
        rows.style.format(precision=0, na_rep="")
        .hide(axis="index")
        .set_table_styles([cells, {"selector": "th", "props": "font-weight: 400"}])
        .set_table_styles(
            {column: [{"selector": "td", "props": "text-align: right"}] for column in counts},
            overwrite=False,
        )
    )
    return styled.to_html()


def show(uri: str) -> None:
    st.header("Sweeps")
    st.caption(
        "Every sweep invocation recorded in the store, then the experiment files not launched "
        "by name: their cells count as finished where another sweep trained them (edge-obs's "
        "in paper's)."
    )
    placeholder = st.empty()
    with placeholder, st.spinner("Reading the sweeps' cells from the store ..."):
        rows, running = sweep_table(uri)
    placeholder.empty()
    every = live_every(running, "live_sweeps")
    first = [rows]  # the fragment's first run shows the table just read; later runs re-read it

    @st.fragment(run_every=every)
    def table() -> None:
        fresh = first.pop() if first else sweep_table(uri)[0]
        st.markdown(table_html(fresh), unsafe_allow_html=True)

    table()


show(tracking_uri())
