"""Example assemblies shipped with plugwork (`plugwork examples` lists them), and example
design tasks (tasks/: the paper's two sheets)."""

from __future__ import annotations

from pathlib import Path

from ..assembly import Assembly, load_assembly
from ..errors import AssemblyError

FOLDER = Path(__file__).parent


def example_names() -> list[str]:
    """The shipped example assemblies."""
    return sorted(p.stem for p in FOLDER.glob("*.yaml"))


def load_example(name: str) -> Assembly:
    """A shipped example assembly by name."""
    path = FOLDER / f"{name}.yaml"
    if not path.is_file():
        raise AssemblyError(f"no example named {name!r}; examples: {', '.join(example_names())}")
    return load_assembly(path)


TASKS = FOLDER / "tasks"


def task_names() -> list[str]:
    """The shipped design tasks."""
    return sorted(p.stem for p in TASKS.glob("*.yaml"))


def task_path(name_or_path: str) -> Path:
    """A design task file: a path, or the name of a shipped task (sheet1, sheet2)."""
    if name_or_path in task_names():
        return TASKS / f"{name_or_path}.yaml"
    return Path(name_or_path)
