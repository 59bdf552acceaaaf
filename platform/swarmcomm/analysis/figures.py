"""Learning-curve figures: plotly for the dashboard, matplotlib for exported PNG/SVG files."""

import hashlib
from pathlib import Path

import pandas as pd
import plotly.graph_objects as go

# A qualitative palette of 12 distinct colours (matplotlib's tab10, then black and gold).
PALETTE = [
    "#1f77b4",  # blue
    "#d62728",  # red
    "#2ca02c",  # green
    "#9467bd",  # purple
    "#ff7f0e",  # orange
    "#8c564b",  # brown
    "#e377c2",  # pink
    "#7f7f7f",  # grey
    "#bcbd22",  # olive
    "#17becf",  # cyan
    "#000000",  # black
    "#e7ba52",  # gold
]
# The paper's variants keep one colour in every panel, page and exported figure (history 2 of
# the edge task is the 2d cell of the observation panel, so h2 and 2d share theirs); every
# other variant of a figure takes a palette colour that no variant of that figure holds.
VARIANT_COLORS = {
    "2d": "#1f77b4",
    "h2": "#1f77b4",
    "1d": "#d62728",
    "d": "#2ca02c",
    "b": "#9467bd",
    "2dsp": "#ff7f0e",
    "h4": "#e377c2",
    "h8": "#8c564b",
    "sensor": "#7f7f7f",
}


def figure_colors(variants: list[str]) -> dict[str, str]:
    """A colour per variant of one figure, distinct for up to 12 variants: the paper's
    variants their fixed ones, the others the unused palette colours in the order given."""
    colors = {v: VARIANT_COLORS[v] for v in variants if v in VARIANT_COLORS}
    free = [c for c in PALETTE if c not in set(colors.values())] or PALETTE
    others = [v for v in dict.fromkeys(variants) if v not in colors]
    colors.update({v: free[i % len(free)] for i, v in enumerate(others)})
    return colors


def variant_color(variant: str) -> str:
    """The variant's colour alone: fixed for the paper's variants, else a stable pick by its
    name (a figure of several variants uses `figure_colors`)."""
    if variant in VARIANT_COLORS:
        return VARIANT_COLORS[variant]
    digest = hashlib.sha256(variant.encode()).digest()
    return PALETTE[int.from_bytes(digest[:4], "big") % len(PALETTE)]


X_LABELS = {"iteration": "iteration", "env_steps": "environment steps (millions)"}
X_SCALES = {"env_steps": 1e-6}  # plotted in millions
BAND_ALPHA = 0.25


PANEL_TITLES = {
    "edge-history": "edge task: history length (2d)",
    "edge-obs": "edge task: observation models (history 2)",
    "link-obs": "link task: observation models (history 2, radius 0.24 m)",
    "link-obs-r020": "link task: observation models (history 2, radius 0.2 m)",
    "edge-obs-long": "edge task: observation models, 400 iterations (history 2)",
    "link-faithful-long": "link/2dsp at 0.2 m to 10 M env steps (history 2)",
    "link-ablations": "link/2dsp ablations, 1.2 M env steps each",
}


RETURN_LABEL = "return per episode"
TITLE_CHARS = 40  # a longer title without a parenthesis is broken at a space before this
# Fixed margins (px) that hold the title's two lines above and five legend rows below,
# so that panels side by side have plot areas of one size whatever their titles and legends.
MARGINS = {"l": 60, "r": 40, "t": 70, "b": 200, "autoexpand": False}


def return_label(sweep) -> str:
    """The y axis of a return curve: ``return per episode (500 steps)`` where the sweep's cells
    (a `swarmcomm.runs.registry.Sweep`) share one episode length."""
    steps = {cell.config.episode_steps for cell in sweep.cells}
    return f"{RETURN_LABEL} ({steps.pop()} steps)" if len(steps) == 1 else RETURN_LABEL


