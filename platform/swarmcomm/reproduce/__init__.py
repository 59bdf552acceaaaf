"""``platform reproduce``: a paper's grid trained, evaluated and written up in one command.

1. the grid's sweep (the paper's: edge-history + edge-obs + link-obs) at a budget and seeds;
2. the final policies of chosen cells (2d, 2dsp) run on other swarm sizes, next to random actions;
3. the panels (mean +/- std) exported as PNG and SVG, with curve and final-value CSVs;
4. the report's generated blocks (setup, final tables, claims, swarm sizes) rewritten.

Supplementary sweeps (``--supplement edge-obs-long``) are trained after the grid at their own
files' budget and seeds, and get their own figure, table and claims.

`spec` holds what is reproduced, as data (`PAPER`); `pipeline` the generic steps; `blocks` the
report's generated blocks; `run` the command, made of them. Reproducing another paper on this
platform is one more `ReportSpec`.
"""

from swarmcomm.reproduce.blocks import supplement_claims
from swarmcomm.reproduce.pipeline import Context, MissingEvaluation, Options
from swarmcomm.reproduce.run import reproduce
from swarmcomm.reproduce.spec import PAPER, ReportSpec

__all__ = [
    "PAPER",
    "Context",
    "MissingEvaluation",
    "Options",
    "ReportSpec",
    "reproduce",
    "supplement_claims",
]
