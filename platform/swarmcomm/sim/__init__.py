"""The pymunk swarm: Colias-like robots in walled arenas, batched; IR sensors; neighbour pairs."""

from swarmcomm.sim.neighbors import Pairs, find_pairs
from swarmcomm.sim.placement import random_placement
from swarmcomm.sim.robot import COLIAS, RobotSpec
from swarmcomm.sim.sensors import ir_readings
from swarmcomm.sim.world import SwarmWorld

__all__ = [
    "COLIAS",
    "Pairs",
    "RobotSpec",
    "SwarmWorld",
    "find_pairs",
    "ir_readings",
    "random_placement",
]
