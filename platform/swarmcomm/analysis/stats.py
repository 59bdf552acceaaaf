"""Learning curves over seeds, final performance, IQM with bootstrap CIs, pairwise comparisons.

Standard deviations are the sample standard deviations over seeds (``ddof=1``; a curve of a
single seed has std 0, a final value of one seed none).
"""

import numpy as np
import pandas as pd
from scipy.stats import trim_mean

GROUP = ["part", "variant"]


def learning_curves(
    runs: pd.DataFrame,
    histories: pd.DataFrame,
    metric: str = "return_mean",
    x: str = "iteration",
    smoothing: int = 1,
) -> pd.DataFrame:
    """Mean and std over seeds per variant and x.

    Args:
        runs: `sweep_runs` rows; histories: `metric_histories` rows.
        x: ``"iteration"`` or ``"env_steps"``.
        smoothing: moving-average window over iterations, applied to each run first.
    Returns:
        columns part, variant, x, mean, std, seeds.
    """
    points = _per_run(runs, histories, metric)
    if points.empty:
        return pd.DataFrame(columns=[*GROUP, x, "mean", "std", "seeds"])
    if smoothing > 1:
        points["value"] = points.groupby("run_id")["value"].transform(
            lambda v: v.rolling(smoothing, min_periods=1).mean()
        )
    if x == "env_steps":
        steps = histories[histories.metric == "env_steps"][["run_id", "step", "value"]]
        points = points.merge(steps.rename(columns={"value": "env_steps"}), on=["run_id", "step"])
    else:
        points = points.rename(columns={"step": "iteration"})
    grouped = points.groupby([*GROUP, x])["value"]
    curves = grouped.agg(mean="mean", seeds="count")
    curves.insert(1, "std", group_std(grouped))
    curves = curves.reset_index()
    # the variants in the runs' order (the sweep's, as its tables list them), not by name
    listed = dict.fromkeys(zip(runs.part, runs.variant, strict=True))
    order = {key: i for i, key in enumerate(listed)}
    rank = [order.get(key, len(order)) for key in zip(curves.part, curves.variant, strict=True)]
    ranked = curves.assign(_rank=rank).sort_values(["_rank", x], kind="stable")
    return ranked.drop(columns="_rank").reset_index(drop=True)


def group_std(grouped: "pd.core.groupby.SeriesGroupBy") -> np.ndarray:
    """Each group's ``Series.std(ddof=1)``, 0 for a group of one, in group order ``[groups]``:
    the same floats as that per group (pandas' two-pass formula, each group's values in their
    order), computed for all groups of one size at once instead of one Python call per group
    (a paper-sized sweep's curves have thousands). Groups holding NaN take ``Series.std``."""
    values = grouped.obj.to_numpy(dtype=np.float64)
    if np.isnan(values).any():
        return grouped.agg(lambda v: v.std(ddof=1) if len(v) > 1 else 0.0).to_numpy()
    codes = grouped.ngroup().to_numpy()
    order = np.argsort(codes, kind="stable")  # each group's values in their order
    values, sizes = values[order], np.bincount(codes, minlength=grouped.ngroups)
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    std = np.zeros(len(sizes))
    for size in np.unique(sizes[sizes > 1]):
        chosen = np.flatnonzero(sizes == size)
        block = values[starts[chosen, None] + np.arange(size)]  # [groups of this size, size]
        mean = block.sum(axis=1, dtype=np.float64) / np.float64(size)
        squares = (mean[:, None] - block) ** 2
        std[chosen] = np.sqrt(squares.sum(axis=1, dtype=np.float64) / np.float64(size - 1))
    return std


def _per_run(runs: pd.DataFrame, histories: pd.DataFrame, metric: str) -> pd.DataFrame:
    values = histories[histories.metric == metric][["run_id", "step", "value"]]
    return runs[[*GROUP, "seed", "run_id"]].dropna(subset=["run_id"]).merge(values, on="run_id")


