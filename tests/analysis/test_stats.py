import numpy as np
import pandas as pd
import pytest

from swarmcomm.analysis import (
    bootstrap_ci,
    check_claims,
    compare,
    departures,
    final_performance,
    final_trend,
    final_values,
    iqm,
    learning_curves,
    plateau_gains,
)
from swarmcomm.analysis.stats import group_std


def toy_store():
    """Two variants x two seeds, three iterations each."""
    runs = pd.DataFrame(
        {
            "part": "p",
            "variant": ["a", "a", "b", "b"],
            "seed": [0, 1, 0, 1],
            "run_id": ["r0", "r1", "r2", "r3"],
        }
    )
    values = {"r0": [1, 2, 3], "r1": [3, 4, 5], "r2": [0, 0, 0], "r3": [2, 2, 4]}
    histories = pd.DataFrame(
        [
            {"run_id": r, "metric": "return_mean", "step": i + 1, "value": float(v)}
            for r, vs in values.items()
            for i, v in enumerate(vs)
        ]
        + [
            {"run_id": r, "metric": "env_steps", "step": i + 1, "value": 100.0 * (i + 1)}
            for r in values
            for i in range(3)
        ]
    )
    return runs, histories


def test_curves_are_mean_and_std_over_seeds():
    runs, histories = toy_store()
    curves = learning_curves(runs, histories)
    a = curves[curves.variant == "a"].set_index("iteration")
    assert list(a["mean"]) == [2.0, 3.0, 4.0]
    # the sample std (ddof 1, the report's one convention) of (1, 3), (2, 4), (3, 5)
    assert list(a["std"]) == pytest.approx([2**0.5] * 3)
    assert list(a["seeds"]) == [2, 2, 2]
    by_steps = learning_curves(runs, histories, x="env_steps")
    assert list(by_steps[by_steps.variant == "b"]["env_steps"]) == [100.0, 200.0, 300.0]
    smooth = learning_curves(runs, histories, smoothing=2).set_index(["variant", "iteration"])
    assert smooth.loc[("a", 2), "mean"] == pytest.approx(((1 + 2) / 2 + (3 + 4) / 2) / 2)


def test_iqm_and_bootstrap_against_hand_computed_values():
    assert iqm([1, 2, 3, 4, 5, 6, 7, 100]) == pytest.approx(np.mean([3, 4, 5, 6]))
    assert iqm([2.0, 2.0]) == 2.0
    low, high = bootstrap_ci([5.0, 5.0, 5.0])
    assert low == high == 5.0
    low, high = bootstrap_ci(np.arange(100.0), n_boot=4000)
    assert low < 49.5 < high and high - low < 20


def test_the_iqm_bootstrap_is_the_percentile_interval_of_each_resamples_iqm():
    """One call over all resamples gives exactly the interval of one IQM per resample."""
    values = np.random.default_rng(3).normal(200.0, 40.0, size=8)
    resamples = np.random.default_rng(0).choice(values, size=(2000, 8), replace=True)
    each = np.array([iqm(sample) for sample in resamples])
    expected = (np.quantile(each, 0.025), np.quantile(each, 0.975))
    assert bootstrap_ci(values, iqm) == expected


def test_final_values_and_performance():
    runs, histories = toy_store()
    finals = final_values(runs, histories, last=2)
    assert dict(zip(finals.run_id, finals.value, strict=True)) == {
        "r0": 2.5,
        "r1": 4.5,
        "r2": 0.0,
        "r3": 3.0,
    }
    table = final_performance(finals).set_index("variant")
    assert table.loc["a", "mean"] == 3.5 and table.loc["a", "std"] == pytest.approx(2**0.5)
    assert table.loc["a", "seeds"] == 2


def test_final_trend_is_last_window_minus_the_one_before():
    runs, histories = toy_store()
    trend = final_trend(runs, histories, last=1)
    # r0: 3 - 2; r1: 5 - 4; r2: 0 - 0; r3: 4 - 2
    assert dict(zip(trend.run_id, trend.value, strict=True)) == {
        "r0": 1.0,
        "r1": 1.0,
        "r2": 0.0,
        "r3": 2.0,
    }
    # three points, last=2: the previous window holds only the first point
    assert final_trend(runs, histories, last=2).set_index("run_id").loc["r0", "value"] == 1.5
    assert final_trend(runs, histories, last=3).empty  # no previous window at all


def test_compare_and_claims():
    c = compare([10.0, 11.0, 12.0], [1.0, 2.0, 3.0])
    assert c["difference"] == 9.0 and c["ci_low"] > 0 and c["p_better"] == 1.0
    finals = pd.DataFrame(
        [
            {"part": "link-obs", "variant": v, "seed": s, "run_id": f"{v}{s}", "value": x}
            for v, base in (("sensor", 0.0), ("1d", 20.0), ("2d", 10.0), ("2dsp", 100.0))
            for s, x in enumerate(base + np.array([0.0, 1.0, 2.0]))
        ]
    )
    linked = finals.assign(value=finals.value / 200)
    verdicts = {c.statement: c.verdict for c in check_claims(finals, linked=linked)}
    assert verdicts["1d beats 2d"] == "supported"
    assert verdicts["2dsp beats 1d and 2d"] == "supported"
    assert verdicts["without shortest paths the swarm struggles to link"] == "supported"
    missing = check_claims(finals[finals.variant != "2d"])
    assert {c.verdict for c in missing if "2d" in c.statement} == {"inconclusive"}


