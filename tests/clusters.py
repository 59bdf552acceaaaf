"""The parts of a lab's cluster, real and local: a PostgreSQL server, an MLflow tracking server
on it, and "hosts" (Linux network and UTS namespaces, each with its own hostname and address).

A test that needs one and cannot have it (no PostgreSQL binaries; not root, for the
namespaces) is skipped with a one-line reason.
"""

import contextlib
import glob
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import urllib.request
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from helpers import SHUTDOWN_S, free_port, interruptible

PG_USER = "swarmcomm"
DATABASES = ("mlflow", "optuna")


def postgres_bin(program: str) -> str | None:
    """The path of a PostgreSQL server program (Debian keeps them off PATH), or None."""
    found = sorted(glob.glob(f"/usr/lib/postgresql/*/bin/{program}"))
    return found[-1] if found else shutil.which(program)


@dataclass
class Postgres:
    """A PostgreSQL server of its own on 127.0.0.1:``port``, data in ``data``."""

    data: Path
    port: int

    def uri(self, database: str) -> str:
        """``postgresql://swarmcomm@127.0.0.1:PORT/DATABASE`` (trust auth on loopback)."""
        return f"postgresql://{PG_USER}@127.0.0.1:{self.port}/{database}"

    def pg_ctl(self, *args: str) -> None:
        command = [postgres_bin("pg_ctl"), "-D", str(self.data), *args]
        subprocess.run(_as_postgres(command), check=True, capture_output=True, timeout=120)

    def create_database(self, name: str | None = None) -> str:
        """A new empty database (``name``, or a fresh one's); returns its name."""
        name = name or f"db_{uuid.uuid4().hex[:12]}"
        command = [postgres_bin("createdb"), "-h", "127.0.0.1", "-p", str(self.port)]
        subprocess.run([*command, "-U", PG_USER, name], check=True, timeout=60)
        return name

    def start(self) -> None:
        options = f"-c listen_addresses=127.0.0.1 -p {self.port} -k {self.data}"
        self.pg_ctl("-o", options, "-l", str(self.data / "server.log"), "-w", "start")

    def stop(self, mode: str = "fast") -> None:
        self.pg_ctl("-m", mode, "-w", "stop")

    def restart(self, down_s: float = 0.0) -> None:
        """Stop (ending every connection), stay down ``down_s``, start again."""
        self.stop()
        time.sleep(down_s)
        self.start()


def _as_postgres(command: list[str]) -> list[str]:
    """PostgreSQL refuses to run as root: as root, run ``command`` as the user postgres."""
    return ["runuser", "-u", "postgres", "--", *command] if os.geteuid() == 0 else command


@contextlib.contextmanager
def postgres_server() -> Iterator[Postgres]:
    """A fresh PostgreSQL cluster with the databases ``mlflow`` and ``optuna``; removed after."""
    initdb = postgres_bin("initdb")
    if initdb is None:
        pytest.skip("PostgreSQL is not installed (apt-get install postgresql)")
    data = Path(tempfile.mkdtemp(prefix="swarmcomm-pg-"))  # not under a root-only pytest dir
    if os.geteuid() == 0:
        shutil.chown(data, "postgres", "postgres")
    server = Postgres(data, free_port())
    init = [initdb, "-D", str(data), "-U", PG_USER, "--auth=trust", "-E", "UTF8"]
    subprocess.run(_as_postgres(init), check=True, capture_output=True, timeout=300)
    server.start()
    try:
        for database in DATABASES:
            server.create_database(database)
        yield server
    finally:
        with contextlib.suppress(subprocess.SubprocessError):
            server.stop("immediate")
        shutil.rmtree(data, ignore_errors=True)


@dataclass
class MlflowServer:
    """``platform ui`` serving a store to the network: its URI and how to stop and start it."""

    backend_uri: str
    root: Path
    host: str
    port: int
    process: subprocess.Popen | None = None
    flags: tuple[str, ...] = ()

    @property
    def uri(self) -> str:
        return f"http://{self.host}:{self.port}"

    def start(self) -> None:
        command = [sys.executable, "-m", "swarmcomm.cli", "ui", "--tracking-uri", self.backend_uri]
        command += ["--artifacts-destination", str(self.root / "mlartifacts")]
        command += ["--host", "0.0.0.0", "--port", str(self.port), *self.flags]
        self.process = subprocess.Popen(
            command,
            cwd=self.root,
            stdout=subprocess.DEVNULL,
            stderr=(self.root / "server.log").open("ab"),
            start_new_session=True,
            preexec_fn=interruptible,
        )
        deadline = time.time() + 120
        while not answers(self.uri):
            assert self.process.poll() is None, (self.root / "server.log").read_text()[-3000:]
            assert time.time() < deadline, "the tracking server did not answer in 120 s"
            time.sleep(0.5)

    def kill(self) -> None:
        """kill -9 of the server and all it started (``platform ui`` runs MLflow's server in a
        session of its own): it stops answering at once."""
        kill_tree(self.process.pid)
        self.process.wait()

    def stop(self) -> None:
        if self.process is not None and self.process.poll() is None:
            os.killpg(self.process.pid, signal.SIGTERM)
            self.process.wait(timeout=SHUTDOWN_S)


