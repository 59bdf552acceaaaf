"""Shared test helpers."""

import contextlib
import fcntl
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import torch
from mlflow.tracking import MlflowClient

from swarmcomm.runs.executors import LocalExecutor
from swarmcomm.runs.registry import load_sweep
from swarmcomm.runs.sweep import run_sweep
from swarmcomm.runs.tracking import open_store


def kernel_paths_experiment(seeds: int) -> str:
    """An experiment file: edge/2d h2 at the smoke budget on the native CPU kernels (the
    baseline) and on the narrowest ones, ``seeds`` seeds each."""
    return f"""
description = "edge/2d h2, tiny, native vs narrow kernels"
budget = "smoke"
seeds = {seeds}
baseline = "native"
[overrides]
task = "edge"
protocol = "2d"
history = 2
[arms.native]
[arms.narrow]
kernel_paths = "narrow"
"""


def random_swarm(rng: np.random.Generator, n_envs: int = 6, n_agents: int = 12, size: float = 0.6):
    """Random (possibly overlapping) positions [E, N, 2] and angles [E, N]."""
    positions = rng.uniform(0.0, size, size=(n_envs, n_agents, 2))
    angles = rng.uniform(-np.pi, np.pi, size=(n_envs, n_agents))
    return positions, angles


def rotate_translate(positions, angles, theta: float, shift):
    """Rotate the whole configuration by theta about the origin, then shift it."""
    c, s = np.cos(theta), np.sin(theta)
    rotation = np.array([[c, -s], [s, c]])
    return positions @ rotation.T + np.asarray(shift), angles + theta


def windows_from_pairs(pairs: torch.Tensor, history: int) -> torch.Tensor:
    """Zero-padded history windows [T, B, H, D] (oldest first) from trajectories [T, B, D]."""
    steps = pairs.shape[0]
    windows = pairs.new_zeros(steps, *pairs.shape[1:-1], history, pairs.shape[-1])
    for t in range(steps):
        for j in range(history):
            source = t - (history - 1 - j)
            if source >= 0:
                windows[t, ..., j, :] = pairs[source]
    return windows


# How long a server test waits for its server to exit after Ctrl-C: generous, because a loaded
# machine (a sweep beside the tests) takes tens of seconds where an idle one takes one.
SHUTDOWN_S = 120
TINY_GRID = """
description = "four tiny cells"
budget = "smoke"
seeds = 2
[grid]
task = ["edge"]
protocol = ["2d", "sensor"]
history = [2]
"""
"""An experiment file of four smoke cells, for launchers' tests."""


def interruptible() -> None:
    """Popen ``preexec_fn``: Ctrl-C (SIGINT) reaches the server as it does at a terminal, even
    when the tests themselves run in the background, where the shell starts them ignoring it."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def free_port() -> int:
    """A TCP port on the loopback interface that nothing listens on."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def brute_neighbours(positions, angles, e, i, radius, n_d, n_b):
    """Robot ``i``'s neighbours within ``radius`` in arena ``e``: ``(j, distance bin, bearing
    bin)`` each, by the definition (robot frame, counter-clockwise, wrapped to [-pi, pi))."""
    for j in range(positions.shape[1]):
        delta = positions[e, j] - positions[e, i]
        d = np.hypot(*delta)
        if i == j or d > radius:
            continue
        bearing = np.arctan2(delta[1], delta[0]) - angles[e, i]
        bearing = (bearing + np.pi) % (2 * np.pi) - np.pi
        db = min(int(d / radius * n_d), n_d - 1)
        bb = min(int((bearing + np.pi) / (2 * np.pi) * n_b), n_b - 1)
        yield j, db, bb


def brute_histogram(positions, angles, radius, n_d, n_b):
    n_envs, n_agents, _ = positions.shape
    out = np.zeros((n_envs, n_agents, n_d, n_b))
    for e in range(n_envs):
        for i in range(n_agents):
            for _, db, bb in brute_neighbours(positions, angles, e, i, radius, n_d, n_b):
                out[e, i, db, bb] += 1
    return out


