"""How long ``platform import`` takes to load an archive into a fresh local store.

Imports the archive (by default the reference runs behind REPRODUCTION.md, ``results/
reference``) into a new sqlite store in a temporary folder, in a fresh process, and prints the
seconds, the runs imported and the metric points the store then holds; with ``--json`` its last
line is ``{"import_s": ...}`` for `versus.py`:

    python benchmarks/import_archive.py [--archive results/reference]
    python benchmarks/versus.py ../baseline --pairs 2 -- benchmarks/import_archive.py --json
"""

import argparse
import json
import os
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--archive", type=Path, default=ROOT / "results" / "reference")
    parser.add_argument("--json", action="store_true", help="end with a JSON line of seconds")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "SWARMCOMM_RESULTS": tmp, "MLFLOW_DISABLE_TELEMETRY": "true"}
        command = [sys.executable, "-m", "swarmcomm.cli", "import", str(args.archive)]
        start = time.perf_counter()
        done = subprocess.run(command, env=env, capture_output=True, text=True, check=False)
        seconds = time.perf_counter() - start
        if done.returncode != 0:
            sys.exit(f"platform import failed:\n{done.stderr[-2000:]}")
        with sqlite3.connect(Path(tmp) / "mlflow.db") as connection:
            runs = connection.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
            points = connection.execute("SELECT COUNT(*) FROM metrics").fetchone()[0]
    print(f"imported {args.archive}: {seconds:.1f} s ({runs} runs, {points:,} metric points)")
    if args.json:
        print(json.dumps({"import_s": seconds}))


if __name__ == "__main__":
    main()
