"""Time per training iteration at the default batch: collection (simulation vs policy
inference) and update (TRPO step vs value fit), plus robot-steps/s during training.

    python benchmarks/train_iteration.py [--iterations 3] [--task edge --protocol 2d]
        [--device cpu|cuda] [--rollout-device cpu|cuda] [--processes N] [--json]

One thread per process (the default ``torch_threads=1``). ``--device`` places the learner (the
update, value fit and GAE), ``--rollout-device`` the policy's inference during collection; the
script also times one control step's inference on the CPU and, when there is one, on the GPU,
for the batch the collection uses. It counts the operations one update dispatches: on a GPU
each (views aside) is a kernel launch, which bounds how fast the update can be there.
``--processes N`` runs N trainers at once (as N sweep workers sharing the machine and its GPU)
and reports their total rate and what it means for the paper grid at the ``paper`` budget
(with ``--json``: the grid's hours and microseconds per robot-step, for `versus.py`).
On a CPU it also counts the update's matrix-product FLOPs and says how long they alone take
at the core's rate on a large product: the floor of the update's time without fewer FLOPs.
``--json`` ends the output with one line of the figures (seconds per iteration and its parts),
as `versus.py` reads them to compare two commits. ``--profile`` adds torch's profile of one
update on the CPU: the operations with the most self time, and that time by kind (matrix
products, activations, the optimizer, copies and gathers, the rest).
"""

import argparse
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import contextlib  # noqa: E402
import importlib  # noqa: E402
import json  # noqa: E402
import multiprocessing  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import unittest.mock  # noqa: E402
from collections import Counter  # noqa: E402

import numpy as np  # noqa: E402
import torch  # noqa: E402
from torch.utils._python_dispatch import TorchDispatchMode  # noqa: E402
from torch.utils.flop_counter import flop_registry  # noqa: E402

import swarmcomm.learn.trainer as trainer_module  # noqa: E402
from swarmcomm.learn import BUDGETS, TrainConfig, Trainer, gae, trpo_step  # noqa: E402
from swarmcomm.learn.devices import describe_device, resolve_device  # noqa: E402
from swarmcomm.learn.trainer import Rollout  # noqa: E402

fit_value = trainer_module.fit_value


def first_module(*names: str):
    """The first of these modules that the tree under test has (`versus.py` runs this script
    against older trees, laid out otherwise), or None."""
    for name in names:
        try:
            return importlib.import_module(name)
        except ImportError:
            continue
    return None


# The written-out Jacobian's module (its JACOBIAN_ROWS); the collection's actor class.
jacobian_module = first_module("swarmcomm.learn.accelerate.jacobian", "swarmcomm.learn.policy")
_actor_module = first_module("swarmcomm.learn.models.history", "swarmcomm.learn.policy")
ACTOR_CLASS = getattr(_actor_module, "IncrementalActor", None) or getattr(
    _actor_module, "EpisodeActor", None
)

PAPER_GRID_RUNS = 88  # 11 variants x 8 seeds (experiments/paper.toml)
UPDATE_PARTS = {"trpo_step": trpo_step, "fit_value": fit_value, "gae": gae}  # the trainer's


@contextlib.contextmanager
def parts_wrapped(wrap, labels: dict[str, str]):
    """While inside, the trainer calls ``wrap(label, fn)`` for each of its functions named in
    ``labels`` (name -> label), e.g. a stopwatch's or an op counter's."""
    try:
        for name, label in labels.items():
            setattr(trainer_module, name, wrap(label, UPDATE_PARTS[name]))
        yield
    finally:
        for name in labels:
            setattr(trainer_module, name, UPDATE_PARTS[name])


class Stopwatch:
    """Accumulates the time spent inside wrapped functions (GPU work included: it waits for
    the device before stopping the clock)."""

    def __init__(self, devices: set[torch.device]) -> None:
        self.totals: dict[str, float] = {}
        self.sync = any(d.type == "cuda" for d in devices)

    def wrap(self, name: str, fn):
        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                if self.sync:
                    torch.cuda.synchronize()
                self.totals[name] = self.totals.get(name, 0.0) + time.perf_counter() - start

        return timed


class OpCounter(TorchDispatchMode):
    """Counts, by the part running them, the operations torch dispatches that would launch a
    kernel on a GPU: not views (metadata only), scalar reads (host waits, not launches) or the
    profiler's markers."""

    def __init__(self) -> None:
        super().__init__()
        self.part = "other"
        self.counts: Counter[str] = Counter()

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        launches = not func.is_view and func.namespace != "profiler"
        if launches and func is not torch.ops.aten._local_scalar_dense.default:
            self.counts[self.part] += 1
        return func(*args, **(kwargs or {}))

    def wrap(self, name: str, fn):
        def counted(*args, **kwargs):
            outer, self.part = self.part, name
            try:
                return fn(*args, **kwargs)
            finally:
                self.part = outer

        return counted


