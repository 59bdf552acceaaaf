import pandas as pd

from swarmcomm.analysis.figures import curve_figure, save_panels, variant_color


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
    assert variant_color("my-new-arm") == variant_color("my-new-arm")


def test_exported_figures_use_the_same_colours(tmp_path):
    panels = pd.concat([curves("edge-obs", ["b", "2d"]), curves("link-obs", ["2dsp", "2d"])])
    svg = save_panels(panels, tmp_path / "panels.svg").read_text()
    for variant in ("b", "2d", "2dsp"):
        assert variant_color(variant) in svg, variant
