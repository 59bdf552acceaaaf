"""Does a change keep training byte-identical? A digest of what a few iterations learn.

    PYTHONPATH=OLD_TREE/platform python benchmarks/metrics_digest.py > old.txt
    PYTHONPATH=NEW_TREE/platform python benchmarks/metrics_digest.py > new.txt
    diff old.txt new.txt      # no output: the same floats, nothing more to show

For each configuration (edge/2d at histories 2 and 8, link/2dsp at r = 0.24 m, a centralized
critic, input standardization), it trains ``--iterations`` at the default batch from a fixed
seed and prints one line: a SHA-256 over every iteration's metrics (less the timings) and the
final parameters of the policy and the value network, with the last iteration's return. A
change whose lines all match changes no float of training; one that alters any needs the
equivalence experiment of docs/performance.md.
"""

import argparse
import hashlib
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from swarmcomm.learn import TrainConfig, Trainer  # noqa: E402

CONFIGS = {
    "edge/2d h2": {"task": "edge", "protocol": "2d", "history": 2},
    "edge/2d h8": {"task": "edge", "protocol": "2d", "history": 8},
    "link/2dsp r0.24": {"task": "link", "protocol": "2dsp", "radius": 0.24},
    "link/2dsp central": {"task": "link", "protocol": "2dsp", "radius": 0.24, "critic": "central"},
    "edge/2d obs_norm": {"task": "edge", "protocol": "2d", "obs_norm": True},
}
TIMINGS = ("time_", "agent_steps_per_s")


def digest(overrides: dict, iterations: int) -> tuple[str, float]:
    """SHA-256 of the metrics of ``iterations`` iterations and the final parameters."""
    trainer = Trainer(TrainConfig(seed=3, device="cpu", **overrides))
    sha = hashlib.sha256()
    metrics: dict[str, float] = {}
    for _ in range(iterations):
        metrics = trainer.iterate()
        for name in sorted(metrics):
            if not name.startswith(TIMINGS):
                sha.update(f"{name}={metrics[name]!r};".encode())
    for module in (trainer.policy, trainer.value):
        for name, tensor in module.state_dict().items():
            sha.update(name.encode())
            sha.update(np.ascontiguousarray(tensor.detach().cpu().numpy()).tobytes())
    return sha.hexdigest(), metrics["return_mean"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=2)
    parser.add_argument("--only", nargs="*", choices=list(CONFIGS), help="these configurations")
    args = parser.parse_args()
    torch.set_num_threads(1)
    for name in args.only or CONFIGS:
        sha, final = digest(CONFIGS[name], args.iterations)
        print(f"{name:18s} {sha[:32]}  return {final!r}")


if __name__ == "__main__":
    main()
