"""What a reproduction reports, as data: the paper's here (`PAPER`); another paper's is one more
`ReportSpec`, and `swarmcomm.reproduce.run` runs either."""

from collections.abc import Callable
from dataclasses import dataclass

import pandas as pd

from swarmcomm.analysis import check_supplement_claims, paper_claims
from swarmcomm.analysis.claims import RANDOM_EDGES, Claim

# metric name -> the per-seed final values of that metric (None when not recorded)
Finals = Callable[[str], pd.DataFrame | None]


@dataclass(frozen=True)
class ReportSpec:
    """A reproduction: which sweep is the grid, what of it is evaluated and which claims checked.

    Attributes:
        sweep: the grid's experiment file (its parts are the report's panels).
        size_cells: ``(part, variant)`` whose final policies are run on other swarm sizes.
        claims: the claims checked on the grid's final values.
        other_claims: claims for a part that is none of the grid's panels (a supplement).
        claims_at_margin: the claims with another equivalence margin (a share of the
            reference's mean), for the margin-sensitivity table; None: no such table.
        panels_at_other_settings: a supplement's part -> the grid's panel it trains at other
            settings (e.g. longer): that panel's claims are checked on it too.
        baselines: ``(name, part, metric)``: the claims read random commands' per-episode
            ``metric`` on ``part``'s arena as the final values of ``name``.
        baseline_episodes: episodes of those baselines.
        eval_seed: placements of every evaluation episode.
        ablation_episodes: each ablation run's mean actions on at least this many placements.
        appendices: files beside the report (paths relative to its folder) whose generated
            blocks are rewritten in place: a block lives in the main report unless one of them
            holds its markers.
        representations: supplements that compare representations (the follow-up's grid,
            variants ``REPRESENTATION-nSIZES``): each part's final table, every final policy on
            each of ``representation_sizes`` next to random commands, and the follow-up's
            claims (`swarmcomm.analysis.claims.representation_claims`).
        representation_sizes: the swarm sizes those policies are evaluated on.
        departure_sweeps: ablations whose block also says, per arm and seed, the first
            iteration where its training return differs from the baseline's same seed
            (`swarmcomm.analysis.stats.departures`): for arms that change no setting, only
            the floats (the kernel paths).
        weight_sharing: the archived record of `benchmarks/weight_sharing.py` (a path
            relative to the report's folder) for block ``weight-sharing``; None: no block.
        template: the report's text before its first generation.
    """

    sweep: str
    size_cells: tuple[tuple[str, str], ...]
    claims: Callable[[Finals], list[Claim]]
    other_claims: Callable[[pd.DataFrame, str], list[Claim]]
    claims_at_margin: Callable[[Finals, float], list[Claim]] | None = None
    panels_at_other_settings: tuple[tuple[str, str], ...] = ()
    baselines: tuple[tuple[str, str, str], ...] = ()
    baseline_episodes: int = 32
    eval_seed: int = 12345
    ablation_episodes: int = 20
    appendices: tuple[str, ...] = ()
    weight_sharing: str | None = None
    representations: tuple[str, ...] = ()
    representation_sizes: tuple[int, ...] = (5, 10, 20, 40, 100)
    departure_sweeps: tuple[str, ...] = ()
    template: str = "# Reproduction\n"


PAPER = ReportSpec(
    sweep="paper",
    size_cells=(("edge-obs", "2d"), ("link-obs", "2d"), ("link-obs", "2dsp")),
    claims=paper_claims,
    other_claims=check_supplement_claims,
    claims_at_margin=paper_claims,
    panels_at_other_settings=(("edge-obs-long", "edge-obs"), ("link-obs-r020", "link-obs")),
    baselines=((RANDOM_EDGES, "edge-obs", "edges"),),
    appendices=(
        "docs/reproduction/link-task.md",
        "docs/reproduction/rechecks.md",
        "docs/reproduction/mean-embeddings.md",
    ),
    weight_sharing="results/reference/benchmarks/weight-sharing.json",
    representations=("mean-embeddings",),
    departure_sweeps=("kernel-paths",),
    template=(
        "# Reproducing the paper\n\n"
        "Regenerate everything below with `platform reproduce` (see the commands in the README).\n"
    ),
)