def final_values(
    runs: pd.DataFrame, histories: pd.DataFrame, metric: str = "return_mean", last: int = 10
) -> pd.DataFrame:
    """Per run: the metric averaged over its last ``last`` iterations (a ``value`` column)."""
    points = _per_run(runs, histories, metric).sort_values("step")
    tail = points.groupby("run_id").tail(last)
    return tail.groupby([*GROUP, "seed", "run_id"], as_index=False)["value"].mean()


def final_trend(
    runs: pd.DataFrame, histories: pd.DataFrame, metric: str = "return_mean", last: int = 10
) -> pd.DataFrame:
    """Per run: mean of the last ``last`` iterations minus the mean of the (up to) ``last`` before.

    Clearly positive across seeds means the curves are still rising at the end of the budget.
    """
    points = _per_run(runs, histories, metric).sort_values("step")
    rank = points.groupby("run_id").cumcount(ascending=False)  # 0 = the last iteration
    points = points[rank < 2 * last].assign(recent=rank[rank < 2 * last] < last)
    means = points.groupby([*GROUP, "seed", "run_id", "recent"])["value"].mean().unstack()
    means = means.reindex(columns=[False, True])  # a run of <= ``last`` points has no previous
    trend = (means[True] - means[False]).rename("value").reset_index()
    return trend.dropna(subset=["value"])


def departures(
    runs: pd.DataFrame, histories: pd.DataFrame, baseline: str, metric: str = "return_mean"
) -> pd.DataFrame:
    """Per run of a variant other than ``baseline``: the first iteration (step) at which its
    ``metric`` is not exactly the baseline's run of the same part and seed (columns part,
    variant, seed, step; step NaN where the two agree on every iteration both have). Runs of
    one config, code and kernel paths never depart: training is deterministic."""
    points = _per_run(runs, histories, metric)
    base = points[points.variant == baseline][["part", "seed", "step", "value"]]
    others = points[points.variant != baseline].merge(
        base, on=["part", "seed", "step"], suffixes=("", "_baseline")
    )
    differing = others[others["value"] != others["value_baseline"]]
    first = differing.groupby([*GROUP, "seed"])["step"].min()
    pairs = others[[*GROUP, "seed"]].drop_duplicates().set_index([*GROUP, "seed"])
    return pairs.join(first).reset_index().sort_values([*GROUP, "seed"], ignore_index=True)


def plateau_gains(
    runs: pd.DataFrame,
    histories: pd.DataFrame,
    metric: str = "return_mean",
    share: float = 0.25,
    last: int = 10,
    n_boot: int = 2000,
    seed: int = 0,
) -> pd.DataFrame:
    """Is each variant's curve at its plateau? The seed-mean curve's least-squares slope over
    the last ``share`` of its iterations, as the gain it makes over that window, relative to
    the variant's final value, with a bootstrap 95 % CI over seeds.

    Per variant: the seeds' curves on the iterations they all have, their mean, the line
    fitted to that mean over the window's ``k`` iterations (slope ``b`` per iteration); the
    gain is ``b`` times the window's span of iterations (the line's rise across it) and its
    share is the gain over ``|final|``, the seed-mean of the last ``last`` iterations. The CI
    resamples the seeds and refits. A curve is at its plateau by this test when its share's
    upper bound is below the threshold the report states (e.g. 3 %).

    Returns:
        columns part, variant, seeds, window (iterations fitted), slope (per iteration),
        gain, final, share, share_low, share_high.
    """
    points = _per_run(runs, histories, metric)
    rows = []
    for (part, variant), group in points.groupby(GROUP, sort=False):
        # seeds in order (not the runs' ids, which an import draws anew): the same resamples
        curves = group.pivot_table(index="step", columns=["seed", "run_id"], values="value")
        curves = curves.dropna()
        steps = curves.index.to_numpy(dtype=float)
        window = max(2, int(round(share * len(steps))))
        x, values = steps[-window:], curves.to_numpy()[-window:]  # [k], [k, seeds]
        final = float(values[-last:].mean())
        rng = np.random.default_rng(seed)
        picks = rng.integers(0, values.shape[1], size=(n_boot, values.shape[1]))
        boot = np.stack([values[:, pick].mean(axis=1) for pick in picks], axis=1)  # [k, n_boot]
        slopes = np.polyfit(x, boot, 1)[0]
        slope = float(np.polyfit(x, values.mean(axis=1), 1)[0])
        rise = x[-1] - x[0]
        scale = abs(final) if final else float("nan")
        rows.append(
            {
                "part": part,
                "variant": variant,
                "seeds": values.shape[1],
                "window": window,
                "slope": slope,
                "gain": slope * rise,
                "final": final,
                "share": slope * rise / scale,
                "share_low": float(np.quantile(slopes, 0.025)) * rise / scale,
                "share_high": float(np.quantile(slopes, 0.975)) * rise / scale,
            }
        )
    return pd.DataFrame(rows)


