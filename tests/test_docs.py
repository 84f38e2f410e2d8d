"""The API reference builds from the docstrings, strictly (a broken reference or a module that
cannot be collected fails the build)."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_api_reference_builds_strictly(tmp_path):
    out = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(tmp_path / "site")],
                         cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
    page = (tmp_path / "site" / "api" / "pipeline" / "index.html").read_text()
    assert "build_robot" in page and "The whole pure part of the pipeline" in page  # a docstring, rendered
    for name in ("bus", "topology", "catalog", "model", "control", "runtime", "sim", "identify", "drawing", "service"):
        assert (tmp_path / "site" / "api" / name / "index.html").is_file(), name
