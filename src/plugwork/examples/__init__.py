"""Example assemblies shipped with plugwork (`plugwork examples` lists them)."""

from __future__ import annotations

from pathlib import Path

from ..bus.assembly import Assembly, load_assembly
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