def iqm(values, axis: int | None = None):
    """Interquartile mean: the mean of the middle 50 % (25 % trimmed from each end).

    ``axis=None``: of all values, a float (nan if there are none); otherwise an array of the
    IQMs along ``axis`` (``[n_boot, n]`` resamples, ``axis=1`` -> ``[n_boot]``)."""
    values = np.asarray(values, dtype=float)
    if axis is not None:
        return trim_mean(values, 0.25, axis=axis)
    return float(trim_mean(values, 0.25)) if len(values) else float("nan")


def bootstrap_ci(
    values, statistic=np.mean, n_boot: int = 2000, level: float = 0.95, seed: int = 0
) -> tuple[float, float]:
    """Percentile bootstrap confidence interval of ``statistic`` over ``values``.

    ``statistic(samples, axis=1)`` maps the ``[n_boot, n]`` resamples to their ``[n_boot]``
    statistics in one call (``np.mean``, `iqm`): the same floats as one call per resample, in
    a fraction of the time."""
    values = np.asarray(values, dtype=float)
    if len(values) == 0:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    samples = rng.choice(values, size=(n_boot, len(values)), replace=True)
    stats = np.asarray(statistic(samples, axis=1))
    alpha = (1 - level) / 2
    return float(np.quantile(stats, alpha)), float(np.quantile(stats, 1 - alpha))


def final_performance(finals: pd.DataFrame) -> pd.DataFrame:
    """Per variant: seeds, mean, std, IQM and its bootstrap 95 % CI of the final values."""
    rows = []
    for (part, variant), group in finals.groupby(GROUP, sort=False):
        v = group["value"].to_numpy()
        low, high = bootstrap_ci(v, iqm)
        rows.append(
            {
                "part": part,
                "variant": variant,
                "seeds": len(v),
                "mean": v.mean(),
                "std": v.std(ddof=1) if len(v) > 1 else float("nan"),
                "iqm": iqm(v),
                "iqm_ci_low": low,
                "iqm_ci_high": high,
            }
        )
    return pd.DataFrame(rows)


def compare(a, b, n_boot: int = 2000, seed: int = 0) -> dict[str, float]:
    """Difference of means ``a - b`` with a bootstrap 95 % CI, and P(a > b) over all pairs."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    rng = np.random.default_rng(seed)
    diffs = rng.choice(a, (n_boot, len(a))).mean(1) - rng.choice(b, (n_boot, len(b))).mean(1)
    wins = (a[:, None] > b[None, :]).mean() + 0.5 * (a[:, None] == b[None, :]).mean()
    return {
        "difference": float(a.mean() - b.mean()),
        "ci_low": float(np.quantile(diffs, 0.025)),
        "ci_high": float(np.quantile(diffs, 0.975)),
        "p_better": float(wins),
    }