def close_to_2d(ratio: float) -> str:
    """The verdict on "1d is close to 2d" when every 1d seed ends at ``ratio`` x its 2d seed."""
    two = 1000.0 + np.array([-2.0, -1.0, 0.0, 1.0, 2.0, 3.0, -3.0, 0.5])
    finals = pd.DataFrame(
        [
            {"part": "edge-obs", "variant": v, "seed": s, "run_id": f"{v}{s}", "value": x}
            for v, values in (("2d", two), ("1d", ratio * two))
            for s, x in enumerate(values)
        ]
    )
    [claim] = [c for c in check_claims(finals) if c.statement == "1d is close to 2d"]
    return claim.verdict


def test_close_to_means_within_ten_percent():
    """The equivalence margin is 10 % of the reference: 8 % below passes and 12 % below fails,
    so widening the margin to 15 % or narrowing it to 5 % flips one of these verdicts."""
    assert close_to_2d(0.92) == "supported"
    assert close_to_2d(0.88) == "not supported"


def curves_store(curves: dict[str, list[float]], variant: str = "v"):
    """One variant whose seeds' return curves are ``curves`` (run id -> values)."""
    runs = pd.DataFrame(
        {"part": "p", "variant": variant, "seed": range(len(curves)), "run_id": list(curves)}
    )
    histories = pd.DataFrame(
        [
            {"run_id": r, "metric": "return_mean", "step": i + 1, "value": float(v)}
            for r, vs in curves.items()
            for i, v in enumerate(vs)
        ]
    )
    return runs, histories


def test_the_plateau_gain_is_the_last_quarters_fitted_rise_over_the_final_value():
    # flat for 30 iterations, then +1 per iteration for the last 10 (the quarter of 40)
    rising = [10.0] * 30 + [10.0 + k for k in range(1, 11)]
    runs, histories = curves_store({"r0": rising, "r1": [v + 2 for v in rising]})
    (row,) = plateau_gains(runs, histories, last=10).to_dict("records")
    assert row["window"] == 10 and row["seeds"] == 2
    assert row["slope"] == pytest.approx(1.0)
    assert row["gain"] == pytest.approx(9.0)  # the line's rise over iterations 31..40
    final = np.mean([v + 1 for v in rising[-10:]])  # the seed-mean of the last 10
    assert row["final"] == pytest.approx(final)
    assert row["share"] == pytest.approx(9.0 / final)
    assert row["share_low"] == pytest.approx(9.0 / final)  # both seeds rise alike
    assert row["share_high"] == pytest.approx(9.0 / final)


def test_a_flat_curve_is_at_its_plateau_and_noise_widens_the_interval():
    g = np.random.default_rng(0)
    runs, histories = curves_store({f"r{i}": list(100 + g.normal(0, 5, 80)) for i in range(8)})
    (row,) = plateau_gains(runs, histories).to_dict("records")
    assert row["window"] == 20
    assert row["share_low"] < 0 < row["share_high"] < 0.1
    assert row["share_low"] <= row["share"] <= row["share_high"]


def test_the_plateau_interval_does_not_depend_on_the_runs_ids():
    """An archive imported into another store gives its runs new ids: the bootstrap resamples
    the seeds in their order, so the interval is the same."""
    g = np.random.default_rng(0)
    curves = {f"r{i}": list(100 + g.normal(0, 5, 40) + g.normal(0, 3)) for i in range(5)}
    runs, histories = curves_store(curves)
    renamed = {f"r{i}": f"z{4 - i}" for i in range(5)}  # ids in the opposite order
    moved = runs.assign(run_id=runs.run_id.map(renamed))
    moved_histories = histories.assign(run_id=histories.run_id.map(renamed))
    pd.testing.assert_frame_equal(
        plateau_gains(runs, histories), plateau_gains(moved, moved_histories)
    )


def test_the_curves_std_is_each_groups_series_std_to_the_bit(rng):
    """`group_std` computes all groups of one size at once; the floats must be those of
    ``Series.std(ddof=1)`` group by group (0 for a group of one), NaN or not."""
    sizes = rng.integers(1, 21, size=300)  # groups of 1 to 20 values
    frame = pd.DataFrame(
        {
            "group": np.repeat(np.arange(300), sizes),
            "value": rng.normal(500.0, 300.0, size=sizes.sum()) * rng.uniform(0.01, 100.0),
        }
    ).sample(frac=1.0, random_state=1)  # a group's values scattered, in some order
    for values in (frame, frame.assign(value=frame.value.where(frame.index != 7))):
        grouped = values.groupby("group")["value"]
        expected = grouped.agg(lambda v: v.std(ddof=1) if len(v) > 1 else 0.0).to_numpy()
        np.testing.assert_array_equal(group_std(grouped), expected)


def test_departures_give_the_first_iteration_where_a_seed_parts_from_the_baselines_seed():
    runs = pd.DataFrame(
        {
            "part": "p",
            "variant": ["native", "native", "narrow", "narrow", "same"],
            "seed": [0, 1, 0, 1, 1],
            "run_id": ["n0", "n1", "w0", "w1", "s1"],
        }
    )
    values = {
        "n0": [-273.875, -72.1, 10.0],
        "n1": [5.0, 6.0, 7.0],
        "w0": [-273.875, -74.6, 10.0],  # parts at the second iteration, equal again later
        "w1": [5.0 + 1e-12, 6.0, 7.0],  # the smallest difference counts
        "s1": [5.0, 6.0, 7.0],  # identical: never parts
    }
    histories = pd.DataFrame(
        [
            {"run_id": r, "metric": "return_mean", "step": i, "value": v}
            for r, vs in values.items()
            for i, v in enumerate(vs)
        ]
    )
    parted = departures(runs, histories, "native")
    assert parted[["variant", "seed"]].values.tolist() == [
        ["narrow", 0],
        ["narrow", 1],
        ["same", 1],
    ]
    assert parted.step.tolist()[:2] == [1, 0] and np.isnan(parted.step.iloc[2])
