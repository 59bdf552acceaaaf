"""The ``platform`` command."""

import argparse
import os
import sys
from pathlib import Path

import numpy as np

from swarmcomm.env import make_env
from swarmcomm.protocols import PROTOCOLS
from swarmcomm.render import write_gif
from swarmcomm.tasks import TASKS


def results_dir() -> Path:
    """The local results store: ``$SWARMCOMM_RESULTS`` or ``./results``."""
    return Path(os.environ.get("SWARMCOMM_RESULTS", "results"))


def smooth_random_actions(
    rng: np.random.Generator, shape: tuple[int, ...], previous: np.ndarray, persistence: float = 0.9
) -> np.ndarray:
    """Random wheel commands that change smoothly (an AR(1) process in [-1, 1])."""
    noise = rng.normal(0.0, 0.5, size=shape)
    return np.clip(persistence * previous + (1 - persistence) * 3.0 * noise, -1.0, 1.0)


def cmd_demo(args: argparse.Namespace) -> int:
    env = make_env(args.task, args.protocol, args.history, n_agents=args.agents, seed=args.seed)
    env.reset()
    rng = np.random.default_rng(args.seed)
    actions = np.zeros((1, env.n_agents, env.act_dim))
    frames = [env.render(size=args.size)]
    total = 0.0
    for step in range(1, args.steps + 1):
        actions = smooth_random_actions(rng, actions.shape, actions)
        _, reward, _, _ = env.step(actions)
        total += float(reward[0])
        if step % args.every == 0:
            frames.append(env.render(size=args.size))
    out = args.out or results_dir() / f"demo-{args.task}-{args.protocol}-seed{args.seed}.gif"
    path = write_gif(frames, Path(out), fps=args.fps)
    print(f"return over {args.steps} steps (random smooth wheel commands): {total:.1f}")
    print(path)
    return 0


def cmd_list(args: argparse.Namespace) -> int:
    print("tasks:")
    for name, task in TASKS.items():
        print(f"  {name:8s} {task.description}")
    print("protocols:")
    for name, protocol in PROTOCOLS.items():
        print(f"  {name:8s} {protocol.description}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="platform", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    demo = sub.add_parser("demo", help="write a GIF of one episode to results/")
    demo.add_argument("--task", default="edge", choices=sorted(TASKS))
    demo.add_argument("--protocol", default="2d", choices=list(PROTOCOLS))
    demo.add_argument("--history", type=int, default=2)
    demo.add_argument("--agents", type=int, default=10)
    demo.add_argument("--seed", type=int, default=0)
    demo.add_argument("--steps", type=int, default=500, help="control steps (0.1 s each)")
    demo.add_argument("--every", type=int, default=5, help="render every k-th step")
    demo.add_argument("--fps", type=int, default=10)
    demo.add_argument("--size", type=int, default=360, help="frame side in pixels")
    demo.add_argument("--out", default=None, help="GIF path (default: results/demo-*.gif)")
    demo.set_defaults(func=cmd_demo)

    listing = sub.add_parser("list", help="show the tasks and protocols")
    listing.set_defaults(func=cmd_list)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    for name in ("steps", "every", "fps", "size", "agents", "history"):
        if getattr(args, name, 1) < 1:
            parser.error(f"--{name} must be >= 1")
    try:
        return args.func(args)
    except ValueError as error:
        print(f"platform {args.command}: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