def warmed_up(config: TrainConfig) -> tuple[Trainer, list[Rollout]]:
    """A trainer after one warm-up iteration, and the batch its next collection gives (one
    `Rollout`: the benchmark's runs train one swarm size)."""
    trainer = Trainer(config)
    trainer.iterate()
    return trainer, trainer.collect()


def report_first_layer_inputs(rollout: Rollout) -> None:
    """How much of the first layer's input is zeros, and whether the update takes it sparse
    (`swarmcomm.learn.accelerate.sparse_inputs`): its products by the BLAS cover the dense
    columns only. Silent for a tree without that module (`versus.py` runs this script against
    older trees)."""
    sparse_inputs = first_module(
        "swarmcomm.learn.accelerate.sparse_inputs", "swarmcomm.learn.sparse_inputs"
    )
    if sparse_inputs is None:
        return
    split_rows = sparse_inputs.split_rows
    pairs = torch.from_numpy(np.ascontiguousarray(rollout.histories[..., -1, :]))
    rows = pairs.reshape(-1, pairs.shape[-1])
    split = split_rows(rows)
    if split is None:
        print(f"first layer's inputs ({rows.shape[1]} wide): taken dense")
        return
    rest = rows[:, split.split :]
    print(
        f"first layer's inputs: {split.split} dense columns, then {rest.shape[1]} of which "
        f"{float((rest != 0).float().mean()):.1%} are non-zero: the BLAS takes the dense "
        f"columns, a kernel the rest's non-zero entries (not in the FLOPs below)"
    )


def count_update(config: TrainConfig) -> tuple[Counter[str], float]:
    """Operations one update (after one warm-up iteration) dispatches on the learner's device
    (Adam fused, as everywhere: a CPU machine counts what a GPU would launch); and the
    floating-point operations of its matrix products, forward and backward
    (torch's FLOP counter, which counts the products only)."""
    trainer, rollouts = warmed_up(config)
    report_first_layer_inputs(rollouts[0])
    counter, flops = OpCounter(), MatrixFlops()
    labels = {"trpo_step": "trpo_step", "fit_value": "value_fit", "gae": "gae"}
    # A GPU takes the linearized passes in one piece of rows, where a CPU takes many.
    one_piece = contextlib.nullcontext()
    if hasattr(jacobian_module, "JACOBIAN_ROWS"):
        one_piece = unittest.mock.patch.object(jacobian_module, "JACOBIAN_ROWS", sys.maxsize)
    with parts_wrapped(counter.wrap, labels), one_piece, counter, flops:
        trainer.update(rollouts)
    return counter.counts, flops.total


class MatrixFlops(TorchDispatchMode):
    """The floating-point operations of the matrix products torch dispatches, by torch's own
    formulas (`flop_registry`, as its ``FlopCounterMode`` counts them), the in-place ``addmm_``
    of the fast path's Jacobian counted as ``addmm``. ``FlopCounterMode`` itself registers
    global module hooks (to attribute the counts to modules), under which the fast path
    refuses to run: it cannot tell such a hook from one that changes a layer's output."""

    def __init__(self) -> None:
        super().__init__()
        self.total = 0

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}
        out = func(*args, **kwargs)
        packet = func._overloadpacket
        if packet is torch.ops.aten.addmm_:
            packet = torch.ops.aten.addmm
        if packet in flop_registry:
            self.total += flop_registry[packet](*args, **kwargs, out_val=out)
        return out


def report_ops(counts: Counter[str], device: torch.device) -> None:
    total = sum(counts.values())
    parts = ", ".join(
        f"{label} {counts[key]:,}"
        for key, label in (("trpo_step", "TRPO step"), ("value_fit", "value fit"), ("gae", "GAE"))
    )
    print(f"kernels one update launches on a GPU: {total:,} ({parts}, other {counts['other']:,})")
    print(
        f"  at 5-10 us of host time per launch, the update takes at least "
        f"{total * 5e-6 * 1e3:.0f}-{total * 10e-6 * 1e3:.0f} ms on any GPU (counted on "
        f"{device.type})"
    )


def gemm_rate(size: int = 1024, repeats: int = 10) -> float:
    """This core's float32 rate on one large square matrix product, in FLOP/s."""
    a, b = torch.randn(size, size), torch.randn(size, size)
    a @ b
    start = time.perf_counter()
    for _ in range(repeats):
        a @ b
    return 2 * size**3 * repeats / (time.perf_counter() - start)


