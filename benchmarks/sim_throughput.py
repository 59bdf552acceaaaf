"""Throughput of `SwarmEnv.step` (physics + sensors + observation + reward, no policy).

Prints agent-steps per second (robots x control steps per wall-clock second) for every task x
protocol at several ``n_envs``, then for 100 and 1000 robots in larger arenas at the paper's
density (10 robots per square metre). One process, one thread.

    python benchmarks/sim_throughput.py [--steps 100] [--repeats 3] [--n-envs 1 16 64 256 1024]
                                        [--profile] [--json]

``--json`` measures only edge/2d and link/2dsp (radius 0.24 m) at 16 arenas (the training batch)
and 256 (or at ``--n-envs``), and prints one line of seconds per 1,000 robot-steps, as
`versus.py` reads it.
"""

import argparse
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import cProfile  # noqa: E402
import json  # noqa: E402
import pstats  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from swarmcomm import make_env  # noqa: E402
from swarmcomm.protocols import PROTOCOLS  # noqa: E402

PAPER_DENSITY = 10.0  # robots per square metre (10 robots in 1 m x 1 m)


def combos() -> list[tuple[str, str]]:
    edge = [("edge", p) for p in PROTOCOLS if not PROTOCOLS[p].needs_points]
    return edge + [("link", p) for p in PROTOCOLS]


def measure(
    task: str, protocol: str, n_envs: int, n_agents: int, steps: int, repeats: int, **params
) -> float:
    """Best agent-steps/s of ``repeats`` runs of ``steps`` control steps, after a warm-up.

    Actions are random and change every 10 steps, so robots roam, meet and hit walls.
    """
    arena = float(np.sqrt(n_agents / PAPER_DENSITY))
    env = make_env(task, protocol, 2, n_agents=n_agents, n_envs=n_envs, arena_size=arena, **params)
    env.reset()
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(8, n_envs, n_agents, 2)).astype(np.float32)
    for t in range(10):
        env.step(actions[t // 10 % 8])
    best = 0.0
    for _ in range(repeats):
        start = time.perf_counter()
        for t in range(steps):
            env.step(actions[t // 10 % 8])
        best = max(best, steps * n_envs * n_agents / (time.perf_counter() - start))
    return best


def time_split(task: str, protocol: str, n_envs: int, steps: int) -> dict[str, float]:
    """Seconds per control step spent in physics, observation and reward."""
    env = make_env(task, protocol, 2, n_envs=n_envs)
    env.reset()
    actions = np.random.default_rng(0).uniform(-1, 1, size=(n_envs, 10, 2))
    parts = {"physics": 0.0, "observation": 0.0, "reward": 0.0}
    for _ in range(steps):
        t0 = time.perf_counter()
        env.world.step(actions)
        t1 = time.perf_counter()
        env._observe()
        t2 = time.perf_counter()
        env.task.reward(env.scene, env.config.radius)
        t3 = time.perf_counter()
        parts["physics"] += t1 - t0
        parts["observation"] += t2 - t1
        parts["reward"] += t3 - t2
    return {name: total / steps for name, total in parts.items()}


def profile(task: str, protocol: str, n_envs: int, steps: int) -> None:
    env = make_env(task, protocol, 2, n_envs=n_envs)
    env.reset()
    actions = np.random.default_rng(0).uniform(-1, 1, size=(n_envs, 10, 2))
    profiler = cProfile.Profile()
    profiler.enable()
    for _ in range(steps):
        env.step(actions)
    profiler.disable()
    print(f"\nprofile: {task}/{protocol}, n_envs={n_envs}, {steps} steps (tottime)")
    pstats.Stats(profiler).sort_stats("tottime").print_stats(12)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=3, help="best of this many runs")
    parser.add_argument("--n-envs", type=int, nargs="+", help="default 1 16 64 256 1024")
    parser.add_argument("--profile", action="store_true", help="profile edge/2d at 256 arenas")
    parser.add_argument("--json", action="store_true", help="edge/2d and link/2dsp as JSON")
    args = parser.parse_args()
    if args.json:
        figures = {}
        for task, protocol, params in (("edge", "2d", {}), ("link", "2dsp", {"radius": 0.24})):
            for n_envs in args.n_envs or (16, 256):
                rate = measure(task, protocol, n_envs, 10, args.steps, args.repeats, **params)
                figures[f"{task}/{protocol} n_envs={n_envs}"] = 1000 / rate
        print(json.dumps(figures))
        return

    n_envs_list = args.n_envs or [1, 16, 64, 256, 1024]
    print("agent-steps/s, 10 robots per arena, 1 m x 1 m")
    header = f"{'task':5s} {'protocol':8s}" + "".join(f"{f'n_envs={n}':>14s}" for n in n_envs_list)
    print(header)
    for task, protocol in combos():
        row = [measure(task, protocol, n, 10, args.steps, args.repeats) for n in n_envs_list]
        print(f"{task:5s} {protocol:8s}" + "".join(f"{r:14,.0f}" for r in row))

    print("\nlarge swarms, one arena at the same density (agent-steps/s)")
    for n_agents in (100, 1000):
        side = np.sqrt(n_agents / PAPER_DENSITY)
        for task, protocol in (("edge", "2d"), ("link", "2dsp")):
            rate = measure(task, protocol, 1, n_agents, max(10, args.steps // 5), args.repeats)
            print(f"{n_agents:5d} robots, {side:.1f} m arena, {task}/{protocol}: {rate:12,.0f}")

    print("\nedge/2d: physics sub-steps per 0.1 s control step vs speed (default 5)")
    for n_envs in (64, 256):
        for substeps in (2, 3, 4, 5, 10):
            rate = measure("edge", "2d", n_envs, 10, args.steps, args.repeats, substeps=substeps)
            print(f"n_envs={n_envs:4d} substeps={substeps:2d}: {rate:12,.0f}")

    print("\nedge/2d: where a control step's time goes (ms per step)")
    for n_envs in (64, 256):
        split = time_split("edge", "2d", n_envs, args.steps)
        total = sum(split.values())
        shares = ", ".join(f"{k} {v * 1e3:.2f} ({v / total:.0%})" for k, v in split.items())
        print(f"n_envs={n_envs:4d}: {shares}")
    if args.profile:
        profile("edge", "2d", 256, args.steps)


if __name__ == "__main__":
    main()
