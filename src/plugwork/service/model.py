"""The model desk: the current robot as the API describes it (computed once per model
version), its files, a unit's friction, and the mount rotations Ω that no bus shows."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..errors import StoreError
from ..model.naming import name_modules
from ..topology import incidence_matrix
from .friction import friction_out
from .modes import Refused
from .schemas import FrictionOut, UnitOut

if TYPE_CHECKING:
    from .host import Door


class ModelDesk:
    """The robot's model version, read off the loop; a mount change goes through the loop."""

    def __init__(self, door: "Door") -> None:
        self.door = door
        self._files: dict[str, str] = {}  # the current version's files made so far ("": the version)
        self._described: tuple[int, dict] | None = None

    def file(self, name: str) -> str:
        """One of the current model version's files, made when first asked for (the 3D view
        needs the URDF at once; the SRDF's collision matrix takes a while)."""
        rt = self.door.rt
        robot, version = rt.robot, rt.version
        if self._files.get("") != str(version):
            self._files = {"": str(version)}
        if name not in self._files:
            self._files[name] = robot.file(name)
        return self._files[name]

    def friction(self, serial: int) -> FrictionOut:
        """A joint unit's friction: the catalog's law beside the one identified on it."""
        return friction_out(self.door.rt.robot, serial, self.door.rt.store)

    def unit(self, serial: int) -> UnitOut:
        """A unit of the robot: its history and identified parameters in the module store."""
        robot, store = self.door.rt.robot, self.door.rt.store
        module = next((m for m in robot.modules.modules if m.serial == serial), None)
        if module is None:
            serials = ", ".join(str(m.serial) for m in robot.modules.modules)
            raise Refused(f"no module with serial {serial} on this robot (its serials: {serials})", 404)
        history = identified = None
        if store is not None:
            try:
                history = store.unit(serial).to_json()
            except StoreError:
                pass  # never seen by the store yet (the history plugin writes it soon after discovery)
            try:
                found = store.parameters().get(serial)
            except StoreError as e:
                raise Refused(f"the module store cannot be read: {e}", 503) from None
            identified = found.model_dump() if found is not None else None
        return UnitOut(serial=serial, label=name_modules(robot.modules).module[module.index], module=module.description.name,
                       kind=module.description.kind, store=None if store is None else str(store.location),
                       history=history, identified=identified)

    def describe(self) -> dict:
        """The current robot for the API (computed once per model version)."""
        version = self.door.rt.version
        cached = self._described
        if cached is None or cached[0] != version:
            cached = self._described = (version, self._describe(version))
        return cached[1]

    def _describe(self, version: int) -> dict:
        robot = self.door.rt.robot
        names = name_modules(robot.modules).module
        net = robot.network_json()["slaves"]
        modules = [
            {"label": names[m.index], "module": m.description.name, "kind": m.description.kind,
             "type": m.description.identifier.type, "serial": m.serial, "positions": list(m.slaves),
             "parent": names[m.parent] if m.parent is not None else None, "connector": m.connector,
             "omega_deg": float(np.degrees(m.omega))}
            for m in robot.modules.modules
        ]
        return {
            "model_version": version,
            "dof": robot.dof,
            "chains": [_chain(c) for c in robot.chains],
            "joints": [{"name": j.name, "serial": j.serial, "lower": j.lower, "upper": j.upper, "velocity": j.velocity,
                        "effort": j.effort} for j in robot.joints],
            "modules": modules,
            "network": [{"position": s["position"], "parent": s["parent"], "parent_port": s["parent_port"],
                         "open_ports": s["open_ports"], "product_code": s["product_code"], "serial": s["serial"],
                         "module": s["module"]} for s in net],
            "aim": incidence_matrix(robot.network).as_json(),
            "bodies": [{"name": b.name, "module": b.module, "mass": b.mass} for b in robot.bodies.bodies],
            "edges": [{"name": e.name, "kind": e.kind, "parent": e.parent, "child": e.child} for e in robot.bodies.edges],
            "home": robot.q_home.tolist(),
        }

    def set_mount(self, serial: int, omega_deg: float) -> dict:
        """Ω of a module, which no bus can see; the robot is held and remodelled."""
        serials = {m.serial: m for m in self.door.rt.robot.modules.modules}
        if serial not in serials:
            raise Refused(f"no module with serial {serial} on this robot; serials: {sorted(serials)}", 404)
        if serials[serial].parent is None:
            raise Refused(f"serial {serial} is the base: it has no mount rotation", 422)

        def fn(rt):
            rt.set_mount(serial, float(np.radians(omega_deg)))
            self.door.event("mount", f"mount: Ω of serial {serial} set to {omega_deg:g}°; the robot is held and "
                            "remodelled", serial=serial, omega_deg=omega_deg)
            return {"serial": serial, "omega_deg": omega_deg}
        return self.door.call(fn)


def _chain(c) -> dict:
    """A chain as the robot's description gives it, with what its tool takes and its fingers."""
    a = c.actuation
    f = a.fingers if a is not None else None
    return {"name": c.name, "tip": c.tip, "joints": list(c.joints), "tool": c.tool_kind, "tool_body": c.tool,
            "tool_command": a and a.command, "tool_stroke": a and a.stroke,
            "tool_fingers": f and {"xyz": list(f.origin.xyz), "rpy": list(f.origin.rpy), "size": list(f.size)}}
