"""The paper's claims (docs/paper.md, "The claims"), tested on per-seed final values as stated.

Every claim is one hypothesis test with a one-sided p-value:

- "A beats B": Welch's t-test of mean(A) - mean(B) > 0;
- "A is as good as / close to B": non-inferiority, mean(A) - mean(B) > -margin x |mean(B)|
  (``margin`` 10 % unless asked otherwise; `margin_sensitivity` shows 5, 10 and 20 %);
- "every protocol forms edges": each protocol's edges per step above those of uniformly random
  wheel commands (the baseline's evaluated episodes);
- "struggles to link": each protocol's share of linked steps below one half.

A claim about several comparisons ("2d beats each of the others") holds only if each does: its
p-value is the largest of theirs (an intersection-union test, which needs no correction). The
claims of one panel set form one family, Holm-corrected: a claim is **supported** when its
adjusted p is below ``ALPHA`` = 0.05, **not supported** when the data show the opposite of a
comparison at that level (B beats A; A worse than B by more than the margin), and
**inconclusive** otherwise. A supported equivalence claim whose difference is still clearly
non-zero says so in its note ("h4 higher by ..."), so the words follow the numbers.

The confidence intervals are Welch's 95 % intervals of the difference of means.
"""

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd
from scipy import stats

ALPHA = 0.05
MARGIN = 0.10
MARGINS = (0.05, 0.10, 0.20)
SUPPORTED, NOT_SUPPORTED, INCONCLUSIVE = "supported", "not supported", "inconclusive"
LINKED_SHARE = 0.5  # "struggles to link": linked in fewer than half of the steps


@dataclass(frozen=True)
class Comparison:
    """One test of a claim: ``difference`` = mean(A) - mean(B) (or mean(A) - a threshold), its
    95 % CI, ``p`` for the claim's direction and ``p_opposite`` for the contrary one."""

    label: str
    difference: float
    ci_low: float
    ci_high: float
    p: float
    p_opposite: float
    bound: float = 0.0  # what the difference must exceed (minus the margin; a threshold)
    digits: int = 1  # decimals in `text` (more for shares and per-step counts)

    def text(self) -> str:
        d = self.digits
        bound = f", bound {self.bound:.{d}f}" if self.bound else ""
        return (
            f"{self.label}: diff {self.difference:.{d}f} [{self.ci_low:.{d}f}, "
            f"{self.ci_high:.{d}f}]{bound}, p {_p(self.p)}"
        )


@dataclass(frozen=True)
class Claim:
    """A claim, its test and its verdict.

    Attributes:
        panel: the sweep part it is about; statement: the paper's claim in a line.
        verdict: supported | not supported | inconclusive (after the family's correction).
        evidence: the comparisons' statistics; test: how the claim is tested.
        p: the claim's p-value (the largest of its comparisons'); p_holm: Holm-adjusted over
            the family (NaN when it could not be tested).
        note: what the statistics add to the verdict (a difference that is not zero).
    """

    panel: str
    statement: str
    verdict: str
    evidence: str
    test: str = ""
    p: float = math.nan
    p_holm: float = math.nan
    note: str = ""
    comparisons: tuple[Comparison, ...] = ()
    contradicted: bool = False


def _p(p: float) -> str:
    return "< 0.001" if p < 0.001 else f"{p:.3f}"


def welch(a, b, bound: float = 0.0, label: str = "") -> Comparison:
    """Welch's test of mean(a) - mean(b) > ``bound`` (``b`` a number: a one-sample t-test).

    Args:
        a: per-seed values; b: per-seed values of the reference, or a threshold.
    Returns:
        the difference, its 95 % CI and the one-sided p-values for > bound and < bound.
    """
    a = np.asarray(a, dtype=float)
    if np.ndim(b) == 0:
        mean_b, var_b, df_b = float(b), 0.0, math.inf
    else:
        b = np.asarray(b, dtype=float)
        mean_b, var_b, df_b = b.mean(), b.var(ddof=1) / len(b), len(b) - 1
    var_a, df_a = a.var(ddof=1) / len(a), len(a) - 1
    difference = float(a.mean() - mean_b)
    se = math.sqrt(var_a + var_b)
    if se == 0.0:  # no spread: the difference alone decides, for either direction
        p, p_opposite = float(difference <= bound), float(difference >= bound)
        return Comparison(label, difference, difference, difference, p, p_opposite, bound)
    df = (var_a + var_b) ** 2 / (var_a**2 / df_a + (var_b**2 / df_b if var_b else 0.0))
    half = stats.t.ppf(0.975, df) * se
    t = (difference - bound) / se
    return Comparison(
        label,
        difference,
        difference - half,
        difference + half,
        float(stats.t.sf(t, df)),
        float(stats.t.cdf(t, df)),
        bound,
    )


