"""The design space: serial chains base → joints and links → tool, each module mounted with
a rotation Ω about its input connector's Z.

A candidate is plain data (module names and angles), so it travels to worker processes and
Ray tasks as it is, and turns into the assembly file that `plugwork discover` builds. Two
candidates that are the same robot are counted once: a module that looks the same turned
about its input Z (a straight link: shapes, centre of mass and output all on the axis) is
always mounted at Ω = 0 and hands its turn on to the next module, which is exact when the
mount angles are closed under addition (the default quarter turns are); a tool that turns
freely about its TCP's Z is never turned, the tool axis leaving the twist free. A straight
joint turned about its axis is the same robot with its zero shifted, and so is a module
turned about the axis of such a joint upstream (a straight link between them), and straight
modules in a row in another order: all are searched (the limits move with the zero), and
the best of them is the one proposal (`Space.robot`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

from ..assembly import Assembly, parse_assembly
from ..catalog import Catalog
from ..catalog.schema import ModuleDescription, Pose
from ..errors import TaskError
from .task import Task


@dataclass(frozen=True, order=True)
class Part:
    """One module of the chain and its mount rotation (degrees)."""

    module: str
    omega_deg: float = 0.0

    def __str__(self) -> str:
        return self.module if not self.omega_deg else f"{self.module}@{self.omega_deg:g}"


@dataclass(frozen=True)
class Candidate:
    """A serial assembly: the base and its connector, the chain's parts, the tool."""

    base: str
    connector: str
    parts: tuple[Part, ...]
    tool: Part

    @property
    def size(self) -> int:
        """Modules, the base and the tool included."""
        return len(self.parts) + 2

    @cached_property
    def key(self) -> str:
        """A readable, unique name: ties are broken by it, so results do not depend on order."""
        return " > ".join([f"{self.base}.{self.connector}", *map(str, self.parts), str(self.tool)])

    def extended(self, part: Part) -> "Candidate":
        """The chain with one more part before the tool."""
        return Candidate(self.base, self.connector, (*self.parts, part), self.tool)

    def with_tool(self, tool: Part) -> "Candidate":
        """The same chain holding another tool."""
        return Candidate(self.base, self.connector, self.parts, tool)

    def assembly(self, catalog: Catalog, name: str = "design") -> Assembly:
        """The assembly file of this candidate (labels base, m1…, tool)."""
        modules = [{"name": "base", "module": self.base}]
        parent, connector = "base", self.connector
        for i, p in enumerate((*self.parts, self.tool), start=1):
            label = "tool" if i == len(self.parts) + 1 else f"m{i}"
            modules.append({"name": label, "module": p.module, "parent": parent, "connector": connector,
                            "omega_deg": p.omega_deg})
            outputs = catalog.by_name(p.module).outputs
            parent, connector = label, outputs[0].name if outputs else None
        return parse_assembly({"name": name, "summary": f"proposed by plugwork design: {self.key}",
                               "modules": modules}, name)


def _on_axis(pose: Pose) -> bool:
    return abs(pose.xyz[0]) < 1e-9 and abs(pose.xyz[1]) < 1e-9 and abs(pose.rpy[0]) < 1e-9 and abs(pose.rpy[1]) < 1e-9


def turns_freely(desc: ModuleDescription) -> bool:
    """Whether turning the module about its input Z changes nothing but its outputs' turn:
    outputs (or the TCP) on the axis, bodies axially symmetric (mass, inertia, shapes)."""
    if desc.joint is not None:  # turning a joint moves its limits about the axis
        return False
    if not all(_on_axis(c.pose) for c in desc.outputs) or (desc.tcp is not None and not _on_axis(desc.tcp.pose)):
        return False
    for b in desc.bodies:
        i = b.inertia
        if abs(b.com[0]) > 1e-12 or abs(b.com[1]) > 1e-12 or abs(i.ixx - i.iyy) > 1e-12 * max(i.ixx, 1e-12):
            return False
        if i.ixy or i.ixz or i.iyz:
            return False
        for g in b.collision:
            if g.shape.box is not None or g.shape.mesh is not None or not _on_axis(g.origin):
                return False
    return True


def shifts_zero(desc: ModuleDescription) -> bool:
    """Whether turning the module about its input Z only shifts its joint's zero: a revolute
    joint whose axis is the input Z, every output on the moving side. The robot is then the
    same up to an offset of q (its limits move with it, which the ranking judges)."""
    j = desc.joint
    return (j is not None and j.type == "revolute" and _on_axis(j.origin)
            and all(c.body == j.child for c in desc.outputs) and (desc.tcp is None or desc.tcp.body == j.child))


def keeps_axis(desc: ModuleDescription) -> bool:
    """Whether every output lies on the module's input Z (a straight link or joint): a line
    along that axis goes on through it."""
    return (bool(desc.outputs) and all(_on_axis(c.pose) for c in desc.outputs)
            and (desc.joint is None or shifts_zero(desc)))


def _group(angles: tuple[float, ...]) -> bool:
    """Closed under addition mod 360 (then a free turn can be handed on exactly)."""
    s = {round(a % 360, 9) for a in angles}
    return all(round((a + b) % 360, 9) in s for a in s for b in s)


