"""Learning-curve figures: plotly for the dashboard, matplotlib for exported PNG/SVG files."""

import hashlib
from pathlib import Path

import pandas as pd
import plotly.graph_objects as go

PALETTE = [
    "#1f77b4",
    "#d62728",
    "#2ca02c",
    "#9467bd",
    "#ff7f0e",
    "#8c564b",
    "#17becf",
    "#e377c2",
    "#7f7f7f",
    "#bcbd22",
]
# One colour per variant in every panel, page and exported figure. History 2 of the edge task
# is the 2d cell of the observation panel, so h2 and 2d share theirs.
VARIANT_COLORS = {
    "2d": "#1f77b4",
    "h2": "#1f77b4",
    "1d": "#d62728",
    "d": "#2ca02c",
    "b": "#9467bd",
    "2dsp": "#ff7f0e",
    "h8": "#8c564b",
    "h4": "#17becf",
    "2dsp-count": "#e377c2",
    "sensor": "#7f7f7f",
    "2dsp-nopath": "#bcbd22",
}


def variant_color(variant: str) -> str:
    """The variant's colour: fixed for the paper's variants, else a stable pick by its name."""
    if variant in VARIANT_COLORS:
        return VARIANT_COLORS[variant]
    digest = hashlib.sha256(variant.encode()).digest()
    return PALETTE[int.from_bytes(digest[:4], "big") % len(PALETTE)]


PANEL_TITLES = {
    "edge-history": "edge task: history length (2d)",
    "edge-obs": "edge task: observation models (history 2)",
    "link-obs": "link task: observation models (history 2, radius 0.24 m)",
    "edge-obs-long": "edge task: observation models, 400 iterations (history 2)",
    "link-faithful-long": "link/2dsp at 0.2 m to 10 M env steps (history 2)",
    "link-ablations": "link/2dsp ablations, 1.2 M env steps each",
}


def curve_figure(
    curves: pd.DataFrame, x: str = "iteration", title: str = "", y_label: str = "average return"
) -> go.Figure:
    """One line per variant with a filled mean +/- 1 std band; seeds counted in the legend."""
    figure = go.Figure()
    for variant, group in curves.groupby("variant", sort=False):
        color = variant_color(variant)
        group = group.sort_values(x)
        seeds = int(group["seeds"].max())
        upper, lower = group["mean"] + group["std"], group["mean"] - group["std"]
        figure.add_trace(
            go.Scatter(
                x=pd.concat([group[x], group[x][::-1]]),
                y=pd.concat([upper, lower[::-1]]),
                fill="toself",
                fillcolor=_rgba(color, 0.2),
                line={"width": 0},
                hoverinfo="skip",
                showlegend=False,
                name=f"{variant} band",
            )
        )
        figure.add_trace(
            go.Scatter(
                x=group[x],
                y=group["mean"],
                mode="lines",
                line={"color": color, "width": 2},
                name=f"{variant} (n={seeds})",
            )
        )
    figure.update_layout(
        title=title,
        xaxis_title=x.replace("_", " "),
        yaxis_title=y_label,
        margin={"l": 40, "r": 10, "t": 40, "b": 40},
        height=380,
        legend={"orientation": "h", "y": -0.25},
    )
    return figure


def _rgba(hex_color: str, alpha: float) -> str:
    r, g, b = (int(hex_color[i : i + 2], 16) for i in (1, 3, 5))
    return f"rgba({r},{g},{b},{alpha})"


def save_panels(curves: pd.DataFrame, path: Path, x: str = "iteration") -> Path:
    """The sweep's panels side by side (mean +/- 1 std) as PNG or SVG, by the file suffix."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    parts = list(dict.fromkeys(curves["part"]))
    fig, axes = plt.subplots(1, len(parts), figsize=(5 * len(parts), 3.8), squeeze=False)
    for ax, part in zip(axes[0], parts, strict=True):
        panel = curves[curves.part == part]
        for variant, group in panel.groupby("variant", sort=False):
            group = group.sort_values(x)
            color = variant_color(variant)
            ax.plot(
                group[x],
                group["mean"],
                color=color,
                label=f"{variant} (n={int(group['seeds'].max())})",
            )
            ax.fill_between(
                group[x],
                group["mean"] - group["std"],
                group["mean"] + group["std"],
                color=color,
                alpha=0.2,
                linewidth=0,
            )
        ax.set_title(PANEL_TITLES.get(part, part), fontsize=10)
        ax.set_xlabel(x.replace("_", " "))
        ax.set_ylabel("average return")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    # Fixed ids and no date in SVGs, so a committed figure only changes when its data does.
    with matplotlib.rc_context({"svg.hashsalt": "swarmcomm"}):
        metadata = {"Date": None} if path.suffix == ".svg" else None
        fig.savefig(path, dpi=120, metadata=metadata)
    plt.close(fig)
    return path
