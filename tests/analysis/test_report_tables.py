"""The report's tables: one std convention (over seeds, ddof 1) with "n/a" where a variant has
a single finished seed (a grid still training), never a bare nan; each claim with whether its
panel is at its plateau."""

import pandas as pd

from swarmcomm.analysis.claims import Claim
from swarmcomm.analysis.report import AT_PLATEAU, claims_table, final_table, plateau_status


def test_a_variant_of_one_seed_shows_no_spread_and_others_the_sample_std():
    returns = pd.DataFrame(
        {
            "part": ["edge-obs"] * 3,
            "variant": ["2d", "2d", "sensor"],
            "seed": [0, 1, 0],
            "value": [1.0, 3.0, 5.0],
        }
    )
    table = final_table({"return_mean": returns}, "edge-obs", ["2d", "sensor"], "edge")
    rows = {line.split("|")[1].strip(): line for line in table.splitlines()[2:]}
    assert "| 2.0 ± 1.4 |" in rows["2d"]  # ddof 1: sqrt(2)
    assert "| 5.0 ± n/a |" in rows["sensor"]
    assert "nan" not in table


def plateau_rows(shares: dict[str, float]) -> pd.DataFrame:
    return pd.DataFrame(
        [{"part": "edge-obs", "variant": v, "share": s} for v, s in shares.items()]
        + [{"part": "link-obs", "variant": "2dsp", "share": 0.2}]
    )


def test_a_claims_panel_is_at_its_plateau_only_where_every_curve_of_it_is():
    """The claims table says for each claim whether its panel's curves all gain under 3 % of
    their final value over their last quarter, and names those that do not."""
    claim = Claim(
        panel="edge-obs", statement="2d is the best protocol", verdict="supported", evidence=""
    )
    level = plateau_rows({"2d": 0.01, "1d": -0.05, "sensor": 0.029})
    assert "| yes |" in claims_table([claim], level)
    rising = plateau_rows({"2d": 0.01, "1d": 0.03, "sensor": 0.103, "b": float("nan")})
    assert "| no: 1d +3.0%, sensor +10.3%, b n/a |" in claims_table([claim], rising)
    assert plateau_status(rising, "link-obs") == "no: 2dsp +20.0%"
    assert plateau_status(rising, "edge-history") == "n/a"
    assert AT_PLATEAU not in claims_table([claim])  # without the test, no such column