@dataclass(frozen=True)
class Space:
    """What the search may combine: bases with their connectors, chain parts, tools."""

    bases: tuple[tuple[str, str], ...]  # (base module, connector)
    parts: tuple[Part, ...]  # every (module, Ω) the chain may use, canonical only
    tools: tuple[Part, ...]
    max_parts: int
    mass: dict[str, float]
    free: frozenset[str]  # modules mounted at Ω = 0 only
    shifted: frozenset[str] = frozenset()  # modules whose Ω only shifts their joint's zero (shifts_zero)
    straight: frozenset[str] = frozenset()  # modules whose output lies on their input Z (keeps_axis)

    def robot(self, c: Candidate) -> str:
        """The robot a candidate is, up to its joints' zeros: candidates with the same one
        have the same kinematics after a shift of q, and are one proposal (the best ranked).

        Modules whose outputs lie on their input Z (straight joints and links) in a row turn
        and move along one line: their order does not change the kinematics (turns about one
        axis commute), only their set does; with a joint among them every turn about that
        line, the Ω of the module after them included, is a shift of that joint's zero."""
        names, run, line = [], [], False  # run: the straight modules in a row; line: a joint among them

        def close() -> None:
            names.append("(" + " + ".join(sorted(str(Part(p.module) if line else p) for p in run)) + ")")

        for p in (*c.parts, c.tool):
            if p.module in self.straight:
                run.append(p)
                line = line or p.module in self.shifted
                continue
            if run:
                close()
            names.append(str(Part(p.module) if line or p.module in self.shifted else p))
            run, line = [], False
        if run:
            close()
        return " > ".join([f"{c.base}.{c.connector}", *names])

    def cost(self, task: Task, c: Candidate) -> float:
        """The objective's value where it needs no evaluation (modules, mass, cost)."""
        names = [c.base, *(p.module for p in c.parts), c.tool.module]
        if task.objective == "modules":
            return float(len(names))
        if task.objective == "mass":
            return sum(self.mass[n] for n in names)
        if task.objective == "cost":
            return sum(task.costs[n] for n in names)
        raise ValueError(task.objective)

    def size(self) -> int:
        """How many candidates the space holds (bases × tools × Σ parts^k)."""
        n = len(self.parts)
        return len(self.bases) * len(self.tools) * sum(n**k for k in range(1, self.max_parts + 1))


def design_space(task: Task, catalog: Catalog, source: str = "task") -> Space:
    """The space of a task over a catalog; errors name the task (`source`) and the field: an
    unknown module, a tool that is no end effector, a pool without a base or a joint."""
    pool = list(task.modules) if task.modules is not None else [
        n for n in catalog.names() if catalog.by_name(n).variant_of is None]  # one of each shape
    descs = {name: catalog.by_name(name, where=f"{source}: modules.{i}") for i, name in enumerate(pool)}
    if task.tool != "any":
        desc = catalog.by_name(task.tool, where=f"{source}: tool")
        if desc.tcp is None:
            raise TaskError(f"{source}: tool: {task.tool!r} is a {desc.identifier.type}, not an end effector with a TCP")
        descs[task.tool] = desc
    if task.base_module is not None:
        desc = catalog.by_name(task.base_module, where=f"{source}: base_module")
        if not desc.is_base:
            raise TaskError(f"{source}: base_module: {task.base_module!r} is a {desc.identifier.type}, not a base")
        descs[task.base_module] = desc
    angles = tuple(sorted({a % 360 for a in task.mount_angles_deg}))
    hand_on = _group(angles)
    free = frozenset(n for n, d in descs.items() if turns_freely(d) and (hand_on or d.tcp is not None))

    def turns(name: str) -> tuple[Part, ...]:
        return (Part(name, 0.0),) if name in free else tuple(Part(name, a) for a in angles)

    bases = tuple((n, c.name) for n, d in sorted(descs.items()) if d.is_base and n == (task.base_module or n)
                  for c in d.outputs)
    tools = tuple(p for n, d in sorted(descs.items()) if d.tcp is not None and task.tool in ("any", n) for p in turns(n))
    parts = tuple(p for n, d in sorted(descs.items()) if d.identifier.type in ("joint", "link") and len(d.outputs) == 1
                  for p in turns(n))
    if not bases:
        raise TaskError(f"{source}: the module pool holds no base")
    if not tools:
        raise TaskError(f"{source}: the module pool holds no end effector (tool)")
    if not any(descs[p.module].joint for p in parts):
        raise TaskError(f"{source}: the module pool holds no joint module")
    if task.objective == "cost":
        missing = sorted(({p.module for p in parts + tools} | {b for b, _ in bases}) - set(task.costs))
        if missing:
            raise TaskError(f"{source}: costs: objective cost needs a price for every module of the pool; missing {missing}")
    for name in task.costs:
        if name not in descs:
            raise TaskError(f"{source}: costs.{name}: no such module in the pool")
    return Space(bases, parts, tools, task.limits.max_modules - 2,
                 {n: sum(b.mass for b in d.bodies) for n, d in descs.items()}, free,
                 frozenset(n for n, d in descs.items() if shifts_zero(d)),
                 frozenset(n for n, d in descs.items() if keeps_axis(d)))