def descendants(pid: int) -> list[int]:
    """The processes ``pid`` started, and theirs, from /proc."""
    children: dict[int, list[int]] = {}
    for stat in glob.glob("/proc/[0-9]*/stat"):
        with contextlib.suppress(OSError, ValueError, IndexError):
            fields = Path(stat).read_text().rsplit(")", 1)[1].split()
            children.setdefault(int(fields[1]), []).append(int(Path(stat).parent.name))
    found, todo = [], [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            found.append(child)
            todo.append(child)
    return found


def kill_tree(pid: int) -> None:
    """SIGKILL to ``pid`` and every process it started, whatever their process groups."""
    for victim in [pid, *descendants(pid)]:
        with contextlib.suppress(ProcessLookupError):
            os.kill(victim, signal.SIGKILL)


def answers(uri: str) -> bool:
    try:
        with urllib.request.urlopen(f"{uri}/health", timeout=5):
            return True
    except OSError:
        return False


@contextlib.contextmanager
def mlflow_server(
    backend_uri: str, root: Path, host: str = "127.0.0.1", flags: tuple[str, ...] = ()
) -> Iterator[MlflowServer]:
    """An MLflow tracking server on ``backend_uri`` (artifacts under ``root``; more ``platform
    ui`` flags), reached at ``host`` (it listens on every address); stopped after."""
    root.mkdir(parents=True, exist_ok=True)
    server = MlflowServer(backend_uri, root, host, free_port(), flags=flags)
    server.start()
    try:
        yield server
    finally:
        server.stop()


@dataclass
class Host:
    """A network namespace with its own address on a bridge, and a hostname of its own."""

    name: str
    namespace: str
    address: str

    def command(self, argv: list[str]) -> list[str]:
        """``argv`` run on this host: in its network namespace, in a UTS namespace of its own
        named ``name``."""
        inner = 'hostname "$0" && exec "$@"'
        return ["ip", "netns", "exec", self.namespace, "unshare", "--uts", "sh", "-c", inner,
                self.name, *argv]  # fmt: skip

    def kill_all(self) -> None:
        """kill -9 of every process on this host (in its network namespace), daemons too."""
        listed = subprocess.run(
            ["ip", "netns", "pids", self.namespace], capture_output=True, text=True, timeout=30
        )
        for pid in listed.stdout.split():
            with contextlib.suppress(ProcessLookupError, ValueError):
                os.kill(int(pid), signal.SIGKILL)

    def popen(self, argv: list[str], **kwargs) -> subprocess.Popen:
        """Start ``argv`` on this host in a process group of its own (so that killing the group
        kills everything the host's command started)."""
        return subprocess.Popen(self.command(argv), start_new_session=True, **kwargs)


@dataclass
class Network:
    """A bridge in this namespace at ``gateway`` that the hosts' namespaces are wired to."""

    bridge: str
    gateway: str
    hosts: list[Host]


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, timeout=30)


@contextlib.contextmanager
def hosts(*names: str) -> Iterator[Network]:
    """Hosts ``names`` on one private /24 (10.A.B.0, picked by process id so that parallel test
    processes do not collide); this machine is the gateway ``.1``. Torn down after."""
    if os.geteuid() != 0 or shutil.which("ip") is None:
        pytest.skip("namespaces as hosts need root and iproute2")
    tag = os.getpid() % 100_000
    subnet = f"10.{200 + tag % 50}.{tag // 50 % 250}"
    bridge = f"scbr{tag}"
    network = Network(bridge, f"{subnet}.1", [])
    try:
        _ip("link", "add", bridge, "type", "bridge")
        _ip("addr", "add", f"{network.gateway}/24", "dev", bridge)
        _ip("link", "set", bridge, "up")
        for i, name in enumerate(names):
            namespace, outer, inner = f"sc{tag}-{name}", f"sc{tag}v{i}", f"sc{tag}h{i}"
            address = f"{subnet}.{10 + i}"
            _ip("netns", "add", namespace)
            network.hosts.append(Host(name, namespace, address))
            _ip("link", "add", outer, "type", "veth", "peer", "name", inner)
            _ip("link", "set", outer, "master", bridge, "up")
            _ip("link", "set", inner, "netns", namespace)
            _ip("-n", namespace, "addr", "add", f"{address}/24", "dev", inner)
            _ip("-n", namespace, "link", "set", inner, "up")
            _ip("-n", namespace, "link", "set", "lo", "up")
            _ip("-n", namespace, "route", "add", "default", "via", network.gateway)
        yield network
    finally:
        for host in network.hosts:
            host.kill_all()
            with contextlib.suppress(subprocess.SubprocessError):
                _ip("netns", "del", host.namespace)  # its end of the cable goes with it
        with contextlib.suppress(subprocess.SubprocessError):
            _ip("link", "del", bridge)
