"""The claims' statistics: Welch's tests against scipy, Holm against a hand computation, and the
verdicts a family of claims gets."""

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from swarmcomm.analysis.claims import (
    RANDOM_EDGES,
    check_claims,
    holm,
    margin_sensitivity,
    paper_claims,
    representation_claims,
    representation_of,
    welch,
)

SPREAD = np.array([-3.0, -2.0, -1.0, 0.0, 0.5, 1.0, 2.0, 3.0])


def finals(part: str, variants: dict[str, np.ndarray]) -> pd.DataFrame:
    return pd.DataFrame(
        [
            {"part": part, "variant": v, "seed": s, "run_id": f"{v}{s}", "value": float(x)}
            for v, values in variants.items()
            for s, x in enumerate(values)
        ]
    )


def test_welch_is_scipys_one_sided_test_and_its_interval():
    rng = np.random.default_rng(0)
    a, b = rng.normal(1.0, 1.0, 8), rng.normal(0.0, 2.0, 6)
    c = welch(a, b)
    assert c.p == pytest.approx(stats.ttest_ind(a, b, equal_var=False, alternative="greater")[1])
    assert c.p_opposite == pytest.approx(1 - c.p)
    low, high = stats.ttest_ind(a, b, equal_var=False).confidence_interval(0.95)
    assert (c.ci_low, c.ci_high) == (pytest.approx(low), pytest.approx(high))
    shifted = welch(a, b, bound=-0.5)  # mean(a) - mean(b) > -0.5 is the same test on a + 0.5
    assert shifted.p == pytest.approx(welch(a + 0.5, b).p)
    one_sample = welch(a, 0.25)
    assert one_sample.p == pytest.approx(stats.ttest_1samp(a, 0.25, alternative="greater")[1])


def test_holm_by_hand():
    # sorted 0.01, 0.03, 0.04: x3 = 0.03; x2 = 0.06; x1 = 0.04 -> kept at the running max 0.06
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert holm([0.2, float("nan")])[0] == 0.2
    assert holm([0.6, 0.6, 0.6]) == [1.0, 1.0, 1.0]


def link_panel(one_over_two: float) -> pd.DataFrame:
    return finals(
        "link-obs",
        {
            "sensor": 100 + SPREAD,
            "1d": 100 + one_over_two + SPREAD,
            "2d": 100 + SPREAD[::-1],
            "2dsp": 300 + SPREAD,
        },
    )


def test_holm_takes_back_a_claim_that_passes_alone_but_not_in_its_family():
    """1d vs 2d at p of about 0.03 is supported alone; with a second claim at about 0.03 in the
    family neither survives the correction."""
    returns = link_panel(2.0)
    [alone] = [c for c in check_claims(returns) if c.statement == "1d beats 2d"]
    assert 0.02 < alone.p < 0.05 and alone.verdict == "supported"
    # the same comparison twice (as two panels) is a family of two claims at that p
    two = pd.concat([returns, returns.assign(part="link-obs-2")])
    claims = check_claims(two, panels={"link-obs": "link-obs", "link-obs-2": "link-obs"})
    pair = [c for c in claims if c.statement == "1d beats 2d"]
    assert [c.verdict for c in pair] == ["inconclusive", "inconclusive"]
    assert all(c.p_holm == pytest.approx(min(1, 2 * alone.p)) for c in pair)
    assert all(c.verdict == "supported" for c in claims if c.statement.startswith("2dsp"))


def test_an_equivalence_that_holds_says_when_the_longer_history_is_still_better():
    returns = finals(
        "edge-history", {"h2": 1000 + SPREAD, "h4": 1030 + SPREAD, "h8": 1000 + SPREAD}
    )
    [claim] = check_claims(returns)
    assert claim.verdict == "supported"  # within 10 % of h4 and of h8
    assert claim.note.startswith("h4 higher than h2 by 30.0 [")
    assert "h8" not in claim.note


