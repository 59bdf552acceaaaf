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
        # A static table: every row in the page (none cut, no scrolling inside), and drawn
        # without the interactive grid's script, which a fresh browser loads for a second.
        st.table(fresh.style.format(precision=0, na_rep=""), hide_index=True)

    table()


show(tracking_uri())
