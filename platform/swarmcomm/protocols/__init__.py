"""Observation / communication protocols: sensor, d, b, 1d, 2d, 2dsp, each a module of its own,
registered by name (`swarmcomm.protocols.registry`); plugins add more through entry points."""

import importlib

from swarmcomm.protocols.histograms import (
    bearing_bin,
    distance_bin,
    histogram_from_pairs,
    neighbor_histogram_2d,
    relative_bearing,
)
from swarmcomm.protocols.path_lengths import (
    shortest_path_lengths,
    shortest_path_partition,
    shortest_paths_from_pairs,
)
from swarmcomm.protocols.registry import (
    PROTOCOLS,
    HistogramConfig,
    Protocol,
    SetLayout,
    available_protocols,
    get_protocol,
    protocol,
    register_protocol,
)
from swarmcomm.protocols.scene_features import (
    encode_path_length,
    neighbour_histogram,
    own_point_view,
    shortest_paths,
)

# The built-in protocols, in the paper's order (its Figure 3), then our departures; each module
# registers its protocol on import.
BUILTIN = (
    "sensor",  # sensor
    "distance",  # d
    "bearing",  # b
    "independent",  # 1d
    "joint",  # 2d
    "shortest_path",  # 2dsp
    "shortest_path_count",  # 2dsp-count
    "shortest_path_nopath",  # 2dsp-nopath
    "neighbour_sets",  # set, set-sp, set-point: the follow-up's mean-embedding inputs
    "joint_point",  # 2d-point: 2d and the own view of a point (the pursuit task's evader)
)
for _module in BUILTIN:
    importlib.import_module(f"swarmcomm.protocols.{_module}")

__all__ = [
    "PROTOCOLS",
    "HistogramConfig",
    "Protocol",
    "SetLayout",
    "available_protocols",
    "bearing_bin",
    "distance_bin",
    "encode_path_length",
    "get_protocol",
    "histogram_from_pairs",
    "neighbor_histogram_2d",
    "neighbour_histogram",
    "own_point_view",
    "protocol",
    "register_protocol",
    "relative_bearing",
    "shortest_path_lengths",
    "shortest_path_partition",
    "shortest_paths",
    "shortest_paths_from_pairs",
]
