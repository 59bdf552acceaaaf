"""Time per training iteration at the default batch: collection (simulation vs policy
inference) and update (TRPO step vs value fitting), plus agent-steps/s during training.

    python benchmarks/train_iteration.py [--iterations 3] [--task edge --protocol 2d]

One process, one thread (the default ``torch_threads=1``).
"""

import argparse
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import time  # noqa: E402

import numpy as np  # noqa: E402

import swarmcomm.learn.trainer as trainer_module  # noqa: E402
from swarmcomm.learn import TrainConfig, Trainer  # noqa: E402
from swarmcomm.learn.trpo import fit_value, trpo_step  # noqa: E402


class Stopwatch:
    """Accumulates the time spent inside wrapped functions."""

    def __init__(self) -> None:
        self.totals: dict[str, float] = {}

    def wrap(self, name: str, fn):
        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.totals[name] = self.totals.get(name, 0.0) + time.perf_counter() - start

        return timed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=3)
    parser.add_argument("--task", default="edge")
    parser.add_argument("--protocol", default="2d")
    parser.add_argument("--history", type=int, default=2)
    args = parser.parse_args()

    config = TrainConfig(task=args.task, protocol=args.protocol, history=args.history)
    trainer = Trainer(config)
    watch = Stopwatch()
    env = trainer.env
    env.step = watch.wrap("simulation", env.step)
    env.reset = watch.wrap("simulation", env.reset)
    trainer.policy.mean_action = watch.wrap("inference", trainer.policy.mean_action)
    trainer_module.trpo_step = watch.wrap("trpo_step", trpo_step)
    trainer_module.fit_value = watch.wrap("value_fit", fit_value)
    trainer.iterate()  # warm-up
    watch.totals.clear()
    rows = [trainer.iterate() for _ in range(args.iterations)]
    n = args.iterations
    collect = np.mean([r["time_collect_s"] for r in rows])
    update = np.mean([r["time_update_s"] for r in rows])
    total = collect + update
    parts = {k: v / n for k, v in watch.totals.items()}
    samples = config.episodes_per_iter * config.episode_steps * config.n_agents
    print(
        f"{config.task}/{config.protocol}/history {config.history}: {config.episodes_per_iter} "
        f"episodes x {config.episode_steps} steps x {config.n_agents} robots = {samples:,} "
        f"samples per iteration, n_envs={config.n_envs}"
    )
    print(f"iteration       {total:7.2f} s")
    print(f"  collection    {collect:7.2f} s  ({collect / total:.0%})")
    print(f"    simulation  {parts['simulation']:7.2f} s")
    print(f"    inference   {parts['inference']:7.2f} s")
    print(f"  update        {update:7.2f} s  ({update / total:.0%})")
    print(f"    TRPO step   {parts['trpo_step']:7.2f} s")
    print(f"    value fit   {parts['value_fit']:7.2f} s")
    learning = parts["inference"] + update
    print(f"policy inference + update: {learning / total:.0%} of an iteration")
    print(f"agent-steps/s during training: {np.mean([r['agent_steps_per_s'] for r in rows]):,.0f}")


if __name__ == "__main__":
    main()