def test_forms_edges_is_tested_against_random_commands():
    edges = finals("edge-obs", {v: 5 + SPREAD / 10 for v in ("2d", "1d", "d", "b")})
    edges = pd.concat([edges, finals("edge-obs", {"sensor": 0.5 + SPREAD / 10})])
    returns = finals("edge-obs", {v: 1000 + SPREAD for v in ("2d", "1d", "d", "b", "sensor")})

    def verdict(random_edges):
        random = None if random_edges is None else pd.DataFrame({"value": random_edges})
        frames = {"return_mean": returns, "edges": edges, RANDOM_EDGES: random}
        [claim] = [c for c in paper_claims(frames.get) if c.statement.startswith("every")]
        return claim.verdict

    assert verdict(0.1 + SPREAD / 20) == "supported"  # sensor's 0.5 is above random's 0.1
    assert verdict(0.5 + SPREAD / 10) != "supported"  # sensor no better than random
    assert verdict(None) == "inconclusive"  # no baseline, no test


def test_the_margin_table_shows_where_a_verdict_flips():
    two = 1000.0 + SPREAD
    returns = finals("edge-obs", {"2d": two, "1d": 0.92 * two})
    table = margin_sensitivity(lambda margin: check_claims(returns, margin=margin))
    row = table.set_index("claim").loc["edge-obs: 1d is close to 2d"]
    assert row["5%"].startswith("not supported")
    assert row["10%"].startswith("supported") and row["20%"].startswith("supported")


SEEDS3 = np.array([-1.0, 0.0, 1.0])


def evaluations(part: str, rows: dict[tuple[str, int], np.ndarray]) -> pd.DataFrame:
    return pd.DataFrame(
        [
            {"part": part, "variant": v, "seed": s, "agents": float(n), "return_mean": float(x)}
            for (v, n), values in rows.items()
            for s, x in enumerate(values)
        ]
    )


def test_a_representation_grids_variants_name_the_representation_and_the_sizes():
    assert representation_of("me-nn-n10") == ("me-nn", "10")
    assert representation_of("concat-k-n5-40") == ("concat-k", "5-40")
    assert representation_of("2dsp-n5-40") == ("2dsp", "5-40")


def test_the_follow_ups_claims_are_decided_per_task_and_training_sizes():
    returns = finals(
        "edge",
        {
            "2d-n10": 100 + SEEDS3,
            "me-nn-n10": 200 + SEEDS3,  # best on 10 robots
            "me-rbf-n10": 150 + SEEDS3,
            "concat-k-n10": 120 + SEEDS3,
            "2d-n5-40": 300 + SEEDS3,  # the histogram beats me-nn on the mixed sizes
            "me-nn-n5-40": 200 + SEEDS3,
            "me-rbf-n5-40": 100 + SEEDS3,
            "concat-k-n5-40": 100 + SEEDS3,
        },
    )
    sizes = (5, 10, 20)
    evaluated = evaluations(
        "edge",
        {(v, n): 50.0 * n + SEEDS3 for v in ("me-nn-n10", "me-rbf-n10") for n in sizes},
    )
    random = {("edge", n): 10.0 * n + SPREAD for n in sizes}
    claims = {c.statement: c for c in representation_claims(returns, evaluated, random, ("edge",))}
    best10 = claims["neural-network features are best (trained on 10 robots)"]
    assert best10.verdict == "supported"
    assert best10.evidence.count("vs ") == 3  # me-nn against 2d, me-rbf, concat-k
    assert claims["neural-network features are best (trained on 5-40 robots)"].verdict == (
        "not supported"
    )
    transfer = claims["mean-embedding policies transfer across swarm sizes"]
    assert transfer.verdict == "supported"
    assert "me-nn at 5 vs random" in transfer.evidence and "at 10" not in transfer.evidence
    # a policy that loses to random commands on one size does not transfer
    worse = evaluated.assign(
        return_mean=np.where(evaluated.agents == 20, 0.0, evaluated.return_mean)
    )
    claims = representation_claims(returns, worse, random, ("edge",))
    assert claims[-1].verdict == "not supported"
