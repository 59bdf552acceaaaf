"""The report's final-performance table: one std convention (over seeds, ddof 1), and "n/a"
where a variant has a single finished seed (a grid still training), never a bare nan."""

import pandas as pd

from swarmcomm.analysis.report import final_table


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
