"""Tasks: edge (graph building), link (communication link), the follow-up's rendezvous and pursuit,
each a module of its own, registered by name (`swarmcomm.tasks.registry`); plugins add more
through entry points."""

from swarmcomm.tasks.edge import EdgeTask, edge_counts_from_pairs, edge_reward  # noqa: E402, I001
from swarmcomm.tasks.link import (  # noqa: E402
    LinkTask,
    link_quality,
    link_reward,
    place_link_points,
    shortest_link,
)
from swarmcomm.tasks.pursuit import PursuitTask, evader_directions, pursuit_reward  # noqa: E402
from swarmcomm.tasks.rendezvous import RendezvousTask, rendezvous_reward  # noqa: E402
from swarmcomm.tasks.registry import (
    TASKS,
    Canvas,
    Metric,
    Task,
    TaskBase,
    all_metrics,
    available_tasks,
    get_task,
    metric_names,
    register_task,
)

__all__ = [
    "TASKS",
    "Canvas",
    "EdgeTask",
    "LinkTask",
    "Metric",
    "Task",
    "TaskBase",
    "all_metrics",
    "available_tasks",
    "edge_counts_from_pairs",
    "edge_reward",
    "get_task",
    "link_quality",
    "link_reward",
    "metric_names",
    "place_link_points",
    "PursuitTask",
    "evader_directions",
    "pursuit_reward",
    "register_task",
    "RendezvousTask",
    "rendezvous_reward",
    "shortest_link",
]