def holm(p_values: list[float]) -> list[float]:
    """Holm's step-down adjustment of a family's p-values (NaN entries left out, kept NaN)."""
    order = sorted((p, i) for i, p in enumerate(p_values) if not math.isnan(p))
    adjusted, running = [math.nan] * len(p_values), 0.0
    for rank, (p, i) in enumerate(order):
        running = max(running, min(1.0, (len(order) - rank) * p))
        adjusted[i] = running
    return adjusted


def _values(finals: pd.DataFrame | None, part: str, variant: str) -> np.ndarray:
    if finals is None:
        return np.array([])
    rows = finals[(finals.part == part) & (finals.variant == variant)]
    return rows["value"].to_numpy(dtype=float)


def _claim(panel, statement, test, comparisons: list[Comparison | None], note="") -> Claim:
    """A claim whose comparisons must all hold; inconclusive where one could not be made."""
    if not comparisons or any(c is None for c in comparisons):
        return Claim(panel, statement, INCONCLUSIVE, "too few finished runs to compare", test)
    p = max(c.p for c in comparisons)
    contradicted = any(c.p_opposite < ALPHA for c in comparisons)
    evidence = "; ".join(c.text() for c in comparisons)
    return Claim(
        panel, statement, INCONCLUSIVE, evidence, test, p, note=note,
        comparisons=tuple(comparisons), contradicted=contradicted,
    )  # fmt: skip


def _better(a, b, label: str, digits: int = 1) -> Comparison | None:
    if len(a) < 2 or len(b) < 2:
        return None
    return replace(welch(a, b, 0.0, label), digits=digits)


def _not_worse(a, b, label: str, margin: float) -> Comparison | None:
    if len(a) < 2 or len(b) < 2:
        return None
    return welch(a, b, -margin * abs(b.mean()), label)


def _difference_note(a, b, a_name: str, b_name: str) -> str:
    """ "h4 higher by 214 [17, 401] (3.3 %)" when the two-sided 95 % CI excludes zero."""
    if len(a) < 2 or len(b) < 2:
        return ""
    c = welch(b, a)
    if c.ci_low <= 0 <= c.ci_high:
        return ""
    word = "higher" if c.difference > 0 else "lower"
    share = abs(c.difference) / abs(a.mean()) if a.mean() else math.nan
    return (
        f"{b_name} {word} than {a_name} by {abs(c.difference):.1f} "
        f"[{abs(c.ci_low if c.difference > 0 else c.ci_high):.1f}, "
        f"{abs(c.ci_high if c.difference > 0 else c.ci_low):.1f}] ({share:.1%})"
    )


def edge_history_claims(returns: pd.DataFrame, part: str, margin: float) -> list[Claim]:
    h2 = _values(returns, part, "h2")
    longer = {v: _values(returns, part, v) for v in ("h4", "h8")}
    notes = [_difference_note(h2, values, "h2", v) for v, values in longer.items()]
    comparisons = [_not_worse(h2, values, f"h2 vs {v}", margin) for v, values in longer.items()]
    test = f"non-inferiority: h2 - hk > -{margin:.0%} of hk's mean, for k = 4 and 8"
    note = "; ".join(filter(None, notes))
    return [_claim(part, "history 2 is as good as 4 and 8", test, comparisons, note)]


def edge_obs_claims(
    returns: pd.DataFrame,
    edges: pd.DataFrame | None,
    random_edges: np.ndarray | None,
    part: str,
    margin: float,
) -> list[Claim]:
    claims = []
    if edges is not None:
        baseline = np.asarray(random_edges if random_edges is not None else [], dtype=float)
        comparisons = [
            _better(_values(edges, part, v), baseline, f"{v} vs random", digits=2)
            for v in ("2d", "1d", "d", "b", "sensor")
        ]
        test = "each protocol's edges per step above uniformly random wheel commands'"
        claims.append(_claim(part, "every protocol forms some edges", test, comparisons))
    d2 = _values(returns, part, "2d")
    best = [_better(d2, _values(returns, part, v), f"vs {v}") for v in ("1d", "d", "b", "sensor")]
    claims.append(_claim(part, "2d is the best protocol", "2d - X > 0 for every other X", best))
    one = _values(returns, part, "1d")
    test = f"non-inferiority: 1d - 2d > -{margin:.0%} of 2d's mean"
    note = _difference_note(d2, one, "2d", "1d")
    claims.append(
        _claim(part, "1d is close to 2d", test, [_not_worse(one, d2, "1d vs 2d", margin)], note)
    )
    return claims


