"""The paper's weight-shared history network against the same widths without sharing
(``history-concat``: the window's pairs concatenated into dense layers), at histories 2, 4, 8.

    python benchmarks/weight_sharing.py [--repeats 7] [--out FILE.json]

Per network and history: the policy network's parameters, its multiply-adds per decision (one
robot's action at one step: the shared network encodes only the newest pair, as collection
does; the concatenated one reads the whole window), and on one core the median time of (a) one
control step's inference for 16 arenas x 10 robots and (b) a forward and backward pass by
autograd over 8,192 windows (the update's work per minibatch). The edge task's 2d pairs are
43 values wide. ``--out`` writes the figures as JSON (with the CPU they were measured on) for
the report's weight-sharing block.
"""

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import torch  # noqa: E402
from torch import nn  # noqa: E402

from swarmcomm.learn.models import NetworkShape  # noqa: E402
from swarmcomm.learn.models.history import HistoryNet, IncrementalActor  # noqa: E402
from swarmcomm.learn.models.registry import build_network  # noqa: E402

PAIR_DIM = 43  # edge task, 2d protocol: 2 actions + 9 IR readings + 32 histogram bins
HISTORIES = (2, 4, 8)
NETWORKS = ("history", "history-concat")
STEP_WINDOWS = 16 * 10  # one control step: 16 arenas x 10 robots
TRAIN_WINDOWS = 8192


def multiply_adds(net: nn.Module) -> int:
    """Multiply-adds of one decision: every Linear layer once. For the shared network that is
    its pair layers on the newest pair only (collection keeps the older pairs' embeddings,
    `IncrementalActor`) and its head on the window; the concatenated one's layers read the
    whole window."""
    return sum(m.in_features * m.out_features for m in net.modules() if isinstance(m, nn.Linear))


def median_seconds(run, repeats: int) -> float:
    run()  # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def measure(network: str, history: int, repeats: int) -> dict:
    torch.manual_seed(0)
    net = build_network(network, NetworkShape(history, PAIR_DIM, 2))
    step = torch.rand(STEP_WINDOWS, history, PAIR_DIM)
    batch = torch.rand(TRAIN_WINDOWS, history, PAIR_DIM)

    def infer() -> None:
        with torch.no_grad():
            if isinstance(net, HistoryNet):  # as collection runs it: the newest pair encoded
                actor = IncrementalActor(net)
                actor.mean_action(step)  # the first step fills the window's embeddings
                actor.mean_action(step)
            else:
                net(step)
                net(step)

    def train() -> None:
        net.zero_grad()
        net(batch).square().sum().backward()

    return {
        "network": network,
        "history": history,
        "parameters": sum(p.numel() for p in net.parameters()),
        "multiply_adds_per_decision": multiply_adds(net),
        "step_inference_ms": 1e3 * median_seconds(infer, repeats) / 2,
        "train_pass_ms": 1e3 * median_seconds(train, repeats),
    }


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--out", type=Path, help="write the figures as JSON here")
    args = parser.parse_args()
    torch.set_num_threads(1)
    load = os.getloadavg()[0]  # other work on the machine slows the times, not the counts
    rows = [measure(n, h, args.repeats) for h in HISTORIES for n in NETWORKS]
    header = f"{'network':16} {'H':>2} {'params':>9} {'MACs/decision':>14}"
    print(f"{header} {'step ms':>8} {'train ms':>9}")
    for r in rows:
        print(
            f"{r['network']:16} {r['history']:>2} {r['parameters']:>9,} "
            f"{r['multiply_adds_per_decision']:>14,} {r['step_inference_ms']:>8.3f} "
            f"{r['train_pass_ms']:>9.1f}"
        )
    if args.out:
        record = {
            "benchmark": "benchmarks/weight_sharing.py",
            "cpu": cpu_name(),
            "torch": torch.__version__,
            "threads": 1,
            "cores": os.cpu_count(),
            "load_average": round(load, 2),
            "pair_dim": PAIR_DIM,
            "step_windows": STEP_WINDOWS,
            "train_windows": TRAIN_WINDOWS,
            "rows": rows,
        }
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(record, indent=1) + "\n")
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
