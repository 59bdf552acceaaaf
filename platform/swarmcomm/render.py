"""Drawing one arena of a `SwarmEnv` as an RGB frame, and episodes as GIFs (Pillow)."""

from pathlib import Path
from typing import Protocol

import numpy as np
from PIL import Image, ImageDraw

from swarmcomm.sim.robot import RobotSpec
from swarmcomm.sim.sensors import ir_readings
from swarmcomm.tasks.registry import Color, Task

BACKGROUND = (250, 250, 247)
WALL = (60, 60, 60)
ROBOT = (46, 139, 87)
HEADING = (255, 255, 255)
SHORT_BEAM = (255, 165, 0)
LONG_BEAM = (180, 180, 230)
RADIUS_RING = (200, 225, 205)


class ArenaCanvas:
    """A square image of one arena; draws in metres (y up), as `swarmcomm.tasks.Canvas`."""

    def __init__(self, arena_size: float, size: int, margin: int = 10) -> None:
        self.arena_size, self.size, self.margin = arena_size, size, margin
        self.scale = (size - 2 * margin) / arena_size  # pixels per metre
        self.image = Image.new("RGB", (size, size), BACKGROUND)
        self._draw = ImageDraw.Draw(self.image)

    def px(self, p) -> tuple[float, float]:
        return (self.margin + p[0] * self.scale, self.size - self.margin - p[1] * self.scale)

    def line(self, vertices, color: Color, width: int = 2) -> None:
        self._draw.line([self.px(v) for v in vertices], fill=color, width=width)

    def disc(self, centre, radius: float, color: Color) -> None:
        self._ellipse(centre, radius, fill=color)

    def ring(self, centre, radius: float, color: Color) -> None:
        self._ellipse(centre, radius, outline=color)

    def walls(self) -> None:
        corners = [self.px((0, self.arena_size)), self.px((self.arena_size, 0))]
        self._draw.rectangle(corners, outline=WALL, width=2)

    def _ellipse(self, centre, radius: float, fill=None, outline=None) -> None:
        x, y = self.px(centre)
        r = radius * self.scale
        self._draw.ellipse([x - r, y - r, x + r, y + r], fill=fill, outline=outline)


class ArenaConfig(Protocol):
    arena_size: float  # m
    radius: float  # m, the communication radius


class DrawnEnv(Protocol):
    """What drawing needs of an environment (a `swarmcomm.env.SwarmEnv` after ``reset``)."""

    config: ArenaConfig
    spec: RobotSpec
    task: Task
    positions: np.ndarray  # [n_envs, n_agents, 2] m
    angles: np.ndarray  # [n_envs, n_agents] rad
    points: np.ndarray | None  # [n_envs, n_points, 2] m


def render_arena(env: DrawnEnv, env_index: int = 0, size: int = 480) -> np.ndarray:
    """Robots with headings, IR beams (to their hit points), communication radius rings, and
    what the task draws (`Task.draw`: e.g. the edge task's edges, the link task's points and link).

    Returns:
        ``[size, size, 3]`` uint8.
    """
    cfg, spec = env.config, env.spec
    positions = env.positions[env_index]
    angles = env.angles[env_index]
    points = None if env.points is None else env.points[env_index]
    canvas = ArenaCanvas(cfg.arena_size, size)
    canvas.walls()
    for p in positions:
        canvas.ring(p, cfg.radius, RADIUS_RING)
    _draw_beams(canvas, positions, angles, cfg.arena_size, spec)
    env.task.draw(canvas, positions, points, cfg.radius)
    for p, a in zip(positions, angles, strict=True):
        canvas.disc(p, spec.radius, ROBOT)
        canvas.line([p, p + spec.radius * np.array([np.cos(a), np.sin(a)])], HEADING)
    return np.asarray(canvas.image)


def _draw_beams(canvas: ArenaCanvas, positions, angles, arena_size, spec) -> None:
    readings = ir_readings(positions[None], angles[None], arena_size, spec)[0]
    n_short = len(spec.short_beam_angles_deg)
    for i, (p, a) in enumerate(zip(positions, angles, strict=True)):
        for k, (beam, reach) in enumerate(zip(spec.beam_angles, spec.beam_ranges, strict=True)):
            direction = np.array([np.cos(a + beam), np.sin(a + beam)])
            start = p + spec.radius * direction
            end = start + readings[i, k] * reach * direction
            canvas.line([start, end], SHORT_BEAM if k < n_short else LONG_BEAM, width=1)


def write_gif(frames: list[np.ndarray], path: Path, fps: int = 10) -> Path:
    """Save RGB frames ``[H, W, 3]`` as a looping GIF."""
    path.parent.mkdir(parents=True, exist_ok=True)
    images = [Image.fromarray(frame) for frame in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    return path
