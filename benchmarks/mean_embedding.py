"""The mean-embedding policy's cost: an iteration of ``me-nn`` against the paper's network, and
evaluation at 100 robots.

    python benchmarks/mean_embedding.py [--rounds 5] [--agents 100] [--episodes 4]

1. Training, edge task, 10 robots, the default batch (16 episodes of 500 steps), one thread:
   the paper's network on 2d (the fast path) and ``me-nn`` on the ``set`` protocol (autograd),
   iteration by iteration in turn in one process, so that both see the same machine; each
   round's ratio (me-nn / paper), and the median over rounds, with the parts (collection,
   update). Then the floating-point operations of one update's matrix products for each
   (torch's counter): their ratio is what the time ratio comes to where both run their
   products equally fast, the floor of the ratio without a smaller network.
2. Evaluation with mean actions at ``--agents`` robots (fresh processes, one per network): the
   time per control step of ``--episodes`` arenas and the process's peak resident memory.
"""

import argparse
import multiprocessing
import os
import resource
import statistics
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import torch  # noqa: E402

from swarmcomm.learn import TrainConfig, Trainer  # noqa: E402
from train_iteration import MatrixFlops  # noqa: E402

PAPER = {"task": "edge", "protocol": "2d", "network": "history"}
MEAN_EMBEDDING = {"task": "edge", "protocol": "set", "network": "me-nn"}


def timed_iteration(trainer: Trainer) -> tuple[float, float]:
    """Seconds of one iteration's collection and update."""
    start = time.perf_counter()
    rollouts = trainer.collect()
    collected = time.perf_counter()
    trainer.update(rollouts)
    trainer.iteration += 1
    return collected - start, time.perf_counter() - collected


def training(rounds: int) -> None:
    torch.set_num_threads(1)
    paper, embedding = Trainer(TrainConfig(**PAPER)), Trainer(TrainConfig(**MEAN_EMBEDDING))
    for trainer in (paper, embedding):  # warm-up: compiled kernels, first allocations
        timed_iteration(trainer)
    ratios = []
    print(f"{'round':>5} {'paper s (collect+update)':>26} {'me-nn s (collect+update)':>26} ratio")
    for r in range(rounds):
        a, b = timed_iteration(paper), timed_iteration(embedding)
        ratios.append(sum(b) / sum(a))
        print(
            f"{r + 1:>5} {sum(a):>8.2f} ({a[0]:.2f} + {a[1]:.2f})      "
            f"{sum(b):>8.2f} ({b[0]:.2f} + {b[1]:.2f})      {ratios[-1]:.2f}"
        )
    print(f"me-nn / paper, median over {rounds} rounds: {statistics.median(ratios):.2f}x")
    print(f"update backends: paper {paper.backend.name}, me-nn {embedding.backend.name}")
    paper_flops, embedding_flops = update_flops(paper), update_flops(embedding)
    print(
        f"matrix products in one update: paper {paper_flops / 1e9:.1f} GFLOP, me-nn "
        f"{embedding_flops / 1e9:.1f} GFLOP ({embedding_flops / paper_flops:.2f}x; the paper "
        "network's products on its histograms' non-zero entries are not counted)"
    )


def update_flops(trainer: Trainer) -> float:
    """The floating-point operations of one update's matrix products (`MatrixFlops`)."""
    rollouts = trainer.collect()
    with MatrixFlops() as counter:
        trainer.update(rollouts)
    trainer.iteration += 1
    return float(counter.total)


def evaluation(settings: dict, agents: int, episodes: int, queue) -> None:
    """In a fresh process: the mean actions of an untrained policy (the cost is the network's
    and the simulation's, not the weights') at ``agents`` robots; seconds per control step
    and the peak resident memory."""
    from swarmcomm.env import SwarmEnv
    from swarmcomm.learn.play import mean_actions
    from swarmcomm.learn.trainer import build_networks

    torch.set_num_threads(1)
    config = TrainConfig(**settings, n_agents=agents)
    env = SwarmEnv(config.env_config(n_envs=episodes, n_agents=agents))
    policy, _ = build_networks(config, env)
    act, obs = mean_actions(policy), env.reset()
    steps = 50
    obs, *_ = env.step(act(obs))  # warm-up (compiles the kernels: the process's peak)
    before = resident_mb()
    start = time.perf_counter()
    for _ in range(steps):
        obs, *_ = env.step(act(obs))
    seconds = (time.perf_counter() - start) / steps
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    queue.put((seconds, before, resident_mb(), peak_mb))


def resident_mb() -> float:
    """The process's resident memory now (Linux: VmRSS), in MB."""
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def evaluations(agents: int, episodes: int) -> None:
    context = multiprocessing.get_context("spawn")
    for name, settings in (("paper (2d)", PAPER), ("me-nn (set)", MEAN_EMBEDDING)):
        queue = context.Queue()
        process = context.Process(target=evaluation, args=(settings, agents, episodes, queue))
        process.start()
        seconds, before, after, peak = queue.get()
        process.join()
        print(
            f"evaluation, {name}: {agents} robots x {episodes} arenas, "
            f"{1e3 * seconds:.1f} ms per control step; resident memory {before:.0f} MB after "
            f"the first step, {after:.0f} MB after {50} more (peak {peak:.0f} MB, the kernels' "
            "compilation included)"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--agents", type=int, default=100)
    parser.add_argument("--episodes", type=int, default=4)
    args = parser.parse_args()
    training(args.rounds)
    evaluations(args.agents, args.episodes)


if __name__ == "__main__":
    main()
