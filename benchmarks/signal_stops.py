"""How trainings end when SIGTERM lands at random moments, and how long a stop takes.

Two processes train small edge cells (2d and sensor) again and again into a scratch sqlite
store; every 1 to 6 s both get a SIGTERM. A clean stop ends the training with `SignalStop`
and the run KILLED; anything else (a ``SystemError`` from inside numba, a torch error in the
trainings after it) is printed. Latency: from the signal to the training's end, its writes
to the store included.

    python benchmarks/signal_stops.py --stops 100
"""

import argparse
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def child(tracking_uri: str, protocol: str) -> None:
    """Train until signalled, print how the training ended, and start again."""
    from swarmcomm.learn import TrainConfig
    from swarmcomm.learn.config import budget
    from swarmcomm.runs import stopping, train

    stopping.install(at_second=stopping.ignore)
    overrides = {"iterations": 100_000, "episode_steps": 300, "checkpoint_every": 2}
    config = TrainConfig.from_dict(
        {**budget("smoke"), "task": "edge", "protocol": protocol, "history": 2, **overrides}
    )
    while True:  # each training handles its own stop, as a sweep worker's cell does
        try:
            with stopping.handling(at_second=stopping.ignore):
                train.train(config, tracking_uri, "signal-stops")
            print("finished", flush=True)
        except stopping.SignalStop:
            print("clean", flush=True)
        except Exception as error:  # noqa: BLE001 - what this script counts
            lines = traceback.format_exc().replace("\n", " | ")
            print(f"other {type(error).__name__}: {lines[-1500:]}", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stops", type=int, default=100, help="signals to each process")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    env = {**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true", "PYTHONPATH": str(ROOT / "platform")}
    with tempfile.TemporaryDirectory() as tmp:
        uri = f"sqlite:///{tmp}/mlflow.db?timeout=60"
        init = f"from swarmcomm.runs.tracking import open_store; open_store({uri!r})"
        # the schema once, before two processes use it
        subprocess.run([sys.executable, "-c", init], env=env, check=True, capture_output=True)
        children = [
            subprocess.Popen(
                [sys.executable, __file__, "--child", uri, protocol],
                stdout=subprocess.PIPE,
                stderr=subprocess.DEVNULL,
                text=True,
                env=env,
            )
            for protocol in ("2d", "sensor")
        ]
        try:
            count(children, args.stops, random.Random(args.seed))
        finally:
            for process in children:
                process.kill()


def count(children: list[subprocess.Popen], stops: int, rng: random.Random) -> None:
    time.sleep(20)  # both started and training
    ends: dict[str, int] = {}
    latencies = []
    for _ in range(stops):
        time.sleep(rng.uniform(1.0, 6.0))
        sent = time.monotonic()
        for process in children:
            os.kill(process.pid, signal.SIGTERM)
        for process in children:
            line = process.stdout.readline().strip() or "exited"
            latencies.append(time.monotonic() - sent)
            kind = line.split()[0]
            ends[kind] = ends.get(kind, 0) + 1
            if kind != "clean":
                print(line, flush=True)
            if kind == "exited":
                raise SystemExit("a training process exited")
    latencies.sort()
    median, worst = latencies[len(latencies) // 2], latencies[-1]
    print(f"ends: {ends}; stop latency median {median:.2f} s, max {worst:.2f} s")


if __name__ == "__main__":
    if sys.argv[1:2] == ["--child"]:
        child(*sys.argv[2:4])
    else:
        main()
