"""Mesh references of imported module libraries, made files that a catalog folder holds.

Published libraries name meshes as ROS does: `package://NAME/PATH`, found in the folder of
package NAME (given as `--package-path NAME=DIR`, the ROS package path's convention); as
Gazebo does: `model://NAME/PATH`, in model NAME's folder (`--package-path NAME=DIR`, else
NAME/ in a folder of GZ_SIM_RESOURCE_PATH or GAZEBO_MODEL_PATH, Gazebo's model paths); a
`file://` URI, or a path relative to the source file. The importer resolves each one and
refuses one that is missing or that MuJoCo cannot read, naming the file and the field; the
writer copies them beside the catalog files (meshes/MODULE/FILE), so that the folder
stands alone on another machine. MuJoCo reads binary STL, OBJ and MSH only; an ASCII STL
(which many libraries ship) or another format trimesh reads is written as binary STL.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Callable
from urllib.parse import unquote, urlsplit

from ..errors import CatalogError
from .schema import ModuleDescription

READABLE = (".obj", ".msh")  # what MuJoCo's mesh asset reads as published (and binary STL)


def resolve(mesh: str, source: Path, packages: dict[str, Path]) -> tuple[Path | None, str]:
    """The file a mesh reference names, or (None, why not)."""
    parts = urlsplit(mesh)
    if parts.scheme == "package":
        if parts.netloc not in packages:
            given = f" (given: {', '.join(sorted(packages))})" if packages else ""
            return None, (f"{mesh!r} is in package {parts.netloc!r}: say where it is with "
                          f"--package-path {parts.netloc}=DIR{given}")
        path = packages[parts.netloc] / unquote(parts.path).lstrip("/")
    elif parts.scheme == "model":
        folder = packages.get(parts.netloc) or _gazebo_model(parts.netloc)
        if folder is None:
            return None, (f"{mesh!r} is in model {parts.netloc!r}: say where it is with --package-path "
                          f"{parts.netloc}=DIR, or put its folder in one of {MODEL_PATHS[0]}")
        path = folder / unquote(parts.path).lstrip("/")
    elif parts.scheme == "file":
        path = Path(unquote(parts.path))
    elif parts.scheme and len(parts.scheme) > 1:  # (a one-letter scheme is a Windows drive)
        return None, f"{mesh!r}: a {parts.scheme}:// reference is not read (package://, model://, file:// and paths are)"
    else:
        path = source.parent / mesh
    if not path.is_file():
        return None, f"{mesh!r}: no such file {path}"
    return path.resolve(), ""


#: where Gazebo looks for model folders (Gazebo Sim's variable, then Gazebo classic's)
MODEL_PATHS = ("GZ_SIM_RESOURCE_PATH", "GAZEBO_MODEL_PATH")


def _gazebo_model(name: str) -> Path | None:
    """Model `name`'s folder on Gazebo's model paths (the first that has it)."""
    for variable in MODEL_PATHS:
        for folder in filter(None, os.environ.get(variable, "").split(os.pathsep)):
            if (Path(folder) / name).is_dir():
                return Path(folder) / name
    return None


def resolve_all(d: dict, source: Path, packages: dict[str, Path], where: str, need: Callable[[str, str], None]) -> None:
    """Every mesh of a converted description `d` made the absolute path of its file, in
    place; each one that cannot be is told to `need(where, why)`."""
    for i, body in enumerate(d.get("bodies") or []):
        for tag in ("visual", "collision"):
            for k, geometry in enumerate(body.get(tag) or []):
                shape = geometry.get("shape") or {}
                if shape.get("mesh") is None:
                    continue
                path, why = resolve(str(shape["mesh"]), source, packages)
                if path is None:
                    need(where, f"bodies.{i}.{tag}.{k}.shape.mesh: {why}")
                else:
                    shape["mesh"] = str(path)


def bundled(modules: list[ModuleDescription]) -> tuple[list[ModuleDescription], dict[str, bytes]]:
    """The descriptions with each mesh named meshes/MODULE/FILE (relative to the catalog
    folder), and the contents of those files."""
    files: dict[str, bytes] = {}
    out = []
    for m in modules:
        names: dict[str, str] = {}  # source file -> its name in the folder

        def moved(geometries):
            kept = []
            for g in geometries:
                if g.shape.mesh:
                    source = g.shape.mesh
                    if source not in names:
                        content, suffix = mujoco_mesh(Path(source))
                        name = f"meshes/{m.name}/{Path(source).stem}{suffix}"
                        if name in files:  # two files of one name in one module
                            name = f"meshes/{m.name}/{len(names)}_{Path(source).stem}{suffix}"
                        names[source] = name
                        files[name] = content
                    g = g.model_copy(update={"shape": g.shape.model_copy(update={"mesh": names[source]})})
                kept.append(g)
            return kept

        bodies = [b.model_copy(update={"visual": moved(b.visual), "collision": moved(b.collision)}) for b in m.bodies]
        out.append(m.model_copy(update={"bodies": bodies}) if names else m)
    return out, files


def mujoco_mesh(path: Path) -> tuple[bytes, str]:
    """A mesh file's contents as MuJoCo reads them, and their suffix: as it is when MuJoCo
    reads it, else converted by trimesh into binary STL."""
    data = path.read_bytes()
    suffix = path.suffix.lower()
    if suffix in READABLE or (suffix == ".stl" and _binary_stl(data)):
        return data, suffix
    try:
        import trimesh

        mesh = trimesh.load(path, force="mesh")
        if len(mesh.faces) == 0:
            raise ValueError("no faces")
        return mesh.export(file_type="stl"), ".stl"
    except Exception as e:  # trimesh raises what its readers raise
        raise CatalogError(f"mesh {path}: MuJoCo reads binary STL, OBJ and MSH, and trimesh cannot convert this "
                           f"one ({type(e).__name__}: {e})") from None


def _binary_stl(data: bytes) -> bool:
    """Whether `data` is a binary STL: an 80-byte header, a count, 50 bytes per triangle."""
    return len(data) >= 84 and len(data) == 84 + 50 * int.from_bytes(data[80:84], "little")
