"""Reading YAML/JSON documents with errors that name file and field; writing files all-or-nothing."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from .errors import PlugworkError

M = TypeVar("M", bound=BaseModel)


def field_path(loc: tuple) -> str:
    return ".".join(str(p) for p in loc) or "(top level)"


def read_document(path: Path | str, error: type[PlugworkError]) -> object:
    """Parse a .json file as JSON and anything else as YAML."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise error(f"{path}: cannot read: {e.strerror}") from None
    try:
        return json.loads(text) if path.suffix == ".json" else yaml.safe_load(text)
    except json.JSONDecodeError as e:
        raise error(f"{path}: not valid JSON: {e}") from None
    except yaml.YAMLError as e:
        raise error(f"{path}: not valid YAML: {e}") from None


def validate(model: type[M], data: object, source: str, error: type[PlugworkError], where=field_path) -> M:
    """`where` turns a pydantic location into words (the snapshot names slave positions)."""
    try:
        return model.model_validate(data)
    except ValidationError as e:
        raise error("\n".join(f"{source}: {where(err['loc'])}: {err['msg']}" for err in e.errors())) from None


def write_all(folder: Path, files: dict[str, str]) -> list[Path]:
    """Write every file to a temporary name first, then rename them all into place."""
    folder.mkdir(parents=True, exist_ok=True)
    staged: list[tuple[str, Path]] = []
    try:
        for name, text in files.items():
            fd, tmp = tempfile.mkstemp(prefix=f".{name}.", dir=folder)
            with os.fdopen(fd, "w") as fh:
                fh.write(text)
            staged.append((tmp, folder / name))
    except BaseException:
        for tmp, _ in staged:
            os.unlink(tmp)
        raise
    for tmp, final in staged:
        os.replace(tmp, final)
    return [final for _, final in staged]
