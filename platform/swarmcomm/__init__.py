"""swarmcomm: learning swarm behaviours with deep RL over local communication protocols."""

from swarmcomm.env import EnvConfig, SwarmEnv, make_env

__version__ = "0.1.0"
__all__ = ["EnvConfig", "SwarmEnv", "__version__", "make_env"]
