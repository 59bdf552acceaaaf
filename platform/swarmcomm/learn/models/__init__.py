"""The learner's networks: plain `torch.nn.Module`s, registered by name.

`registry` names the networks (the paper's `HistoryNet` and its variants, those of plugins);
`history` holds the paper's network; `mean_embedding` the follow-up's set networks; `policy`
the Gaussian policy over a network's outputs; `value` the value networks. Importing this
package does not import torch: the registry's built-in entries load their modules when a
network is built.
"""

from swarmcomm.learn.models.registry import (
    DEFAULT_NETWORK,
    NETWORKS,
    Network,
    NetworkOption,
    NetworkShape,
    build_network,
    check_fit,
    get_network,
    register_network,
)

__all__ = [
    "DEFAULT_NETWORK",
    "NETWORKS",
    "Network",
    "NetworkOption",
    "NetworkShape",
    "build_network",
    "check_fit",
    "get_network",
    "register_network",
]
