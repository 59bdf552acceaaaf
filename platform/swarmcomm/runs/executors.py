"""Where sweep cells run: a local process pool or a Ray cluster.

An executor offers ``submit(fn, job, kernel_paths) -> concurrent.futures.Future`` and
``max_workers``; ``kernel_paths`` (`TrainConfig.kernel_paths`) is the environment the job's
process starts with.

GPUs: local workers all see the machine's GPUs, so with one GPU every worker trains on it (a
cell needs a few hundred MB of GPU memory). A Ray task sees a GPU only when it asks for one
(Ray hides the others), so on Ray a cell asks for ``gpus_per_cell`` of a GPU, e.g. 0.25 for
four cells per GPU; with 0 its cells train on the CPU.
"""

import contextlib
import multiprocessing
import os
import signal
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

from swarmcomm.learn.devices import kernel_paths_environment
from swarmcomm.runs.cell_worker import init_worker


class LocalExecutor:
    """Pools of ``workers`` processes in all (default: one per core), started fresh (spawn):
    one pool per kernel path (`TrainConfig.kernel_paths`), whose workers set it before they
    load torch. The sweep keeps at most ``max_workers`` cells in flight over all pools."""

    def __init__(self, workers: int | None = None) -> None:
        self.max_workers = workers or os.cpu_count() or 1
        self._pools: dict[str, ProcessPoolExecutor] = {}

    def _new_pool(self, kernel_paths: str) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(
            self.max_workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=init_worker,
            initargs=(kernel_paths,),
        )

    def submit(self, fn, job, kernel_paths: str = "native") -> Future:
        if kernel_paths not in self._pools:
            self._pools[kernel_paths] = self._new_pool(kernel_paths)
        pool = self._pools[kernel_paths]
        try:
            return pool.submit(fn, job)
        except BrokenProcessPool:  # a worker was killed: the pool is gone, start a new one
            pool.shutdown(wait=False, cancel_futures=True)
            self._pools[kernel_paths] = self._new_pool(kernel_paths)
            return self._pools[kernel_paths].submit(fn, job)

    def stop_workers(self) -> None:
        """Ask every worker to stop its cell at its last checkpoint (SIGTERM)."""
        self._signal_workers(signal.SIGTERM)

    def kill_workers(self) -> None:
        self._signal_workers(signal.SIGKILL)

    def _signal_workers(self, signum: int) -> None:
        for pool in self._pools.values():
            for process in list(pool._processes.values()):  # private: no public list
                with contextlib.suppress(ProcessLookupError):
                    os.kill(process.pid, signum)

    def shutdown(self) -> None:
        for pool in self._pools.values():
            pool.shutdown(wait=True, cancel_futures=True)


class RayExecutor:
    """Each cell a Ray task with one CPU (and ``gpus_per_cell`` of a GPU), on an existing
    cluster or a local Ray.

    On a cluster, point the sweep at a tracking server every node can reach
    (``--tracking-uri http://HOST:5000``): the URI travels with every task.
    """

    def __init__(
        self, address: str | None = None, workers: int | None = None, gpus_per_cell: float = 0.0
    ) -> None:
        if not 0 <= gpus_per_cell <= 1:
            raise ValueError(f"gpus per cell must be in [0, 1], got {gpus_per_cell}")
        self.gpus_per_cell = gpus_per_cell
        # Ray reads its auth mode when imported: a local Ray without token files (see
        # docs/guides/cluster.md). Set before the import or the client expects a token the GCS
        # never made.
        os.environ.setdefault("RAY_AUTH_MODE", "disabled")
        import ray

        self._started_here = not ray.is_initialized()
        if self._started_here:
            if address:
                ray.init(address=address, include_dashboard=False, log_to_driver=False)
            else:
                ray.init(
                    num_cpus=workers or os.cpu_count(), include_dashboard=False, log_to_driver=False
                )
        self._ray = ray
        self._remote: dict = {}
        self._refs: list = []
        resources = ray.cluster_resources()
        slots = int(resources.get("CPU", 1))
        if gpus_per_cell:
            gpus = resources.get("GPU", 0)
            if not gpus:
                raise ValueError("cells ask for a GPU but the Ray cluster has none")
            slots = min(slots, int(gpus / gpus_per_cell + 1e-9))
        self.max_workers = min(workers, slots) if workers else slots

    def submit(self, fn, job, kernel_paths: str = "native") -> Future:
        """Run ``fn(job)`` as a task; a task of other kernel paths than the cluster's processes
        runs in a worker started with their variables (Ray's ``runtime_env``)."""
        if fn not in self._remote:
            options = {"num_cpus": 1, "max_retries": 0}
            if self.gpus_per_cell:
                options["num_gpus"] = self.gpus_per_cell
            self._remote[fn] = self._ray.remote(**options)(fn)
        remote = self._remote[fn]
        environment = kernel_paths_environment(kernel_paths)
        if environment:
            remote = remote.options(runtime_env={"env_vars": environment})
        ref = remote.remote(job)
        self._refs.append(ref)
        return ref.future()

    def stop_workers(self) -> None:
        """Cancel every task (a KeyboardInterrupt in its cell's training)."""
        for ref in self._refs:
            with contextlib.suppress(Exception):
                self._ray.cancel(ref)

    def kill_workers(self) -> None:
        for ref in self._refs:
            with contextlib.suppress(Exception):
                self._ray.cancel(ref, force=True)

    def shutdown(self) -> None:
        if self._started_here:
            self._ray.shutdown()


def make_executor(
    backend: str = "local",
    address: str | None = None,
    workers: int | None = None,
    gpus_per_cell: float = 0.0,
) -> "LocalExecutor | RayExecutor":
    """The executor for ``--backend local|ray`` (``address``: an existing Ray cluster;
    ``gpus_per_cell``: the share of a GPU each Ray cell asks for)."""
    if backend == "ray":
        return RayExecutor(address, workers, gpus_per_cell)
    if gpus_per_cell:
        raise ValueError("--gpus-per-cell is for --backend ray (local workers share the GPUs)")
    return LocalExecutor(workers)
