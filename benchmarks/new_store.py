"""How long opening a new local store takes: MLflow migrating a fresh sqlite file against a
copy of the empty schema (`swarmcomm.runs.schema_template`).

Each round opens new stores in fresh processes (so no engine or import is cached): one with
no template reachable (MLflow migrates), one with the template already made (a copy). The
times are of ``open_store`` alone, imports excluded.

    python benchmarks/new_store.py --rounds 5
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

OPEN = """
import sys, time
from swarmcomm.runs.tracking import open_store, sqlite_uri
began = time.perf_counter()
open_store(sqlite_uri(__import__("pathlib").Path(sys.argv[1]))).search_experiments()
print(time.perf_counter() - began)
"""


def open_new_store(db: Path, cache: Path) -> float:
    """Seconds to open the new store ``db`` in a new process whose cache folder is ``cache``."""
    env = {**os.environ, "XDG_CACHE_HOME": str(cache), "MLFLOW_DISABLE_TELEMETRY": "true"}
    out = subprocess.run(
        [sys.executable, "-c", OPEN, str(db)], env=env, capture_output=True, text=True, check=True
    )
    return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    migrated, copied = [], []
    with tempfile.TemporaryDirectory() as scratch:
        root = Path(scratch)
        (root / "no-cache").write_text("")  # a file: no template can be made under it
        open_new_store(root / "warm" / "mlflow.db", root / "cache")  # makes the template
        for i in range(args.rounds):
            migrated.append(open_new_store(root / f"m{i}" / "mlflow.db", root / "no-cache"))
            copied.append(open_new_store(root / f"c{i}" / "mlflow.db", root / "cache"))
    print(f"MLflow migrates a new file:  median {statistics.median(migrated):.2f} s")
    print(f"copy of the empty schema:    median {statistics.median(copied):.2f} s")
    print(f"rounds: {args.rounds}; each a new process, imports not counted")


if __name__ == "__main__":
    main()
