"""swarmcomm: learning swarm behaviours with deep RL over local communication protocols.

The environment's names are imported on first use, so that ``platform --help`` and the
modules that only read the store do not load the simulator (numba, scipy)."""

import importlib

__version__ = "0.1.0"
__all__ = ["EnvConfig", "SwarmEnv", "__version__", "make_env"]

_LAZY = {"EnvConfig": "swarmcomm.env", "SwarmEnv": "swarmcomm.env", "make_env": "swarmcomm.env"}


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'swarmcomm' has no attribute {name!r}")