def wrapped_title(title: str) -> str:
    """A title on two lines, as plotly draws them (it does not wrap): broken before its last
    parenthesis, else at the last space before `TITLE_CHARS`, else with an empty second line.
    Plotly places a title by its number of lines, so panels side by side align only when their
    titles have as many lines; two hold every panel's name and setting."""
    at = title.rfind(" (")
    if at <= 0 and len(title) > TITLE_CHARS:
        at = title.rfind(" ", 0, TITLE_CHARS)
    if at <= 0:
        return f"{title}<br> "
    return f"{title[:at]}<br>{title[at + 1 :]}"


def curve_figure(
    curves: pd.DataFrame, x: str = "iteration", title: str = "", y_label: str = RETURN_LABEL
) -> go.Figure:
    """One line per variant with a filled mean +/- 1 std band; seeds counted in the legend.

    The title sits above the plot, left-aligned, the toolbar upright at the right edge (it
    never covers the title), the legend in rows below; the margins are fixed (`MARGINS`), so
    panels side by side line up."""
    figure = go.Figure()
    colors = figure_colors(list(dict.fromkeys(curves["variant"])))
    for variant, group in curves.groupby("variant", sort=False):
        color = colors[variant]
        group = group.sort_values(x)
        group = group.assign(**{x: group[x] * X_SCALES.get(x, 1.0)})
        seeds = int(group["seeds"].max())
        upper, lower = group["mean"] + group["std"], group["mean"] - group["std"]
        figure.add_trace(
            go.Scatter(
                x=pd.concat([group[x], group[x][::-1]]),
                y=pd.concat([upper, lower[::-1]]),
                fill="toself",
                fillcolor=_rgba(color, BAND_ALPHA),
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
        # left-aligned, and the toolbar set upright at the right edge: it never covers a title
        title={"text": wrapped_title(title), "x": 0.01, "xanchor": "left", "y": 0.97},
        modebar={"orientation": "v"},
        xaxis_title=X_LABELS.get(x, x.replace("_", " ")),
        yaxis_title=y_label,
        margin=MARGINS,
        height=540,
        legend={"orientation": "h", "x": 0, "y": -0.22, "yanchor": "top"},
    )
    return figure


def _rgba(hex_color: str, alpha: float) -> str:
    r, g, b = (int(hex_color[i : i + 2], 16) for i in (1, 3, 5))
    return f"rgba({r},{g},{b},{alpha})"


def save_panels(
    curves: pd.DataFrame, path: Path, x: str = "iteration", y_label: str = RETURN_LABEL
) -> Path:
    """The sweep's panels side by side (mean +/- 1 std) as PNG or SVG, by the file suffix."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    parts = list(dict.fromkeys(curves["part"]))
    fig, axes = plt.subplots(1, len(parts), figsize=(5 * len(parts), 3.8), squeeze=False)
    colors = figure_colors(list(dict.fromkeys(curves["variant"])))
    for ax, part in zip(axes[0], parts, strict=True):
        panel = curves[curves.part == part]
        for variant, group in panel.groupby("variant", sort=False):
            group = group.sort_values(x)
            color = colors[variant]
            xs = group[x] * X_SCALES.get(x, 1.0)
            ax.plot(
                xs,
                group["mean"],
                color=color,
                label=f"{variant} (n={int(group['seeds'].max())})",
            )
            ax.fill_between(
                xs,
                group["mean"] - group["std"],
                group["mean"] + group["std"],
                color=color,
                alpha=BAND_ALPHA,
                linewidth=0,
            )
            for edge in (group["mean"] - group["std"], group["mean"] + group["std"]):
                ax.plot(xs, edge, color=color, alpha=0.5, linewidth=0.5)
        ax.set_title(PANEL_TITLES.get(part, part), fontsize=10)
        ax.set_xlabel(X_LABELS.get(x, x.replace("_", " ")))
        ax.set_ylabel(y_label)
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
