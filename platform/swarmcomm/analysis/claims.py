"""The paper's claims (DESIGN.md, "The paper's comparison grid"), checked on final values.

Each check compares per-seed final values with bootstrap confidence intervals and returns
"supported", "not supported" or "inconclusive" with the statistic behind it. "As good as" and
"close to" mean: the 95 % CI of the difference stays within an equivalence margin of 10 % of
the reference's mean.
"""

from collections.abc import Callable
from dataclasses import dataclass

import pandas as pd

from swarmcomm.analysis.stats import compare

MARGIN = 0.10
SUPPORTED, NOT_SUPPORTED, INCONCLUSIVE = "supported", "not supported", "inconclusive"


@dataclass
class Claim:
    panel: str
    statement: str
    verdict: str
    evidence: str


def _values(finals: pd.DataFrame, part: str, variant: str):
    rows = finals[(finals.part == part) & (finals.variant == variant)]
    return rows["value"].to_numpy()


def _missing(a, b) -> tuple[str, str] | None:
    if len(a) == 0 or len(b) == 0:
        return INCONCLUSIVE, "no finished runs to compare"
    return None


def _better(a, b) -> tuple[str, str]:
    """Is a better than b?"""
    if missing := _missing(a, b):
        return missing
    c = compare(a, b)
    text = (
        f"diff {c['difference']:.1f} [{c['ci_low']:.1f}, {c['ci_high']:.1f}], "
        f"P(better) {c['p_better']:.2f}"
    )
    if c["ci_low"] > 0:
        return SUPPORTED, text
    if c["ci_high"] < 0:
        return NOT_SUPPORTED, text
    return INCONCLUSIVE, text


def _as_good(a, b) -> tuple[str, str]:
    """Is a at least as good as b, up to the margin?"""
    if missing := _missing(a, b):
        return missing
    c = compare(a, b)
    margin = MARGIN * abs(b.mean())
    text = (
        f"diff {c['difference']:.1f} [{c['ci_low']:.1f}, {c['ci_high']:.1f}], margin {margin:.1f}"
    )
    if c["ci_low"] >= -margin:
        return SUPPORTED, text
    if c["ci_high"] < -margin:
        return NOT_SUPPORTED, text
    return INCONCLUSIVE, text


def _all(results: list[tuple[str, str]]) -> tuple[str, str]:
    verdicts = [v for v, _ in results]
    verdict = (
        NOT_SUPPORTED
        if NOT_SUPPORTED in verdicts
        else INCONCLUSIVE
        if INCONCLUSIVE in verdicts
        else SUPPORTED
    )
    return verdict, "; ".join(t for _, t in results)


def check_claims(
    returns: pd.DataFrame, edges: pd.DataFrame | None = None, linked: pd.DataFrame | None = None
) -> list[Claim]:
    """Check the claims that the available parts allow.

    Args:
        returns: `final_values` of ``return_mean``; edges, linked: of ``edges`` / ``linked``.
    """
    claims = []
    parts = set(returns.part)
    if "edge-history" in parts:
        h2 = _values(returns, "edge-history", "h2")
        checks = [
            (r, f"vs {v}: {t}")
            for v in ("h4", "h8")
            for r, t in [_as_good(h2, _values(returns, "edge-history", v))]
        ]
        claims.append(Claim("edge-history", "history 2 is as good as 4 and 8", *_all(checks)))
    if "edge-obs" in parts:
        if edges is not None:
            results = []
            for variant in ("2d", "1d", "d", "b", "sensor"):
                e = _values(edges, "edge-obs", variant)
                ok = len(e) and e.mean() > 0 and e.min() > 0
                results.append(
                    (SUPPORTED if ok else NOT_SUPPORTED, f"{variant}: {e.mean():.2f} edges/step")
                )
            claims.append(Claim("edge-obs", "every protocol forms some edges", *_all(results)))
        d2 = _values(returns, "edge-obs", "2d")
        best = [
            (r, f"vs {v}: {t}")
            for v in ("1d", "d", "b", "sensor")
            for r, t in [_better(d2, _values(returns, "edge-obs", v))]
        ]
        claims.append(Claim("edge-obs", "2d is the best protocol", *_all(best)))
        claims.append(
            Claim(
                "edge-obs", "1d is close to 2d", *_as_good(_values(returns, "edge-obs", "1d"), d2)
            )
        )
    if "link-obs" in parts:
        if linked is not None:
            results = []
            for variant in ("sensor", "1d", "2d"):
                f = _values(linked, "link-obs", variant)
                results.append(
                    (
                        SUPPORTED if f.mean() < 0.5 else NOT_SUPPORTED,
                        f"{variant}: linked {f.mean():.0%} of steps",
                    )
                )
            claims.append(
                Claim(
                    "link-obs",
                    "without shortest paths the swarm struggles to link (linked < 50 % of steps)",
                    *_all(results),
                )
            )
        one, two = _values(returns, "link-obs", "1d"), _values(returns, "link-obs", "2d")
        claims.append(Claim("link-obs", "1d beats 2d", *_better(one, two)))
        sp = _values(returns, "link-obs", "2dsp")
        both = [
            (r, f"vs {v}: {t}")
            for v, other in (("1d", one), ("2d", two))
            for r, t in [_better(sp, other)]
        ]
        claims.append(Claim("link-obs", "2dsp beats 1d and 2d", *_all(both)))
    return claims


def paper_claims(finals_of: Callable[[str], pd.DataFrame | None]) -> list[Claim]:
    """`check_claims` with the metrics the paper's claims read, asked of ``finals_of``.

    Args:
        finals_of: a metric name -> its `final_values` frame (or None when not recorded).
    """
    return check_claims(finals_of("return_mean"), finals_of("edges"), finals_of("linked"))


def check_supplement_claims(returns: pd.DataFrame, part: str) -> list[Claim]:
    """The link claims a supplementary link sweep (2d vs 2dsp at other settings, say) can test:
    2dsp vs 2d/1d."""
    rows = returns[returns.part == part]
    variants = set(rows.variant)
    sp = _values(rows, part, "2dsp")
    return [
        Claim(part, f"2dsp beats {other}", *_better(sp, _values(rows, part, other)))
        for other in ("1d", "2d")
        if "2dsp" in variants and other in variants
    ]
