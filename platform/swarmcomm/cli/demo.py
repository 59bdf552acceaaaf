"""``platform demo``: a GIF of one episode, driven by random commands, a scripted controller
or a trained policy."""

import argparse
from collections.abc import Sequence
from pathlib import Path

from swarmcomm.cli.options import (
    LazyChoices,
    add_tracking_uri,
    controller_names,
    one_of,
    positive_int,
)
from swarmcomm.runs.paths import results_dir


def register(sub, tasks: Sequence[str], protocols: Sequence[str]) -> None:
    demo = sub.add_parser("demo", help="write a GIF of one episode to results/")
    demo.add_argument("--task", default="edge", **one_of(tasks, "TASK"))
    demo.add_argument("--protocol", **one_of(protocols, "PROTOCOL", "default: the task's own"))
    demo.add_argument("--history", type=positive_int, default=2, help="window length")
    demo.add_argument("--agents", type=int, default=10, help="robots in the arena")
    demo.add_argument("--seed", type=int, default=0, help="the episode's placement")
    demo.add_argument("--steps", type=positive_int, default=500, help="control steps (0.1 s each)")
    demo.add_argument("--every", type=positive_int, default=5, help="render every k-th step")
    demo.add_argument("--fps", type=positive_int, default=10, help="GIF frames per second")
    demo.add_argument("--size", type=positive_int, default=360, help="frame side in pixels")
    demo.add_argument("--out", default=None, help="GIF path (default: results/demo-*.gif)")
    demo.add_argument(
        "--checkpoint", metavar="PATH", help="a policy file: drive the robots with its mean actions"
    )
    demo.add_argument("--run", metavar="RUN_ID", help="a run's final policy, read from the store")
    add_tracking_uri(demo, help="with --run (default: results/mlflow.db)")
    demo.add_argument(
        "--controller",
        default="random",
        **one_of(
            LazyChoices(controller_names),
            "NAME",
            "without --checkpoint: smooth random commands, or a scripted controller "
            "(chain: the link task's chain builder)",
        ),
    )
    demo.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from swarmcomm.learn.play import play
    from swarmcomm.render import write_gif

    env, act, driver = demo_setup(args)
    episode = play(env, act, args.steps, render_every=args.every, size=args.size)
    name = f"{env.config.task}-{env.config.protocol}-seed{args.seed}"
    if args.checkpoint:
        name = f"{Path(args.checkpoint).stem}-seed{args.seed}"
    if args.run:
        name = f"{args.run[:8]}-seed{args.seed}"
    out = args.out or results_dir() / f"demo-{name}.gif"
    path = write_gif(episode.frames, Path(out), fps=args.fps)
    print(f"return over {args.steps} steps ({driver}): {episode.rewards[:, 0].sum():.1f}")
    print(path)
    return 0


def demo_setup(args: argparse.Namespace):
    """The demo's arena, its controller and the controller's name in words."""
    from swarmcomm.env import EnvConfig, SwarmEnv, make_env
    from swarmcomm.learn.play import mean_actions, smooth_random
    from swarmcomm.learn.scripted import SCRIPTED_CONTROLLERS
    from swarmcomm.tasks import get_task

    if args.checkpoint and args.run:
        raise ValueError("give --checkpoint PATH or --run RUN_ID, not both")
    if args.checkpoint or args.run:
        from swarmcomm.learn import load_policy
        from swarmcomm.runs.policies import load_policy_file
        from swarmcomm.runs.tracking import load_checkpoint, open_store

        if args.run:
            state = load_checkpoint(open_store(args.tracking_uri), args.run)
            config, policy = load_policy(state)
            source = f"run {args.run}"
        else:
            config, policy = load_policy_file(Path(args.checkpoint))
            source = Path(args.checkpoint).name
        env_config = config.env_config(n_envs=1, n_agents=args.agents, seed=args.seed)
        # The last frame of one episode shows its end, not the next episode's placement.
        env = SwarmEnv(env_config, auto_reset=args.steps > env_config.episode_steps)
        return env, mean_actions(policy), f"the policy's mean actions, {source}"
    env = make_env(
        args.task,
        args.protocol or get_task(args.task).default_protocol,
        args.history,
        n_agents=args.agents,
        seed=args.seed,
        auto_reset=args.steps > EnvConfig.episode_steps,
    )
    if args.controller and args.controller != "random":
        controller = SCRIPTED_CONTROLLERS[args.controller]
        return env, controller(env), f"the scripted controller {args.controller!r}"
    return env, smooth_random(args.seed), "random smooth wheel commands"