def link_claims(returns: pd.DataFrame, linked: pd.DataFrame | None, part: str) -> list[Claim]:
    claims = []
    if linked is not None:
        comparisons = []
        for v in ("sensor", "1d", "2d"):
            shares = _values(linked, part, v)
            # "linked less than half the time": LINKED_SHARE - share > 0
            comparisons.append(
                replace(welch(LINKED_SHARE - shares, 0.0, 0.0, f"{v}: 0.5 - linked"), digits=3)
                if len(shares) > 1
                else None
            )
        claims.append(
            _claim(
                part,
                "without shortest paths the swarm struggles to link",
                "each of sensor, 1d, 2d linked in fewer than 50 % of steps",
                comparisons,
            )
        )
    one, two = _values(returns, part, "1d"), _values(returns, part, "2d")
    claims.append(_claim(part, "1d beats 2d", "1d - 2d > 0", [_better(one, two, "1d vs 2d")]))
    sp = _values(returns, part, "2dsp")
    both = [_better(sp, one, "vs 1d"), _better(sp, two, "vs 2d")]
    claims.append(_claim(part, "2dsp beats 1d and 2d", "2dsp - X > 0 for X = 1d, 2d", both))
    return claims


def decide(claims: list[Claim]) -> list[Claim]:
    """Holm-correct the family's p-values and give each claim its verdict."""
    adjusted = holm([c.p for c in claims])
    decided = []
    for claim, p_holm in zip(claims, adjusted, strict=True):
        if math.isnan(p_holm):
            decided.append(claim)
            continue
        verdict = (
            SUPPORTED if p_holm < ALPHA else NOT_SUPPORTED if claim.contradicted else INCONCLUSIVE
        )
        decided.append(replace(claim, verdict=verdict, p_holm=p_holm))
    return decided


def check_claims(
    returns: pd.DataFrame,
    edges: pd.DataFrame | None = None,
    linked: pd.DataFrame | None = None,
    random_edges: np.ndarray | None = None,
    margin: float = MARGIN,
    panels: dict[str, str] | None = None,
) -> list[Claim]:
    """The paper's claims that the recorded parts allow, as one Holm-corrected family.

    Args:
        returns: `final_values` of ``return_mean``.
        edges: `final_values` of ``edges`` (None: not recorded).
        linked: `final_values` of ``linked`` (None: not recorded).
        random_edges: edges per step of random wheel commands' evaluated episodes.
        panels: part -> the paper's panel it is (``edge-history``, ``edge-obs``, ``link-obs``);
            default: each part present under the panel's own name.
    """
    panels = panels or {p: p for p in ("edge-history", "edge-obs", "link-obs")}
    parts = set(returns.part)
    claims = []
    for part, panel in panels.items():
        if part not in parts:
            continue
        if panel == "edge-history":
            claims += edge_history_claims(returns, part, margin)
        elif panel == "edge-obs":
            claims += edge_obs_claims(returns, edges, random_edges, part, margin)
        elif panel == "link-obs":
            claims += link_claims(returns, linked, part)
    return decide(claims)


RANDOM_EDGES = "random:edges"  # the baseline's per-episode edges, as `paper_claims` asks them


def paper_claims(
    finals_of: Callable[[str], pd.DataFrame | None],
    margin: float = MARGIN,
    panels: dict[str, str] | None = None,
) -> list[Claim]:
    """`check_claims` with the metrics the paper's claims read, asked of ``finals_of``.

    Args:
        finals_of: a metric name -> its `final_values` frame (or None when not recorded);
            ``RANDOM_EDGES`` -> the random commands' evaluated episodes (a ``value`` column).
    """
    random = finals_of(RANDOM_EDGES)
    return check_claims(
        finals_of("return_mean"),
        finals_of("edges"),
        finals_of("linked"),
        None if random is None else random["value"].to_numpy(dtype=float),
        margin,
        panels,
    )


def margin_sensitivity(
    check: Callable[[float], list[Claim]], margins: tuple[float, ...] = MARGINS
) -> pd.DataFrame:
    """The verdict of every claim with a margin at each margin (the family re-corrected each
    time): rows claim, then a verdict column per margin ("5 %": "supported (p 0.004)").

    Args:
        check: a margin -> the family's claims at that margin (`paper_claims` bound).
    """
    columns = {}
    for margin in margins:
        for claim in check(margin):
            if "non-inferiority" in claim.test:
                label = f"{claim.panel}: {claim.statement}"
                columns.setdefault(label, {})[f"{margin:.0%}"] = (
                    f"{claim.verdict} (p {_p(claim.p_holm)})"
                    if not math.isnan(claim.p_holm)
                    else claim.verdict
                )
    return pd.DataFrame([{"claim": label, **row} for label, row in columns.items()])