def floyd_reference(positions, points, radius):
    """Floyd-Warshall over robots + points; points connect only through robots."""
    n = len(positions)
    nodes = np.concatenate([positions, points])
    dist = np.linalg.norm(nodes[:, None] - nodes[None], axis=-1)
    graph = np.where(dist <= radius, dist, np.inf)
    graph[n:, n:] = np.inf
    np.fill_diagonal(graph, 0.0)
    for k in range(n):  # relaying only through robots
        graph = np.minimum(graph, graph[:, k : k + 1] + graph[k : k + 1, :])
    return graph[:n, n:]


def client_for(store: Path) -> MlflowClient:
    """A client on the sqlite store of a `store` fixture's folder (opened as the platform opens
    it, so a test may poll a store that a process it started is creating)."""
    return open_store(f"sqlite:///{(store / 'results' / 'mlflow.db').resolve()}")


def store_with(tmp_path_factory, name: str, **flags):
    """A fresh results store filled by a real smoke sweep (2 workers) run with ``flags``.

    Under pytest-xdist the sweep is trained once for all test processes, into their common
    folder (the first to ask trains it, under a lock), and each gets a copy of it, opened once
    so that its artifact locations point into the copy (a store that moves keeps its artifacts).
    """
    root = tmp_path_factory.mktemp(name)
    if os.environ.get("PYTEST_XDIST_WORKER") is None:
        _train_smoke_sweep(root / "results", flags)
        return root
    shared = tmp_path_factory.getbasetemp().parent / f"shared-{name}"  # this run's, every worker's
    shared.mkdir(exist_ok=True)
    with (shared / "lock").open("a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        if not (shared / "trained").exists():
            _train_smoke_sweep(shared / "results", flags)
            (shared / "trained").touch()
    shutil.copytree(shared / "results", root / "results")
    open_store(f"sqlite:///{root / 'results' / 'mlflow.db'}")
    return root


def _train_smoke_sweep(results: Path, flags: dict) -> None:
    mp = pytest.MonkeyPatch()
    mp.setenv("SWARMCOMM_RESULTS", str(results))
    executor = LocalExecutor(2)
    try:
        run_sweep(load_sweep("smoke", **flags), executor)
    finally:
        executor.shutdown()
        mp.undo()


@contextlib.contextmanager
def tracking_server(root: Path) -> Iterator[str]:
    """A real MLflow tracking server on loopback (``platform ui``; artifacts proxied), its store
    under ``root``; yields its URI once it answers, and stops it after."""
    port = free_port()
    env = {**os.environ, "SWARMCOMM_RESULTS": str(root / "server-store")}
    server = subprocess.Popen(
        [sys.executable, "-m", "swarmcomm.cli", "ui", "--port", str(port)],
        env=env,
        cwd=root,  # the server's proxied artifacts go under its working directory
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
        preexec_fn=interruptible,
    )
    uri = f"http://127.0.0.1:{port}"
    try:
        deadline = time.time() + 120
        while True:
            try:
                with urllib.request.urlopen(f"{uri}/health", timeout=5):
                    break
            except OSError:
                assert server.poll() is None, server.stderr.read().decode()[-2000:]
                assert time.time() < deadline, "the tracking server did not answer in 120 s"
                time.sleep(1)
        yield uri
    finally:
        os.killpg(server.pid, signal.SIGTERM)
        server.wait(timeout=SHUTDOWN_S)


def small_policy(history: int = 2, pair_dim: int = 3):
    """A float64 `HistoryPolicy` of a few units, its parameters far from the near-zero start
    (a mean function with some curvature), seeded."""
    from swarmcomm.learn import HistoryPolicy

    torch.manual_seed(0)
    policy = HistoryPolicy(history, pair_dim, pair_hidden=4, pair_embedding=3, head_hidden=4)
    with torch.no_grad():
        for p in policy.parameters():
            p.add_(0.3 * torch.randn_like(p))
    return policy.double()
