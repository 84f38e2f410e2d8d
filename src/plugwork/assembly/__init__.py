"""The assembly file: the physical tree a person bolted together (input of the virtual bus)."""

from __future__ import annotations

from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, model_validator

from ..documents import read_document, validate
from ..errors import AssemblyError
from ..limits import MAX_SLAVES  # every module has an ESC at least


class Mounted(BaseModel):
    """A module of an assembly: its label, module type, parent and connector, Ω and serial."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    name: str = Field(pattern=r"^[A-Za-z0-9_\-]+$", description="label of this unit in the file")
    module: str = Field(description="catalog module name")
    parent: str | None = Field(None, description="label of the module it hangs on; none for the base")
    connector: str | None = Field(None, description="connector of the parent it hangs on")
    omega_deg: float = Field(0.0, ge=-360, le=360, description="mount rotation about the common connector Z")
    serial: int | None = Field(None, ge=0, le=0xFFFFFFFF, description="unit serial; default from file order")


class Assembly(BaseModel):
    """How modules are bolted together: what the virtual bus and the simulated rig are made of."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(min_length=1, max_length=200)
    summary: str = ""
    modules: tuple[Mounted, ...] = Field(min_length=1, max_length=MAX_SLAVES)

    @model_validator(mode="after")
    def _tree(self) -> "Assembly":
        names = [m.name for m in self.modules]
        seen: set[str] = set()
        dup = {n for n in names if n in seen or seen.add(n)}
        if dup:
            raise ValueError(f"module labels repeat: {sorted(dup)}")
        roots = [m.name for m in self.modules if m.parent is None]
        if roots != [self.modules[0].name]:
            raise ValueError(f"the first module is the base and the only one without a parent; roots: {roots}")
        used = set()
        earlier: set[str] = set()
        for i, m in enumerate(self.modules):
            earlier.add(m.name)
            if m.parent is None:
                continue
            if m.parent not in earlier - {m.name}:
                raise ValueError(f"modules.{i} ({m.name}): parent {m.parent!r} must be listed before it")
            if m.connector is None:
                raise ValueError(f"modules.{i} ({m.name}): name the parent connector it hangs on")
            if (m.parent, m.connector) in used:
                raise ValueError(f"modules.{i} ({m.name}): {m.parent}.{m.connector} already holds a module")
            used.add((m.parent, m.connector))
        holder: dict[int, int] = {}
        for i in range(len(self.modules)):
            serial = self.serial_of(i)
            if serial in holder:
                j = holder[serial]
                raise ValueError(
                    f"modules.{i} ({self.modules[i].name}) and modules.{j} ({self.modules[j].name}) have the same "
                    f"unit serial {serial}; a serial identifies one physical unit"
                )
            holder[serial] = i
        return self

    def serial_of(self, index: int) -> int:
        """The unit serial of a module label (given or assigned in order)."""
        serial = self.modules[index].serial
        return serial if serial is not None else 1001 + index

    def children(self, name: str) -> list[Mounted]:
        """Labels of the modules mounted on `label`."""
        return [m for m in self.modules if m.parent == name]


def _with_serial(assembly: Assembly, unit: Mounted) -> Mounted:
    if unit.serial is not None:
        return unit
    taken = {assembly.serial_of(i) for i in range(len(assembly.modules))}
    return unit.model_copy(update={"serial": max(taken) + 1})


def plugged(assembly: Assembly, unit: Mounted) -> Assembly:
    """The assembly with one more module (a fresh serial unless the unit names one)."""
    return _assembly(assembly, (*assembly.modules, _with_serial(assembly, unit)))


def unplugged(assembly: Assembly, label: str) -> Assembly:
    """The assembly without a module and everything hanging below it."""
    names = [m.name for m in assembly.modules]
    if label not in names:
        raise AssemblyError(f"{assembly.name}: no module labelled {label!r}")
    if label == names[0]:
        raise AssemblyError(f"{assembly.name}: the base cannot be unplugged")
    gone = {label}
    for m in assembly.modules:  # parents come first, so one pass finds the whole subtree
        if m.parent in gone:
            gone.add(m.name)
    kept = tuple(_frozen_serial(assembly, i) for i, m in enumerate(assembly.modules) if m.name not in gone)
    return _assembly(assembly, kept)


def inserted(assembly: Assembly, unit: Mounted, output: str) -> Assembly:
    """Put a module between `unit.parent.connector` and what hangs there, which moves to
    the new module's `output` connector: what the bus shows once the person is done."""
    modules = [_frozen_serial(assembly, i) for i in range(len(assembly.modules))]
    moved = [i for i, m in enumerate(modules) if m.parent == unit.parent and m.connector == unit.connector]
    for i in moved:
        modules[i] = modules[i].model_copy(update={"parent": unit.name, "connector": output})
    at = moved[0] if moved else len(modules)
    new = _with_serial(assembly, unit)
    return _assembly(assembly, (*modules[:at], new, *modules[at:]))


def changed(assembly: Assembly, kind: str, label: str, module: str | None = None, parent: str | None = None,
            connector: str | None = None, omega_deg: float = 0.0) -> Assembly:
    """The assembly after what a person does with a torque wrench: `plug` a module on a free
    connector, `insert` one between a connector and what hangs there (which moves to the new
    module's `output`), or `unplug` a module and everything below it."""
    if kind == "unplug":
        return unplugged(assembly, label)
    if kind not in ("plug", "insert"):
        raise AssemblyError(f"no change {kind!r}: plug, insert or unplug")
    if not (module and parent and connector):
        raise AssemblyError(f"{kind} {label}: name the module, the parent and its connector")
    unit = Mounted.model_construct(name=label, module=module, parent=parent, connector=connector,
                                   omega_deg=omega_deg, serial=None)  # validated with the whole assembly
    return plugged(assembly, unit) if kind == "plug" else inserted(assembly, unit, "output")


def _assembly(like: Assembly, modules: tuple[Mounted, ...]) -> Assembly:
    """A changed assembly, validated as a file would be (errors name the module)."""
    data = {"name": like.name, "summary": like.summary, "modules": [m.model_dump() for m in modules]}
    return parse_assembly(data, like.name)


def _frozen_serial(assembly: Assembly, index: int) -> Mounted:
    """A unit keeps its serial when the file order changes around it."""
    m = assembly.modules[index]
    return m if m.serial is not None else m.model_copy(update={"serial": assembly.serial_of(index)})


def parse_assembly(data: object, source: str = "assembly") -> Assembly:
    """An assembly from parsed YAML; errors name the module and the field."""
    return validate(Assembly, data, source, AssemblyError)


def load_assembly(path: Path | str) -> Assembly:
    """An assembly file; errors name the file, the module and the field."""
    return parse_assembly(read_document(path, AssemblyError), str(path))
