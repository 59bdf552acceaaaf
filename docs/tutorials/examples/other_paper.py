"""Another paper's report, as data: a `ReportSpec` run by the same pipeline as the paper's.

    platform reproduce --spec other_paper:SPEC --budget smoke --seeds 1 --report OTHER.md

The module is found in the working directory or on the Python path.
"""

from swarmcomm.analysis import check_supplement_claims
from swarmcomm.analysis.claims import Claim
from swarmcomm.reproduce import ReportSpec


def sensor_forms_no_edges(finals) -> list[Claim]:
    """The claim "IR sensors alone earn nothing": every sensor seed's final return <= 0.

    ``finals(metric)`` is a table of the grid's per-seed final values (columns ``part``,
    ``variant``, ``seed``, ``value``)."""
    returns = finals("return_mean")
    sensor = returns[returns.variant == "sensor"]["value"]
    verdict = "supported" if (sensor <= 0).all() else "not supported"
    return [Claim("smoke", "sensor alone earns nothing", verdict, f"{len(sensor)} seeds")]


SPEC = ReportSpec(
    sweep="smoke",  # the grid: experiments/smoke.toml (edge task, 2d and sensor)
    size_cells=(("smoke", "2d"),),  # final policies evaluated on other swarm sizes
    claims=sensor_forms_no_edges,
    other_claims=check_supplement_claims,
    template="# Another paper\n\nHand-written.\n",  # the report before its first generation
)
