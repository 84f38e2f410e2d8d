"""Reading YAML/JSON documents with errors that name file and field; writing files all-or-nothing.

A model is several files (URDF, SRDF, MJCF, network.json) that only make sense together,
so a set of files is published as one version: written and synced into its own folder,
then made current by replacing one symlink (``current``), which is atomic. A reader that
resolves ``current`` once sees one robot's files, whatever is published meanwhile, and a
crash at any moment leaves ``current`` on a complete version.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from .errors import PlugworkError
from .limits import MAX_DOCUMENT_BYTES

M = TypeVar("M", bound=BaseModel)

try:  # the C loader is several times faster on catalog files
    _YamlLoader = yaml.CSafeLoader
except AttributeError:  # pragma: no cover - PyYAML built without libyaml
    _YamlLoader = yaml.SafeLoader

#: the pointer to the current version inside a published folder
CURRENT = "current"


def field_path(loc: tuple) -> str:
    """A pydantic error's location as the dotted path a person finds in the file (levels.0.stiffness)."""
    return ".".join(str(p) for p in loc) or "(top level)"


def read_document(path: Path | str, error: type[PlugworkError]) -> object:
    """Parse a .json file as JSON and anything else as YAML."""
    path = Path(path)
    try:
        if path.stat().st_size > MAX_DOCUMENT_BYTES:
            raise error(f"{path}: larger than {MAX_DOCUMENT_BYTES // 2**20} MiB, the most plugwork reads")
        text = path.read_text()
    except OSError as e:
        raise error(f"{path}: cannot read: {e.strerror}") from None
    except UnicodeDecodeError as e:
        raise error(f"{path}: not UTF-8 text: {e.reason} at byte {e.start}") from None
    try:
        return json.loads(text) if path.suffix == ".json" else yaml.load(text, Loader=_YamlLoader)
    except json.JSONDecodeError as e:
        raise error(f"{path}: not valid JSON: {e}") from None
    except (yaml.YAMLError, RecursionError) as e:
        raise error(f"{path}: not valid YAML: {e}") from None


def validate(model: type[M], data: object, source: str, error: type[PlugworkError], where=field_path) -> M:
    """`where` turns a pydantic location into words (the snapshot names slave positions)."""
    try:
        return model.model_validate(data)
    except ValidationError as e:
        lines = [f"{source}: {where(err['loc'])}: {err['msg'].removeprefix('Value error, ')}" for err in e.errors()]
        raise error("\n".join(lines)) from None


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def ensure_folder(folder: Path, what: str = "output folder") -> Path:
    """Create `folder` (and parents) or say in one line why it cannot be."""
    folder = Path(folder)
    for p in (folder, *folder.parents):
        if p.exists() or p.is_symlink():
            if not p.is_dir():
                raise PlugworkError(f"{what} {folder}: {p} exists and is not a folder")
            break
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise PlugworkError(f"{what} {folder}: cannot create it: {e.strerror}") from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise PlugworkError(f"{what} {folder}: not writable")
    return folder


def _stage(folder: Path, name: str, content: str | bytes, mode: int) -> Path:
    fd, tmp = tempfile.mkstemp(prefix=f".{name}.", dir=folder)
    try:
        with os.fdopen(fd, "wb" if isinstance(content, bytes) else "w") as fh:
            fh.write(content)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, mode)
    except BaseException:
        os.unlink(tmp)
        raise
    return Path(tmp)


def write_all(folder: Path, files: dict[str, str | bytes]) -> list[Path]:
    """Write every file (text or bytes; a name may hold subfolders) to a temporary name
    first, then rename them all into place (modes as an ordinary file gets: 0644 under the
    usual umask)."""
    folder = ensure_folder(Path(folder))
    mode = 0o666 & ~_umask()
    staged: list[tuple[Path, Path]] = []
    try:
        for name, content in files.items():
            final = folder / name
            where = ensure_folder(final.parent) if final.parent != folder else folder
            staged.append((_stage(where, final.name, content, mode), final))
    except OSError as e:
        for tmp, _ in staged:
            tmp.unlink(missing_ok=True)
        raise PlugworkError(f"{folder}: cannot write: {e.strerror}") from None
    for tmp, final in staged:
        os.replace(tmp, final)
    for where in {final.parent for _, final in staged} | {folder}:
        _fsync_dir(where)
    return [final for _, final in staged]


def publish_version(root: Path, name: str, files: dict[str, str]) -> Path:
    """Write `files` into `root/name` (complete and synced before anything points at it),
    then switch `root/current` to it atomically. Returns the version folder."""
    root = ensure_folder(Path(root))
    final = root / name
    if final.exists():
        raise PlugworkError(f"{final}: a version of that name already exists")
    remove_leftovers(root)
    staging = Path(tempfile.mkdtemp(prefix=f".{name}.{os.getpid()}.", dir=root))
    try:
        os.chmod(staging, 0o777 & ~_umask())
        write_all(staging, files)
        os.rename(staging, final)
        _fsync_dir(root)  # the version is in place before anything points at it
        link = root / f".{CURRENT}.{os.getpid()}"
        link.unlink(missing_ok=True)
        os.symlink(name, link)
        os.replace(link, root / CURRENT)
        _fsync_dir(root)
    except OSError as e:
        shutil.rmtree(staging, ignore_errors=True)
        raise PlugworkError(f"{root}: cannot write version {name}: {e.strerror}") from None
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return final


def remove_leftovers(root: Path) -> list[Path]:
    """Staging folders and links of writers that died mid-way (killed, or the power went):
    never pointed at, so never read, but not to be left lying around."""
    removed = []
    for p in Path(root).iterdir():
        parts = p.name.split(".")
        # .NAME.PID.RANDOM (a staging folder) or .current.PID (a link about to be switched)
        pid = parts[2] if len(parts) == 4 and p.is_dir() and not p.is_symlink() else (
            parts[2] if len(parts) == 3 and parts[1] == CURRENT and p.is_symlink() else None)
        if p.name.startswith(".") and pid is not None and pid.isdigit() and not _alive(int(pid)):
            if p.is_symlink():
                p.unlink(missing_ok=True)
            else:
                shutil.rmtree(p, ignore_errors=True)
            removed.append(p)
    return removed


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _versions(root: Path) -> dict[int, Path]:
    """The version folders in `root` (``v0001``, ``v002_5dof``…) by number."""
    found = {}
    if Path(root).is_dir():
        for p in Path(root).iterdir():
            digits = p.name[1:].split("_", 1)[0]
            if p.name.startswith("v") and digits.isdigit() and p.is_dir() and not p.is_symlink():
                found[int(digits)] = p
    return found


def next_version_number(root: Path) -> int:
    """One more than the highest version folder in `root` (1 for an empty or new folder)."""
    return max(_versions(root), default=0) + 1


def publish_files(root: Path, files: dict[str, str], *, keep: int = 3) -> Path:
    """`discover --out`: a new version ``vNNNN`` made current (read it as ``root/current/…``).
    Versions older than the last `keep` are removed."""
    root = ensure_folder(Path(root))
    n = next_version_number(root)
    folder = publish_version(root, f"v{n:04d}", files)
    for k, p in _versions(root).items():
        if k <= n - keep:
            shutil.rmtree(p, ignore_errors=True)
    return folder
