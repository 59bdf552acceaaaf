"""Task 2, establishing a communication link (paper, Section 4.2).

Two points more than 0.75 m apart must be joined by a chain of robots whose hops (point-robot and
robot-robot) are at most the communication radius. Reward ``d_opt / d_sp`` when linked (straight
distance over the length of the shortest chain), else 0.
"""

import numpy as np
from numba import njit
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from swarmcomm.protocols.path_lengths import shortest_path_lengths
from swarmcomm.protocols.scene_features import shortest_paths
from swarmcomm.sim.scene import Scene
from swarmcomm.tasks.registry import Canvas, Metric, TaskBase, register_task

MIN_SEPARATION = 0.75  # m, the points are farther apart than this
MAX_TRIES = 10_000
POINT_COLOR = (220, 20, 60)
LINK_COLOR = (255, 140, 0)
POINT_RADIUS = 0.012  # m, as drawn


def place_link_points(
    rng: np.random.Generator, n_envs: int, arena_size: float, min_separation: float = MIN_SEPARATION
) -> np.ndarray:
    """Two points uniform in the arena, more than ``min_separation`` apart: ``[n_envs, 2, 2]``."""
    if min_separation >= arena_size * np.sqrt(2):
        raise ValueError(f"min_separation={min_separation} m does not fit a {arena_size} m arena")
    points = np.zeros((n_envs, 2, 2))
    todo = np.arange(n_envs)
    for _ in range(MAX_TRIES):
        candidate = rng.uniform(0.0, arena_size, size=(len(todo), 2, 2))
        ok = np.linalg.norm(candidate[:, 0] - candidate[:, 1], axis=-1) > min_separation
        points[todo[ok]] = candidate[ok]
        todo = todo[~ok]
        if len(todo) == 0:
            return points
    raise RuntimeError("could not place link points")


def link_quality(
    lengths: np.ndarray, point_distances: np.ndarray, points: np.ndarray, radius: float
) -> tuple[np.ndarray, np.ndarray]:
    """The reward of each arena and the length of its shortest chain of robots.

    Args:
        lengths: shortest paths ``[E, N, 2]`` of each robot to each point (metres, inf: none).
        point_distances: ``[E, N, 2]`` robot-to-point distances.
        points: ``[E, 2, 2]``; radius: longest hop (m).
    Returns:
        ``d_opt / d_sp`` ``[E]`` (0 when unlinked) and ``d_sp`` ``[E]`` in metres, the chain
        from point 0 to point 1 (inf when the points are not linked).
    """
    n_envs = len(points)
    quality, d_sp = np.empty(n_envs), np.empty(n_envs)
    _link_quality(
        np.ascontiguousarray(lengths, dtype=np.float64),
        np.ascontiguousarray(point_distances, dtype=np.float64),
        np.ascontiguousarray(points, dtype=np.float64),
        radius,
        quality,
        d_sp,
    )
    return quality, d_sp


@njit(cache=True)
def _link_quality(lengths, point_distances, points, radius, quality, d_sp):
    """`link_quality` arena by arena: the chain is a robot's path to point 0 plus its last hop
    to point 1 (within ``radius``), the shortest over the robots."""
    for e in range(len(points)):
        shortest = np.inf
        for a in range(lengths.shape[1]):
            last_hop = point_distances[e, a, 1]
            if last_hop <= radius:
                shortest = min(shortest, lengths[e, a, 0] + last_hop)
        dx = points[e, 0, 0] - points[e, 1, 0]
        dy = points[e, 0, 1] - points[e, 1, 1]
        d_opt = np.sqrt(dx * dx + dy * dy)
        d_sp[e] = shortest
        quality[e] = d_opt / shortest if shortest < np.inf else 0.0


def link_reward(positions: np.ndarray, points: np.ndarray, radius: float) -> np.ndarray:
    """``d_opt / d_sp`` when a chain of robots links the two points, else 0.

    Args:
        positions: ``[..., N, 2]`` metres; points: ``[..., 2, 2]`` metres; radius: longest hop (m).
    Returns:
        ``[...]`` float64 in [0, 1].
    """
    positions = np.asarray(positions, dtype=np.float64)
    points = np.asarray(points, dtype=np.float64)
    batch, n_agents = positions.shape[:-2], positions.shape[-2]
    lengths = shortest_path_lengths(positions, points, radius).reshape(-1, n_agents, 2)
    distances = np.linalg.norm(points[..., None, :, :] - positions[..., :, None, :], axis=-1)
    flat_points = points.reshape(-1, 2, 2)
    quality, _ = link_quality(lengths, distances.reshape(-1, n_agents, 2), flat_points, radius)
    return quality.reshape(batch)


def shortest_link(positions: np.ndarray, points: np.ndarray, radius: float) -> list[np.ndarray]:
    """Vertices of the shortest chain point 0 -> robots -> point 1 (empty when unlinked).

    Args:
        positions: ``[N, 2]``; points: ``[2, 2]``; radius: longest hop, metres.
    """
    nodes = np.concatenate([positions, points])  # robots, then the two points
    dist = np.linalg.norm(nodes[:, None] - nodes[None], axis=-1)
    n = len(positions)
    usable = (dist <= radius) & (dist > 0)
    usable[n, n + 1] = usable[n + 1, n] = False  # the points talk only through robots
    rows, cols = np.nonzero(usable)
    graph = coo_matrix((dist[rows, cols], (rows, cols)), shape=dist.shape).tocsr()
    lengths, predecessors = dijkstra(graph, indices=n, return_predecessors=True)
    if not np.isfinite(lengths[n + 1]):
        return []
    chain, node = [], n + 1
    while node >= 0:
        chain.append(nodes[node])
        node = predecessors[node]
    return chain[::-1]


@register_task
class LinkTask(TaskBase):
    """Reward and metrics of the link task; two points of interest per arena."""

    name = "link"
    description = "link two points > 0.75 m apart with a robot chain: reward d_opt / d_sp"
    n_points = 2
    min_cutoff = 0.0  # m; the reward uses the communication radius
    metrics = (
        Metric("linked", "fraction of steps with the two points linked", True, "{:.0%}"),
        Metric(
            "link_quality", "d_opt / d_sp while linked, 0 otherwise", True, "{:.2f}", "link quality"
        ),
    )
    default_protocol = "2dsp"
    fulfilled_rule = "a chain of robots links the two points"

    def place_points(self, rng: np.random.Generator, n_envs: int, arena_size: float) -> np.ndarray:
        return place_link_points(rng, n_envs, arena_size)

    def reward(self, scene: Scene, radius: float) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Reward ``[n_envs]`` and per-step metrics ``{name: [n_envs]}``."""
        lengths = shortest_paths(scene, radius).reshape(scene.n_envs, scene.n_agents, -1)
        quality, d_sp = link_quality(lengths, scene.point_distances(), scene.points, radius)
        return quality, {"linked": np.isfinite(d_sp).astype(np.float64), "link_quality": quality}

    def fulfilled(self, scene: Scene, radius: float) -> np.ndarray:
        """``[n_envs]`` bool: the two points are linked (`fulfilled_rule`)."""
        return self.reward(scene, radius)[1]["linked"] > 0

    def draw(
        self, canvas: Canvas, positions: np.ndarray, points: np.ndarray | None, radius: float
    ) -> None:
        """The shortest established link in orange, the two points in red."""
        chain = shortest_link(positions, points, radius)
        if chain:
            canvas.line(chain, LINK_COLOR, width=4)
        for point in points:
            canvas.disc(point, POINT_RADIUS, POINT_COLOR)
