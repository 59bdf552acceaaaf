import pandas as pd

from swarmcomm.analysis.figures import (
    PALETTE,
    curve_figure,
    figure_colors,
    save_panels,
    variant_color,
)
from swarmcomm.reproduce.pipeline import figure_x


def curves(part: str, variants: list[str]) -> pd.DataFrame:
    rows = [
        {"part": part, "variant": v, "iteration": i, "mean": float(i + k), "std": 1.0, "seeds": 8}
        for k, v in enumerate(variants)
        for i in range(1, 4)
    ]
    return pd.DataFrame(rows)


def line_colors(figure) -> dict[str, str]:
    return {t.name.split(" (n=")[0]: t.line.color for t in figure.data if "band" not in t.name}


def test_a_variant_keeps_its_colour_across_panels_and_orders():
    edge = line_colors(curve_figure(curves("edge-obs", ["2d", "1d", "d", "b", "sensor"])))
    link = line_colors(curve_figure(curves("link-obs", ["sensor", "1d", "2d", "2dsp"])))
    for variant in ("2d", "1d", "sensor"):
        assert edge[variant] == link[variant], variant
    assert len(set(link.values())) == 4  # distinct within a panel
    history = line_colors(curve_figure(curves("edge-history", ["h2", "h4", "h8"])))
    assert history["h2"] == edge["2d"]  # the same cell
    assert len(set(history.values())) == 3
    assert variant_color("my-new-arm") == variant_color("my-new-arm")


def test_up_to_twelve_arms_of_one_figure_get_distinct_colours():
    """An ablation's arms (names the palette does not fix) beside the paper's variants."""
    arms = ["faithful", "central", "nopath", "combined", "ep8", "kl02", "logstd0", "obsnorm"]
    variants = ["2dsp", "2d", *arms, "r022", "sensor"]
    colors = figure_colors(variants)
    assert len(variants) == 12 and len(set(colors.values())) == 12
    assert set(colors.values()) == set(PALETTE)
    assert colors["2dsp"] == variant_color("2dsp") and colors["sensor"] == variant_color("sensor")
    figure = curve_figure(curves("link-ablations", variants))
    assert len(set(line_colors(figure).values())) == 12


def test_a_figure_of_runs_with_unlike_iterations_is_drawn_against_environment_steps():
    runs = pd.DataFrame({"run_id": ["a", "b"]})

    def histories(per_iteration_b: float) -> pd.DataFrame:
        rows = [
            {"run_id": r, "metric": "env_steps", "step": i, "value": i * per}
            for r, per in (("a", 8000.0), ("b", per_iteration_b))
            for i in range(1, 4)
        ]
        return pd.DataFrame(rows)

    assert figure_x(runs, histories(8000.0)) == "iteration"
    assert figure_x(runs, histories(4000.0)) == "env_steps"  # an arm of half-size iterations


def test_exported_figures_use_the_same_colours(tmp_path):
    panels = pd.concat([curves("edge-obs", ["b", "2d"]), curves("link-obs", ["2dsp", "2d"])])
    svg = save_panels(panels, tmp_path / "panels.svg").read_text()
    for variant in ("b", "2d", "2dsp"):
        assert variant_color(variant) in svg, variant


def test_panels_side_by_side_share_their_plot_area_whatever_their_legends_and_titles():
    """Plotly grows a margin to fit a legend or a title unless told not to: panels with 3 and
    12 lines, or short and long titles, then had plot areas of different heights."""
    few = curve_figure(curves("edge-history", ["h2", "h4", "h8"]), title="edge task")
    arms = [f"arm{i}" for i in range(12)]
    many = curve_figure(curves("link-ablations", arms), title="link task: " + "x" * 60 + " (m)")
    for figure in (few, many):
        assert figure.layout.margin.autoexpand is False
        assert figure.layout.legend.orientation == "h" and figure.layout.legend.yanchor == "top"
    assert few.layout.margin == many.layout.margin and few.layout.height == many.layout.height
    assert many.layout.title.text.endswith("<br>(m)")  # a long title on two lines, whole
    assert few.layout.title.text == "edge task<br> "  # two lines too: plotly places titles
    # by their number of lines (tests/dashboards/test_browser.py measures it in Chromium)