def check_supplement_claims(returns: pd.DataFrame, part: str) -> list[Claim]:
    """The link claims a supplementary link sweep (2d vs 2dsp at other settings, say) can test:
    2dsp vs 2d/1d, as one family of its own."""
    rows = returns[returns.part == part]
    variants = set(rows.variant)
    sp = _values(rows, part, "2dsp")
    return decide(
        [
            _claim(
                part,
                f"2dsp beats {other}",
                f"2dsp - {other} > 0",
                [_better(sp, _values(rows, part, other), f"vs {other}")],
            )
            for other in ("1d", "2d")
            if "2dsp" in variants and other in variants
        ]
    )


NEURAL_FEATURES = "me-nn"
MEAN_EMBEDDINGS = ("me-nn", "me-rbf")
TRAINED_ON_ONE_SIZE = "10"  # the swarm size of the follow-up's transfer claim's policies


def representation_of(variant: str) -> tuple[str, str]:
    """A representation grid's variant (``REPRESENTATION-nSIZES``: ``me-nn-n10``,
    ``2dsp-n5-40``) as ``(representation, sizes)``: ``("me-nn", "10")``."""
    representation, _, sizes = variant.rpartition("-n")
    return (representation, sizes) if representation else (variant, "")


def representation_claims(
    returns: pd.DataFrame,
    evaluated: pd.DataFrame,
    random_returns: dict[tuple[str, int], np.ndarray],
    parts: tuple[str, ...],
) -> list[Claim]:
    """The follow-up's two claims on a representation grid, as one Holm-corrected family.

    - "neural-network features are best", per part and training sizes: me-nn's final return
      above each other representation's trained on the same sizes (me-nn - X > 0 for every X);
    - "mean-embedding policies transfer across swarm sizes", per part: me-nn and me-rbf trained
      on 10 robots, run with mean actions on every other evaluated size, each above uniformly
      random wheel commands there (per-seed evaluated returns against random's episodes).

    Args:
        returns: `final_values` of ``return_mean`` (part, variant, seed, value).
        evaluated: part, variant, seed, agents, return_mean: each policy on each size.
        random_returns: ``(part, robots)`` -> random commands' per-episode returns.
        parts: the grid's parts (one per task).
    """
    claims = []
    for part in parts:
        variants = list(dict.fromkeys(returns[returns.part == part].variant))
        for sizes in dict.fromkeys(representation_of(v)[1] for v in variants):
            same = [v for v in variants if representation_of(v)[1] == sizes]
            neural = f"{NEURAL_FEATURES}-n{sizes}"
            if neural not in same or len(same) < 2:
                continue
            best = _values(returns, part, neural)
            comparisons = [
                _better(best, _values(returns, part, v), f"vs {representation_of(v)[0]}")
                for v in same
                if v != neural
            ]
            statement = f"neural-network features are best (trained on {sizes} robots)"
            test = "me-nn - X > 0 for every other representation X, same training sizes"
            claims.append(_claim(part, statement, test, comparisons))
        claims += _transfer_claims(evaluated, random_returns, part)
    return decide(claims)


def _transfer_claims(
    evaluated: pd.DataFrame, random_returns: dict[tuple[str, int], np.ndarray], part: str
) -> list[Claim]:
    """`representation_claims`' transfer claim for one part (none without evaluations)."""
    comparisons = []
    for embedding in MEAN_EMBEDDINGS:
        variant = f"{embedding}-n{TRAINED_ON_ONE_SIZE}"
        policy = evaluated[(evaluated.part == part) & (evaluated.variant == variant)]
        for robots in sorted(set(policy.agents.astype(int)) - {int(TRAINED_ON_ONE_SIZE)}):
            at = policy[policy.agents == robots]["return_mean"].to_numpy(dtype=float)
            random = random_returns.get((part, robots), np.array([]))
            comparisons.append(_better(at, random, f"{embedding} at {robots} vs random"))
    if not comparisons:
        return []
    test = (
        "me-nn's and me-rbf's policies trained on 10 robots, on every other evaluated size: "
        "return - random's > 0"
    )
    return [_claim(part, "mean-embedding policies transfer across swarm sizes", test, comparisons)]
