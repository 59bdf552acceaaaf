"""Sweeps: every sweep invocation recorded in the store and its cells by state."""

import pandas as pd
import streamlit as st
from pickers import choices, client, live_every, tracking_uri

from swarmcomm.analysis import sweep_runs
from swarmcomm.runs.registry import ExperimentError, list_sweeps, load_sweep


def show(uri: str) -> None:
    st.header("Sweeps")
    st.caption(
        "Every sweep invocation recorded in the store, then the experiment files not launched "
        "by name: their cells count as finished where another sweep trained them (edge-obs's "
        "in paper's)."
    )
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


show(tracking_uri())