OP_KINDS = {  # aten operator -> kind, for `report_profile`
    "matrix products": ("mm", "addmm", "addmm_", "bmm", "addmv", "mv", "dot"),
    "tanh / sigmoid": ("tanh", "tanh_backward", "sigmoid", "sigmoid_backward"),
    "copies, gathers, joins": ("copy_", "index_select", "cat", "_to_copy", "clone", "contiguous"),
    "reductions": ("sum", "mean", "var", "std"),
}


def report_profile(config: TrainConfig, rows: int = 15) -> None:
    """Where one update's time goes by operator (torch's profiler, after one warm-up iteration):
    the ``rows`` operators with the most self time, then the self time by kind."""
    from torch.profiler import ProfilerActivity, profile

    trainer, rollouts = warmed_up(config)
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        trainer.update(rollouts)
    events = prof.key_averages()
    print(events.table(sort_by="self_cpu_time_total", row_limit=rows))
    kind_of = {f"aten::{op}": kind for kind, ops in OP_KINDS.items() for op in ops}
    by_kind: Counter[str] = Counter()
    for event in events:
        if event.key.startswith("Optimizer."):
            by_kind["optimizer (Adam, own time)"] += event.self_cpu_time_total
        else:
            by_kind[kind_of.get(event.key, "other operators")] += event.self_cpu_time_total
    total = sum(by_kind.values())
    print(f"one update's self time by kind (profiled, {total / 1e6:.2f} s in all):")
    for kind, us in by_kind.most_common():
        print(f"  {kind:28s} {us / 1e6:6.3f} s  {us / total:4.0%}")


def report_flops(flops: float, update_s: float, device: torch.device) -> None:
    """How far the update is from what its matrix products alone take at the GEMM rate."""
    if device.type != "cpu":
        return
    rate = gemm_rate()
    floor = flops / rate
    print(
        f"matrix products in one update: {flops / 1e9:.1f} GFLOP; at this core's "
        f"{rate / 1e9:.0f} GFLOP/s (a 1024^3 product) they alone take {floor:.2f} s, "
        f"{floor / update_s:.0%} of the update's {update_s:.2f} s"
    )


def measure(config: TrainConfig, iterations: int) -> dict[str, float]:
    """Mean seconds per iteration of each part, and robot-steps/s, after one warm-up."""
    trainer = Trainer(config)
    if hasattr(trainer, "backend_reason"):
        print(f"update backend: {trainer.backend_reason}")
    watch = Stopwatch({trainer.device, trainer.rollout_device})
    env = trainer.env
    env.step = watch.wrap("simulation", env.step)
    env.reset = watch.wrap("simulation", env.reset)
    with (
        inference_timed(trainer, watch),
        parts_wrapped(watch.wrap, {"trpo_step": "trpo_step", "fit_value": "value_fit"}),
    ):
        trainer.iterate()  # warm-up (and CUDA's first kernels)
        watch.totals.clear()
        rows = [trainer.iterate() for _ in range(iterations)]
    parts = {k: v / iterations for k, v in watch.totals.items()}
    return {
        "collection": float(np.mean([r["time_collect_s"] for r in rows])),
        "update": float(np.mean([r["time_update_s"] for r in rows])),
        **parts,
        "robot_steps_per_s": float(np.mean([r["agent_steps_per_s"] for r in rows])),
    }


@contextlib.contextmanager
def inference_timed(trainer: Trainer, watch: Stopwatch):
    """While inside, the collection's action means count as "inference" (code before
    `EpisodeActor` acted with the policy itself)."""
    actor_class = ACTOR_CLASS
    if actor_class is None:
        trainer.actor.mean_action = watch.wrap("inference", trainer.actor.mean_action)
        yield
        return
    original = actor_class.mean_action
    actor_class.mean_action = watch.wrap("inference", original)
    try:
        yield
    finally:
        actor_class.mean_action = original


def inference_step_ms(config: TrainConfig, device: torch.device, repeats: int = 200) -> float:
    """Milliseconds for one control step's mean actions of every robot, host arrays in and out."""
    trainer = Trainer(config.with_overrides(device="cpu", rollout_device="cpu"))
    policy = trainer.policy.to(device)
    obs = trainer.env.reset()
    if hasattr(trainer, "backend"):  # the actor of the run's update backend
        act = trainer.backend.actor(policy).mean_action
    elif ACTOR_CLASS is not None:
        act = ACTOR_CLASS(policy.net).mean_action
    else:
        act = policy.mean_action
    with torch.no_grad():
        for _ in range(10):  # an episode actor's first step encodes whole windows, then the newest
            act(torch.from_numpy(obs).to(device)).cpu().numpy()
        start = time.perf_counter()
        for _ in range(repeats):
            act(torch.from_numpy(obs).to(device)).cpu().numpy()
    return (time.perf_counter() - start) / repeats * 1e3


