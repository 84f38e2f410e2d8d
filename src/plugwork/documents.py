"""Reading YAML/JSON documents and validating them, with errors that name file and field."""

from __future__ import annotations

import json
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
