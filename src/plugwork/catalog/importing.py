"""Module descriptions from other tools, as plugwork catalog files.

Three sources:

- ``timor``: TUM Timor's JSON module database. It is a list of modules, each with a
  `header`, `bodies` and `joints`. A body has its `mass`, `r_com` and an `inertia` about its
  CoM, and `connectors` with a 4×4 `pose`, `gender`, `type` and `size`. A joint has
  `poseParent`, `poseChild` and `limits`.
- ``concert``: IIT's modular_hhcm module files (the CONCERT modules).
  - The JSON ones have a `Header`, `Bodies` (with `Geometry` and `Connectors`) and `Joints`
    (`pose_parent`, `pose_child`, snake_case `limits`): Timor's layout, other key names.
  - The YAML ones have a `type`, `kinematics` (joint proximal and distal poses, or a link's
    pose), `actuator_data` and `dynamics` for body_1 and body_2.

- ``esi``: a vendor's EtherCAT Slave Information file (ETG.2000 XML), read by `esi`: the
  electronics of each device (identity, ports, mailbox, PDOs, CiA 402 units), to which the
  mapping adds the mechanics; the description matches the slave by vendor and product code.

Neither mechanical source describes what a plugwork catalog needs to recognise a module on the bus:
its identifier (product code) and its ESC wiring. A mapping file supplies them, per source
module; `escs: chain` wires one ESC with port 0 on the input and the outputs on ports 1, 2,
3. Neither gives an acceleration limit either. Anything missing, and anything with no
counterpart (a hermaphroditic connector, an unbounded joint), is reported by file and field.
Nothing is guessed, and nothing is written unless every module converts. What has a
default, such as a missing rotor inertia, is said in the returned notes.

Frames follow each source's convention.

- **timor**: a connector's frame points away from its body, and two mated connectors face
  each other, turned by π about X. plugwork's input frame is therefore the Timor input
  connector turned by π about X.
- **concert**: the input connector's frame is the module's input frame. In the YAML files
  body_1 is expressed in that frame and body_2 in the joint's frame (the URDF convention);
  the input is female and the output male.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from ..errors import CatalogError
from ..spatial import transform, xyz_rpy
from .meshes import bundled, resolve_all
from .schema import ModuleDescription

FORMATS = ("timor", "concert", "esi")
_FLIP = np.diag([1.0, -1.0, -1.0, 1.0])  # π about X


@dataclass
class Mapping:
    """What the sources cannot say, per source module ID (a Timor header ID, a CONCERT file's
    stem): identifier, escs, and optionally name, kind, acceleration, home, summary; plus
    `sizes` and `types` that translate connector sizes and types."""

    modules: dict = field(default_factory=dict)
    sizes: dict = field(default_factory=dict)
    types: dict = field(default_factory=dict)
    source: Path | None = None  # the file: meshes it names by a relative path are beside it

    @classmethod
    def load(cls, path: Path | None) -> "Mapping":
        """A mapping file (none: an empty mapping); errors name the file."""
        if path is None:
            return cls()
        try:
            data = yaml.safe_load(Path(path).read_text()) or {}
        except (OSError, yaml.YAMLError) as e:
            raise CatalogError(f"{path}: cannot read the mapping: {e}") from None
        if not isinstance(data, dict):
            raise CatalogError(f"{path}: a mapping file is a YAML mapping (modules, sizes, types)")
        return cls({str(k): v for k, v in (data.get("modules") or {}).items()},
                   {str(k): v for k, v in (data.get("sizes") or {}).items()},
                   {str(k): v for k, v in (data.get("types") or {}).items()}, Path(path))


class _Problems:
    def __init__(self) -> None:
        self.errors: list[str] = []
        self.notes: list[str] = []

    def need(self, where: str, why: str) -> None:
        self.errors.append(f"{where}: {why}")


def import_modules(fmt: str, files: list[Path], mapping: Mapping, devices: tuple[str, ...] = (),
                   packages: dict[str, Path] | None = None) -> tuple[list[ModuleDescription], list[str]]:
    """The plugwork descriptions of every module in `files` (of an ESI file: of `devices`,
    by type name; none given: every device), and notes on defaults taken. Meshes are
    resolved (`packages`: the folder of each package a package:// reference names) to
    their files, which write_catalog copies. Raises CatalogError listing every problem
    (file and field) when any module cannot be converted whole."""
    if fmt not in FORMATS:
        raise CatalogError(f"format {fmt!r}: one of {', '.join(FORMATS)}")
    problems = _Problems()
    if fmt == "esi":
        return _validated(_esi(list(map(Path, files)), mapping, devices, problems, packages or {}), problems)
    raw: list[tuple[str, str, dict, Path]] = []  # (where, source ID, converted dict, its file)
    for path in map(Path, files):
        try:
            text = path.read_text()
        except OSError as e:
            problems.need(str(path), f"cannot read: {e.strerror}")
            continue
        if fmt == "timor":
            try:
                data = json.loads(text)
            except json.JSONDecodeError as e:
                problems.need(str(path), f"not JSON: {e}")
                continue
            for k, module in enumerate(data if isinstance(data, list) else [data]):
                where = f"{path}: module {k}"
                converted = _timor(module, where, mapping, problems)
                if converted is not None:
                    raw.append((where, str(module.get("header", {}).get("ID", k)), converted, path))
        else:
            try:
                data = json.loads(text) if path.suffix == ".json" else yaml.safe_load(text)
            except (json.JSONDecodeError, yaml.YAMLError) as e:
                problems.need(str(path), f"not {'JSON' if path.suffix == '.json' else 'YAML'}: {e}")
                continue
            if path.suffix == ".json":  # CONCERT's JSON modules: Timor's layout, other key names
                converted = _timor(_concert_json(data), str(path), mapping, problems, path.stem, flip=False)
            else:
                converted = _concert(data, str(path), path.stem, mapping, problems)
            if converted is not None:
                raw.append((str(path), path.stem, converted, path))
    complete = []
    for where, source_id, d, path in raw:
        before = len(problems.errors)
        _complete(d, where, source_id, mapping, problems)
        resolve_all(d, path, packages or {}, where, problems.need)
        if len(problems.errors) == before:  # else validation would only repeat what is missing
            complete.append((where, d))
    return _validated(complete, problems)


def _validated(raw: list[tuple[str, dict]], problems: _Problems) -> tuple[list[ModuleDescription], list[str]]:
    out = []
    for where, d in raw:
        try:
            out.append(ModuleDescription.model_validate(d))
        except Exception as e:  # pydantic's ValidationError: field by field
            errors = getattr(e, "errors", None)
            for err in (errors() if callable(errors) else [{"loc": (), "msg": str(e)}]):
                problems.need(where, f"{'.'.join(str(x) for x in err['loc']) or 'module'}: {err['msg']}")
    if problems.errors:
        raise CatalogError("cannot import:\n  " + "\n  ".join(problems.errors))
    return out, problems.notes


def _esi(files: list[Path], mapping: Mapping, wanted: tuple[str, ...], problems: _Problems,
         packages: dict[str, Path]) -> list[tuple[str, dict]]:
    """Each chosen device of the ESI files, described with its mapping entry (its meshes are
    the mapping's: resolved beside the mapping file). Of a type listed in several revisions,
    the revisions the mapping names (TYPE@0xREV), else the newest."""
    from .esi import EsiError, describe, read_esi

    out, seen = [], set()
    for path in files:
        try:
            devices = read_esi(path)
        except EsiError as e:
            problems.errors.append(str(e))
            continue
        types: dict[str, list] = {}
        for d in devices:
            if not wanted or d.type in wanted:
                types.setdefault(d.type, []).append(d)
        seen |= set(types)
        for kind, revisions in types.items():
            chosen = [d for d in revisions if d.key in mapping.modules]
            if not chosen:
                chosen = [max(revisions, key=lambda d: d.revision)]
                if len(revisions) > 1:
                    problems.notes.append(
                        f"{path}: {kind}: revisions {', '.join(f'0x{d.revision:08X}' for d in revisions)}; the description "
                        f"is the newest's (0x{chosen[0].revision:08X}) and matches only it (map {kind}@0xREVISION for another)")
            for d in chosen:
                where = f"{path}: {d.key}"
                given = mapping.modules.get(d.key, mapping.modules.get(d.type))
                if given is None:
                    problems.need(where, f"not in the mapping file: describe it under modules.{d.type} (identifier, ports, "
                                  "connectors, bodies, joint), or choose other devices with --device")
                    continue
                before = len(problems.errors)
                desc = describe(d, given, where, problems.need, problems.notes.append)
                if desc is not None:
                    entry = d.key if d.key in mapping.modules else d.type
                    resolve_all(desc, mapping.source or path, packages, f"{mapping.source}: modules.{entry}", problems.need)
                if len(problems.errors) == before:
                    out.append((where, desc))
    for kind in sorted(set(wanted) - seen):
        problems.errors.append(f"--device {kind}: no device of that type in {', '.join(map(str, files))}")
    return out


# mapping and wiring -----------------------------------------------------------------------------
def _complete(d: dict, where: str, source_id: str, mapping: Mapping, problems: _Problems) -> None:
    """Identifier, ESC wiring, name and limits the source has no place for, from the mapping."""
    given = mapping.modules.get(source_id) or {}
    hint = f"give it in the mapping file under modules.{source_id}"
    if "identifier" in given:
        d["identifier"] = given["identifier"]
    else:
        problems.need(where, f"identifier: the source has no product identity; {hint}.identifier")
    d["name"] = given.get("name", d["name"])
    d["kind"] = given.get("kind", d["kind"])
    d["summary"] = given.get("summary", d["summary"])
    escs = given.get("escs")
    if escs == "chain":
        ports = {0: d["_input"] or "master"}
        ports.update({k: c["name"] for k, c in enumerate((c for c in d["connectors"] if c["name"] != d["_input"]), start=1)})
        d["escs"] = [{"implemented": sorted(ports), "ports": ports}]
    elif escs is not None:
        d["escs"] = escs
    else:
        problems.need(where, f"escs: the source describes no ESC wiring; {hint}.escs (or escs: chain)")
    if "joint" in d:
        limits = d["joint"]["limits"]
        if "acceleration" in given:
            limits["acceleration"] = given["acceleration"]
        if not np.isfinite(limits.get("acceleration", np.inf)):
            problems.need(where, f"joint.limits.acceleration: none in the source; {hint}.acceleration")
            limits["acceleration"] = 1.0
        if "home" in given:
            d["joint"]["home"] = given["home"]
        if not d["joint"].get("rotor_inertia"):
            problems.notes.append(f"{where}: joint.rotor_inertia: none in the source, 0 written")
    for c in d["connectors"]:
        if c["size"] in mapping.sizes:
            c["size"] = mapping.sizes[c["size"]]
        if c["type"] in mapping.types:
            c["type"] = mapping.types[c["type"]]
    d.pop("_input")


def _clean(values) -> list[float]:
    """Floats, with the rounding of a half turn (sin π ≈ 1e-16) written as the zero it is."""
    return [0.0 if abs(v) < 1e-14 else float(v) for v in np.ravel(values)]


def _pose(T: np.ndarray) -> dict:
    xyz, rpy = xyz_rpy(T)
    return {"xyz": _clean(xyz), "rpy": _clean(rpy)}


def _moved_body(name: str, mass: float, com, inertia, T: np.ndarray) -> dict:
    """A body's inertial data re-expressed in the frame where T places its source frame."""
    R = T[:3, :3]
    c = R @ np.asarray(com, float) + T[:3, 3]
    I = R @ np.asarray(inertia, float) @ R.T
    I = np.reshape(_clean(I), (3, 3))
    return {"name": name, "mass": float(mass), "com": _clean(c),
            "inertia": {"ixx": I[0, 0], "iyy": I[1, 1], "izz": I[2, 2], "ixy": I[0, 1], "ixz": I[0, 2], "iyz": I[1, 2]}}


# Timor ---------------------------------------------------------------------------------------------
def _matrix(value, where: str, problems: _Problems) -> np.ndarray | None:
    T = np.asarray(value if value is not None else np.eye(4), float)
    if T.shape != (4, 4) or not np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-6):
        problems.need(where, "not a 4×4 homogeneous transform")
        return None
    return T


def _timor(module: dict, where: str, mapping: Mapping, problems: _Problems, ident: str | None = None,
           flip: bool = True) -> dict | None:
    """`flip`: the input connector points away from its body (Timor), so plugwork's input
    frame is it turned by π about X; CONCERT's JSON gives the input frame itself."""
    header = module.get("header") or {}
    ident = str(header.get("ID", "")) if ident is None else ident
    bodies = module.get("bodies") or []
    joints = module.get("joints") or []
    if not bodies:
        problems.need(where, "bodies: none")
        return None
    if len(joints) > 1:
        problems.need(where, f"joints: {len(joints)} joints in one module; a plugwork module has at most one")
        return None
    by_id = {str(b.get("ID")): b for b in bodies}
    connectors = [(str(b.get("ID")), c) for b in bodies for c in (b.get("connectors") or [])]
    tcps = [(b, c) for b, c in connectors if c.get("type") == "eef"]
    base = [(b, c) for b, c in connectors if c.get("type") == "base"]
    mating = [(b, c) for b, c in connectors if c.get("type") not in ("eef", "base")]
    for b, c in connectors:
        if str(c.get("gender", "h"))[0] == "h" and c.get("type") not in ("eef", "base"):
            problems.need(f"{where}: body {b}: connector {c.get('ID')}", "gender: hermaphroditic has no counterpart "
                          "(plugwork connectors are male or female)")
    females = [(b, c) for b, c in mating if str(c.get("gender"))[0] == "f"]
    wanted = (mapping.modules.get(ident) or {}).get("input")
    if base:
        inp = None
        root_body, F_in = base[0][0], np.eye(4)
    else:
        chosen = [x for x in females if x[1].get("ID") == wanted] if wanted else females
        if len(chosen) != 1:
            problems.need(where, f"connectors: {len(chosen)} female connectors; name the input one in the mapping "
                          f"under modules.{ident}.input")
            return None
        inp = chosen[0]
        T = _matrix(inp[1].get("pose"), f"{where}: connector {inp[1].get('ID')}: pose", problems)
        if T is None:
            return None
        root_body, F_in = inp[0], T @ _FLIP if flip else T
    frame_of: dict[str, np.ndarray] = {root_body: np.linalg.inv(F_in)}  # source body frame -> plugwork body frame
    d: dict = {"name": ident, "kind": "joint" if joints else ("base" if base else "link"), "summary": str(header.get("name", "")),
               "connectors": [], "bodies": [], "_input": None}
    if joints:
        j = joints[0]
        jw = f"{where}: joint {j.get('ID')}"
        parent, child = str(j.get("parent")), str(j.get("child"))
        if parent != root_body or child not in by_id:
            problems.need(jw, f"parent/child: the input must be on the joint's parent body ({parent}), the child a body "
                          f"of the module ({child})")
            return None
        p2j = _matrix(j.get("poseParent", j.get("parent2joint")), f"{jw}: poseParent", problems)
        j2c = _matrix(j.get("poseChild", j.get("joint2child")), f"{jw}: poseChild", problems)
        if p2j is None or j2c is None:
            return None
        frame_of[child] = j2c
        limits = j.get("limits") or {}
        lower, upper = limits.get("positionLower", limits.get("lower")), limits.get("positionUpper", limits.get("upper"))
        if lower is None or upper is None or not (np.isfinite(lower) and np.isfinite(upper)):
            problems.need(jw, "limits.positionLower/positionUpper: a plugwork joint has finite position limits")
            return None
        kind = str(j.get("type", "revolute"))
        if kind not in ("revolute", "prismatic"):
            problems.need(jw, f"type: {kind!r} has no counterpart (revolute or prismatic)")
            return None
        d["joint"] = {
            "type": kind, "parent": "proximal", "child": "distal", "origin": _pose(frame_of[root_body] @ p2j),
            "limits": {"lower": lower, "upper": upper, "velocity": limits.get("velocity", limits.get("velocity_limit")),
                       "acceleration": limits.get("acceleration", np.inf),
                       "effort": limits.get("peakTorque", limits.get("torque_limit"))},
            "gear_ratio": j.get("gearRatio", j.get("gear_ratio", 1.0)),
            "rotor_inertia": j.get("motorInertia", j.get("motor_inertia", 0.0)),
            "friction": {"viscous": j.get("frictionViscous", j.get("friction_viscous", 0.0)),
                         "coulomb": j.get("frictionCoulomb", j.get("friction_coulomb", 0.0))},
            "home": min(max(0.0, lower), upper),
        }
        names = {root_body: "proximal", child: "distal"}
    else:
        if len(bodies) != 1:
            problems.need(where, f"bodies: {len(bodies)} bodies without a joint; a plugwork module then has one")
            return None
        names = {root_body: "body"}
    for bid, b in by_id.items():
        if bid not in frame_of:
            problems.need(f"{where}: body {bid}", "not the joint's parent or child: no plugwork counterpart")
            continue
        T = frame_of[bid]
        body = _moved_body(names[bid], b.get("mass", 0.0), b.get("r_com", (0, 0, 0)), b.get("inertia", np.zeros((3, 3))), T)
        for tag in ("collision", "visual"):
            body[tag] = [g for g in (_timor_geometry(x, f"{where}: body {bid}: {tag}", T, problems)
                                     for x in _as_list(b.get(tag))) if g is not None]
        d["bodies"].append(body)
    for bid, c in mating:
        if bid not in frame_of:
            continue
        cw = f"{where}: body {bid}: connector {c.get('ID')}"
        gender = {"f": "female", "m": "male"}.get(str(c.get("gender", "h"))[0])
        size = c.get("size")
        size = str(size[0] if isinstance(size, (list, tuple)) and len(size) == 1 else size)
        if size not in mapping.sizes and size not in ("small", "medium", "large"):
            problems.need(cw, f"size: {size!r} has no plugwork size; map it under sizes: {{{size!r}: medium}}")
        is_input = inp is not None and c is inp[1]
        T = _matrix(c.get("pose"), f"{cw}: pose", problems)
        if T is None or gender is None:
            continue
        d["connectors"].append({"name": str(c.get("ID")), "body": names[bid], "gender": gender, "type": str(c.get("type", "")),
                                "size": size, "pose": _pose(np.eye(4) if is_input else frame_of[bid] @ T)})
        if is_input:
            d["_input"] = str(c.get("ID"))
    if tcps:
        bid, c = tcps[0]
        T = _matrix(c.get("pose"), f"{where}: connector {c.get('ID')}: pose", problems)
        if T is not None and bid in frame_of:
            d["tcp"] = {"body": names[bid], "pose": _pose(frame_of[bid] @ T)}
            d["kind"] = "end_effector"
    return d


def _as_list(value) -> list:
    return [] if value is None else value if isinstance(value, list) else [value]


def _timor_geometry(g: dict, where: str, T: np.ndarray, problems: _Problems) -> dict | None:
    kind, p = g.get("type"), g.get("parameters") or {}
    pose = _matrix(g.get("pose"), f"{where}: pose", problems)
    if pose is None:
        return None
    if kind == "box":
        shape = {"box": [p["x"], p["y"], p["z"]]}
    elif kind == "cylinder":
        shape = {"cylinder": [p.get("r", p.get("radius")), p.get("z", p.get("length"))]}
    elif kind == "sphere":
        shape = {"sphere": p["r"]}
    elif kind == "mesh":
        shape = {"mesh": str(p["file"]), "scale": list(np.broadcast_to(np.asarray(p.get("scale", 1.0), float), 3))}
    elif kind == "empty":
        return None
    else:
        problems.need(where, f"type: {kind!r} has no plugwork shape")
        return None
    return {"shape": shape, "origin": _pose(T @ pose)}


# CONCERT (modular_hhcm) -------------------------------------------------------------------------------
def _concert_json(data) -> dict:
    """A CONCERT JSON module (Header, Bodies with Geometry and Connectors, Joints with
    pose_parent, pose_child and snake_case limits) in the Timor layout `_timor` reads."""
    if not isinstance(data, dict):
        return {}
    bodies = []
    for b in data.get("Bodies") or []:
        geometry = b.get("Geometry") or {}
        bodies.append({"ID": b.get("ID"), "mass": b.get("mass"), "inertia": b.get("inertia"), "r_com": b.get("r_com"),
                       "connectors": b.get("Connectors") or [], "visual": geometry.get("Visual"),
                       "collision": geometry.get("Collision")})
    joints = []
    for j in data.get("Joints") or []:
        lim = j.get("limits") or {}
        acceleration = lim.get("acceleration")
        joints.append({"ID": j.get("ID"), "parent": j.get("parent"), "child": j.get("child"), "type": j.get("type"),
                       "poseParent": j.get("pose_parent"), "poseChild": j.get("pose_child"),
                       "limits": {"positionLower": lim.get("position_lower"), "positionUpper": lim.get("position_upper"),
                                  "peakTorque": lim.get("peak_torque"), "velocity": lim.get("velocity"),
                                  "acceleration": np.inf if acceleration is None else acceleration},
                       "gearRatio": j.get("gear_ratio", 1.0), "motorInertia": j.get("motor_inertia", 0.0),
                       "frictionCoulomb": j.get("friction_coulomb", 0.0), "frictionViscous": j.get("friction_viscous", 0.0)})
    return {"header": data.get("Header") or {}, "bodies": bodies, "joints": joints}


def _xyzrpy(d: dict | None) -> np.ndarray:
    d = d or {}
    return transform([d.get("x", 0.0), d.get("y", 0.0), d.get("z", 0.0)],
                     [d.get("roll", 0.0), d.get("pitch", 0.0), d.get("yaw", 0.0)])


def _concert(data, where: str, stem: str, mapping: Mapping, problems: _Problems) -> dict | None:
    if not isinstance(data, dict):
        problems.need(where, "not a module description (a YAML mapping)")
        return None
    kind = data.get("type")
    dynamics = data.get("dynamics") or {}
    if data.get("kinematics_convention") not in (None, "urdf"):
        problems.need(where, f"kinematics_convention: {data.get('kinematics_convention')!r}; only urdf is read")
        return None
    size = str(data.get("size", "medium"))
    if size not in mapping.sizes and size not in ("small", "medium", "large"):
        problems.need(where, f"size: {size!r} has no plugwork size; map it under sizes: {{{size!r}: medium}}")

    def body(key: str, name: str) -> dict | None:
        b = dynamics.get(key)
        if not b:
            problems.need(where, f"dynamics.{key}: missing")
            return None
        t, c = b.get("inertia_tensor") or {}, b.get("CoM") or {}
        I = np.array([[t.get("I_xx", 0), t.get("I_xy", 0), t.get("I_xz", 0)],
                      [t.get("I_xy", 0), t.get("I_yy", 0), t.get("I_yz", 0)],
                      [t.get("I_xz", 0), t.get("I_yz", 0), t.get("I_zz", 0)]], float)
        out = _moved_body(name, b.get("mass", 0.0), [c.get("x", 0), c.get("y", 0), c.get("z", 0)], I, np.eye(4))
        for tag in ("collision", "visual"):
            g = (data.get(tag) or {}).get(key)
            if g and g.get("type") == "mesh":
                params = g.get("parameters") or {}
                out[tag] = [{"shape": {"mesh": str(params.get("file")), "scale": list(params.get("scale", [1, 1, 1]))},
                             "origin": _pose(_xyzrpy(g.get("pose")))}]
            elif g:
                problems.notes.append(f"{where}: {tag}.{key}: a {g.get('type')!r} geometry is not read (meshes are)")
        return out

    d: dict = {"name": stem, "kind": str(kind), "summary": "", "bodies": [], "connectors": [], "_input": "input"}
    if kind == "joint":
        act = data.get("actuator_data") or {}
        joint = (data.get("kinematics") or {}).get("joint") or {}
        proximal, distal = body("body_1", "proximal"), body("body_2", "distal")
        if proximal is None or distal is None:
            return None
        d["bodies"] = [proximal, distal]
        kind_j = act.get("type", "revolute")
        if kind_j not in ("revolute", "prismatic"):
            problems.need(where, f"actuator_data.type: {kind_j!r} has no counterpart (revolute or prismatic)")
            return None
        d["joint"] = {"type": kind_j, "parent": "proximal", "child": "distal", "origin": _pose(_xyzrpy(joint.get("proximal"))),
                      "limits": {"lower": act.get("lower_limit"), "upper": act.get("upper_limit"),
                                 "velocity": act.get("velocity"), "acceleration": np.inf, "effort": act.get("effort")},
                      "gear_ratio": act.get("gear_ratio", 1.0), "home": act.get("zero_offset", 0.0)}
        output_body, output_pose = "distal", _xyzrpy(joint.get("distal"))
    elif kind == "link":
        b = body("body_1", "body")
        if b is None:
            return None
        d["bodies"] = [b]
        output_body, output_pose = "body", _xyzrpy((data.get("kinematics") or {}).get("link"))
    else:
        problems.need(where, f"type: {kind!r} is not read yet (joint and link modules are)")
        return None
    d["connectors"] = [{"name": "input", "body": d["bodies"][0]["name"], "gender": "female", "type": "concert", "size": size},
                       {"name": "output", "body": output_body, "gender": "male", "type": "concert", "size": size,
                        "pose": _pose(output_pose)}]
    return d


def write_catalog(modules: list[ModuleDescription], out: Path) -> list[Path]:
    """One YAML file per module into `out`, and its meshes under meshes/MODULE/, all or none
    (files staged, then renamed). Returns the YAML files."""
    from ..documents import write_all

    names = [m.name for m in modules]
    if len(set(names)) != len(names):  # one file would silently replace the other
        raise CatalogError(f"two imported modules would have the same name: {sorted({n for n in names if names.count(n) > 1})}")
    modules, meshes = bundled(modules)
    files = {f"{m.name}.yaml": "# imported into the plugwork catalog format\n"
             + yaml.safe_dump(m.model_dump(mode="json", exclude_defaults=True), sort_keys=False) for m in modules}
    return [p for p in write_all(Path(out), {**files, **meshes}) if p.suffix == ".yaml"]
