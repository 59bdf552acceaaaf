"""Tasks: edge (graph building) and link (communication link): placement, reward, registry."""

from swarmcomm.tasks.edge import EdgeTask, edge_counts_from_pairs, edge_reward
from swarmcomm.tasks.link import LinkTask, link_length, link_reward, place_link_points
from swarmcomm.tasks.registry import TASKS, Task, get_task, register_task

__all__ = [
    "TASKS",
    "EdgeTask",
    "LinkTask",
    "Task",
    "edge_counts_from_pairs",
    "edge_reward",
    "get_task",
    "link_length",
    "link_reward",
    "place_link_points",
    "register_task",
]
