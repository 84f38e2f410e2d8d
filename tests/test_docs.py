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


def test_every_public_class_and_function_has_a_docstring():
    """The reference is built from them: a public name without one is a gap in it."""
    import ast

    missing = []
    for path in sorted((ROOT / "src" / "plugwork").rglob("*.py")):
        tree = ast.parse(path.read_text())
        for node in tree.body:
            if isinstance(node, (ast.FunctionDef, ast.ClassDef)) and not node.name.startswith("_"):
                if ast.get_docstring(node) is None:
                    missing.append(f"{path.relative_to(ROOT)}: {node.name}")
                if isinstance(node, ast.ClassDef):
                    missing += [f"{path.relative_to(ROOT)}: {node.name}.{m.name}" for m in node.body
                                if isinstance(m, ast.FunctionDef) and not m.name.startswith("_") and ast.get_docstring(m) is None]
    assert not missing, "\n".join(missing)
