"""Export: the sweep's curves, panels and final performance as downloads."""

import io
import tempfile
from pathlib import Path

import streamlit as st
from pickers import chosen_sweep, tracking_uri

from swarmcomm.analysis import final_performance, final_values, learning_curves
from swarmcomm.analysis.figures import return_label, save_panels


def show(uri: str) -> None:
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
            path = Path(tmp) / f"{name}.{suffix}"
            data = save_panels(curves, path, y_label=return_label(sweep)).read_bytes()
        st.download_button(
            f"learning curves ({suffix.upper()})", data, file_name=f"{name}.{suffix}", mime=mime
        )
    finals = final_performance(final_values(runs, histories))
    buffer = io.StringIO()
    finals.to_csv(buffer, index=False)
    st.download_button(
        "final performance (CSV)", buffer.getvalue(), file_name=f"{name}-final.csv", mime="text/csv"
    )


show(tracking_uri())
