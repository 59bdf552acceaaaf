"""Drawing one arena of a `SwarmEnv` as an RGB frame, and episodes as GIFs (Pillow)."""

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from PIL import Image, ImageDraw
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from swarmcomm.sim.sensors import ir_readings
from swarmcomm.tasks.edge import EDGE_MAX, EDGE_MIN, TOO_CLOSE

if TYPE_CHECKING:
    from swarmcomm.env import SwarmEnv

BACKGROUND = (250, 250, 247)
WALL = (60, 60, 60)
ROBOT = (46, 139, 87)
HEADING = (255, 255, 255)
SHORT_BEAM = (255, 165, 0)
LONG_BEAM = (180, 180, 230)
RADIUS_RING = (200, 225, 205)
EDGE = (30, 144, 255)
TOO_CLOSE_EDGE = (220, 20, 60)
POINT = (220, 20, 60)
LINK = (255, 140, 0)


def render_arena(env: "SwarmEnv", env_index: int = 0, size: int = 480) -> np.ndarray:
    """Robots with headings, IR beams (to their hit points), communication radius rings, and
    the task's structure: edges in range (blue) and too-close pairs (red) for the edge task;
    the two points and the shortest established link (orange) for the link task.

    Returns:
        ``[size, size, 3]`` uint8.
    """
    cfg, spec = env.config, env.spec
    margin = 10
    scale = (size - 2 * margin) / cfg.arena_size

    def px(p: np.ndarray) -> tuple[float, float]:
        return (margin + p[0] * scale, size - margin - p[1] * scale)  # y up

    positions = env.positions[env_index]
    angles = env.angles[env_index]
    image = Image.new("RGB", (size, size), BACKGROUND)
    draw = ImageDraw.Draw(image)
    draw.rectangle([px((0, cfg.arena_size)), px((cfg.arena_size, 0))], outline=WALL, width=2)
    for p in positions:
        _circle(draw, px(p), cfg.radius * scale, outline=RADIUS_RING)
    _draw_beams(draw, px, positions, angles, cfg.arena_size, spec)
    if cfg.task == "edge":
        _draw_edges(draw, px, positions)
    if env.points is not None:
        _draw_link(draw, px, positions, env.points[env_index], cfg.radius)
        for point in env.points[env_index]:
            _circle(draw, px(point), 6, fill=POINT)
    for p, a in zip(positions, angles, strict=True):
        _circle(draw, px(p), spec.radius * scale, fill=ROBOT)
        tip = p + spec.radius * np.array([np.cos(a), np.sin(a)])
        draw.line([px(p), px(tip)], fill=HEADING, width=2)
    return np.asarray(image)


def _circle(draw: ImageDraw.ImageDraw, centre, r: float, fill=None, outline=None) -> None:
    x, y = centre
    draw.ellipse([x - r, y - r, x + r, y + r], fill=fill, outline=outline)


def _draw_beams(draw, px, positions, angles, arena_size, spec) -> None:
    readings = ir_readings(positions[None], angles[None], arena_size, spec)[0]
    n_short = len(spec.short_beam_angles_deg)
    for i, (p, a) in enumerate(zip(positions, angles, strict=True)):
        for k, (beam, reach) in enumerate(zip(spec.beam_angles, spec.beam_ranges, strict=True)):
            direction = np.array([np.cos(a + beam), np.sin(a + beam)])
            start = p + spec.radius * direction
            end = start + readings[i, k] * reach * direction
            draw.line([px(start), px(end)], fill=SHORT_BEAM if k < n_short else LONG_BEAM)


def _draw_edges(draw, px, positions) -> None:
    delta = positions[:, None] - positions[None]
    dist = np.linalg.norm(delta, axis=-1)
    i, j = np.triu_indices(len(positions), k=1)
    for a, b in zip(i, j, strict=True):
        d = dist[a, b]
        if EDGE_MIN <= d <= EDGE_MAX:
            draw.line([px(positions[a]), px(positions[b])], fill=EDGE, width=2)
        elif d <= TOO_CLOSE:
            draw.line([px(positions[a]), px(positions[b])], fill=TOO_CLOSE_EDGE, width=2)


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


def _draw_link(draw, px, positions, points, radius) -> None:
    chain = shortest_link(positions, points, radius)
    if chain:
        draw.line([px(v) for v in chain], fill=LINK, width=4)


def write_gif(frames: list[np.ndarray], path: Path, fps: int = 10) -> Path:
    """Save RGB frames ``[H, W, 3]`` as a looping GIF."""
    path.parent.mkdir(parents=True, exist_ok=True)
    images = [Image.fromarray(frame) for frame in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    return path
