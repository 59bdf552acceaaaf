"""Observation / communication protocols: sensor, d, b, 1d, 2d, 2dsp (a registry)."""

from swarmcomm.protocols.histograms import (
    bearing_bin,
    distance_bin,
    histogram_from_pairs,
    neighbor_histogram_2d,
    relative_bearing,
)
from swarmcomm.protocols.registry import (
    PROTOCOLS,
    HistogramConfig,
    Protocol,
    encode_path_length,
    get_protocol,
    register_protocol,
    shortest_paths,
)
from swarmcomm.protocols.shortest_paths import (
    shortest_path_lengths,
    shortest_path_partition,
    shortest_paths_from_pairs,
)

__all__ = [
    "PROTOCOLS",
    "HistogramConfig",
    "Protocol",
    "bearing_bin",
    "distance_bin",
    "encode_path_length",
    "get_protocol",
    "histogram_from_pairs",
    "neighbor_histogram_2d",
    "register_protocol",
    "relative_bearing",
    "shortest_path_lengths",
    "shortest_path_partition",
    "shortest_paths",
    "shortest_paths_from_pairs",
]
