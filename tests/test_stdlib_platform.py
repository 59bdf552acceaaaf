"""`platform/` is a source root, not a package: the standard library's platform must still work."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_stdlib_platform_importable_from_repo_root():
    code = "import platform, uuid; print(platform.system()); import swarmcomm"
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip()
    assert not (ROOT / "platform" / "__init__.py").exists()