def _worker(config: TrainConfig, iterations: int, queue) -> None:
    queue.put(measure(config, iterations))


def measure_parallel(config: TrainConfig, iterations: int, processes: int) -> list[dict]:
    context = multiprocessing.get_context("spawn")
    queue = context.Queue()
    workers = [
        context.Process(target=_worker, args=(config.with_overrides(seed=i), iterations, queue))
        for i in range(processes)
    ]
    for worker in workers:
        worker.start()
    results = [queue.get() for _ in workers]
    for worker in workers:
        worker.join()
    return results


def report(config: TrainConfig, result: dict[str, float]) -> None:
    total = result["collection"] + result["update"]
    print(f"iteration       {total:7.3f} s")
    print(f"  collection    {result['collection']:7.3f} s  ({result['collection'] / total:.0%})")
    print(f"    simulation  {result['simulation']:7.3f} s")
    print(f"    inference   {result['inference']:7.3f} s")
    print(f"  update        {result['update']:7.3f} s  ({result['update'] / total:.0%})")
    print(f"    TRPO step   {result['trpo_step']:7.3f} s")
    print(f"    value fit   {result['value_fit']:7.3f} s")
    learning = result["inference"] + result["update"]
    print(f"policy inference + update: {learning / total:.0%} of an iteration")
    print(f"robot-steps/s during training: {result['robot_steps_per_s']:,.0f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=3)
    parser.add_argument("--task", default="edge")
    parser.add_argument("--protocol", default="2d")
    parser.add_argument("--history", type=int, default=2)
    parser.add_argument("--device", default="cpu", help="the learner's: cpu, cuda, auto")
    parser.add_argument("--rollout-device", default="cpu", help="collection inference's")
    parser.add_argument("--processes", type=int, default=1, help="trainers at once")
    parser.add_argument("--json", action="store_true", help="end with the figures as JSON")
    parser.add_argument("--profile", action="store_true", help="one update by operator (CPU)")
    parser.add_argument("--update-backend", help="auto, autograd or fast (trees that have it)")
    parser.add_argument("--network", help="a registered network (trees that have them)")
    args = parser.parse_args()

    newer = {"update_backend": args.update_backend, "network": args.network}
    config = TrainConfig(
        task=args.task,
        protocol=args.protocol,
        history=args.history,
        device=args.device,
        rollout_device=args.rollout_device,
        **{name: value for name, value in newer.items() if value is not None},
    )
    samples = config.episodes_per_iter * config.episode_steps * config.n_agents
    learner, actor = resolve_device(config.device), resolve_device(config.rollout_device)
    print(
        f"{config.task}/{config.protocol}/history {config.history}: {config.episodes_per_iter} "
        f"episodes x {config.episode_steps} steps x {config.n_agents} robots = {samples:,} "
        f"robot-steps per iteration, n_envs={config.n_envs}"
    )
    print(f"learner on {describe_device(learner)}, inference on {describe_device(actor)}")
    devices = [torch.device("cpu")] + ([torch.device("cuda")] if torch.cuda.is_available() else [])
    batch = f"{config.n_envs} x {config.n_agents} windows"
    for device in devices:
        ms = inference_step_ms(config, device)
        print(f"one control step's inference ({batch}) on {device.type}: {ms:.3f} ms")
    if args.processes == 1:
        result = measure(config, args.iterations)
        report(config, result)
        if args.json:
            figures = {"iteration": result["collection"] + result["update"], **result}
            print(json.dumps({k: v for k, v in figures.items() if k != "robot_steps_per_s"}))
            return
        counts, flops = count_update(config)
        report_ops(counts, learner)
        report_flops(flops, result["update"], learner)
        if args.profile and learner.type == "cpu":
            report_profile(config)
        return
    results = measure_parallel(config, args.iterations, args.processes)
    rate = sum(r["robot_steps_per_s"] for r in results)
    per_process = [f"{r['robot_steps_per_s']:,.0f}" for r in results]
    print(f"{args.processes} trainers at once: {', '.join(per_process)} robot-steps/s each")
    print(f"total: {rate:,.0f} robot-steps/s")
    budget = BUDGETS["paper"]
    grid = PAPER_GRID_RUNS * budget["iterations"] * samples
    print(
        f"paper grid ({PAPER_GRID_RUNS} runs x {budget['iterations']} iterations of "
        f"{samples:,} robot-steps) at this rate: {grid / rate / 3600:.1f} h"
    )
    if args.json:
        print(json.dumps({"grid_hours": grid / rate / 3600, "robot_step_us": 1e6 / rate}))


if __name__ == "__main__":
    main()
