"""A simulated robot that a person can re-bolt: the virtual bus and the MuJoCo plant of one
assembly, rebuilt together when a module is plugged in or out.

The rig is the physical world: it builds its plant from the assembly with its own
(hardware) catalog, and a runtime only ever sees it through its bus and its joints.
Joint states carry over by unit serial; a freshly plugged joint starts at zero.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..assembly import Assembly, changed
from ..bus.snapshot import BusSnapshot
from ..bus.slave.virtual import build_virtual_bus
from ..catalog import Catalog
from ..errors import PlugworkError
from ..model import assembled_robot
from .drives import Drives
from .plant import JointState, Plant, PlantConfig
from ..bus.master.tool import ToolReading


#: a teaching hand: moves its grip at up to HAND_SPEED towards the point, speeding up and
#: slowing down at HAND_ACCELERATION (a hand that stops dead at each new point, as the
#: targets of a slow connection come, flings a light wrist), holding the tool through
#: a stiff spring-damper, and pushes no harder than HAND_FORCE; it also holds the tool's axis,
#: turning it from where it was when grasped towards straight down at HAND_TURN_SPEED (a
#: person teaching a pen holds it upright), with a moment of at most HAND_TORQUE
HAND_SPEED, HAND_STIFFNESS, HAND_DAMPING, HAND_FORCE = 0.25, 3000.0, 120.0, 60.0
HAND_ACCELERATION = 1.0  # m/s²
HAND_TURN_SPEED, HAND_ANGULAR_STIFFNESS, HAND_ANGULAR_DAMPING, HAND_TORQUE = 0.3, 30.0, 1.5, 4.0
DOWN = np.array([0.0, 0.0, -1.0])
#: once its grip is there, the hand pushes on while the pen is off (1/s: an integral), up to
#: HAND_FORCE: so the joints' friction does not hold the pen short, and where an upright pen
#: cannot reach, the pen tilts (the push wins over the hold on its axis)
HAND_INTEGRAL = 2.0
#: the table the robot stands on (world z = 0): a hand keeps the tool this far above it (m)
TABLE_CLEARANCE = 0.01


@dataclass
class _Hand:
    site: str
    sid: int
    target: np.ndarray
    grip: np.ndarray  # where the hand holds the tool now
    last: np.ndarray  # the tool's position one step ago
    axis: np.ndarray  # the tool axis the hand holds
    last_axis: np.ndarray  # the tool axis one step ago
    push: np.ndarray = field(default_factory=lambda: np.zeros(3))  # how much farther it pushes, once there
    grip_v: np.ndarray = field(default_factory=lambda: np.zeros(3))  # how fast the grip moves


def above_table(target: np.ndarray) -> np.ndarray:
    """Where a hand can take the tool: never through the table."""
    t = np.array(target, float)
    t[2] = max(t[2], TABLE_CLEARANCE)
    return t


class VirtualRig:
    """A simulated robot on a virtual bus: a backend whose modules can be plugged, inserted and unplugged while it runs."""

    #: each `advance` is one period of the world, however late the loop's cycle came: the
    #: world waits for the loop (identification stamps its samples by the loop's count)
    steps_with_the_loop = True

    def __init__(self, assembly: Assembly, catalog: Catalog, config: PlantConfig = PlantConfig()) -> None:
        self.catalog = catalog
        self.config = config
        self.changes = 0
        self._tau = np.zeros(0)
        self._hold = np.zeros(0, dtype=bool)
        self.drives = Drives(0)
        self._hand = None
        self._build(assembly, None)

    def _build(self, assembly: Assembly, carry: dict[int, tuple[float, float]] | None) -> None:
        """carry: joint state by serial from before a change (None at power-up: home pose)."""
        self._install(self._make(assembly), carry)

    def _make(self, assembly: Assembly) -> tuple:
        """The costly, pure part of a change (bus, model, MuJoCo plant): it may run anywhere."""
        truth = assembled_robot(assembly, self.catalog)
        return assembly, build_virtual_bus(assembly, self.catalog), truth, Plant(truth, self.config)

    def _install(self, made: tuple, carry: dict[int, tuple[float, float]] | None) -> None:
        assembly, bus, truth, plant = made
        old = {s: i for i, s in enumerate(getattr(self, "serials", ()))}
        self.assembly, self.bus, self.robot, self.plant = assembly, bus, truth, plant
        self.serials = tuple(j.serial for j in truth.joints)
        drives = Drives(truth.dof)
        drives.carry(self.drives, {i: old[s] for i, s in enumerate(self.serials) if s in old})
        self.drives = drives
        if carry is None:
            q, v = truth.q_home, np.zeros(truth.dof)
        else:
            q = np.array([carry.get(s, (0.0, 0.0))[0] for s in self.serials])
            v = np.array([carry.get(s, (0.0, 0.0))[1] for s in self.serials])
        self.plant.reset(q, v)
        self._tau = np.zeros(truth.dof)
        # until a master commands them, the drives hold (a module plugged in powers up holding)
        self._hold = np.ones(truth.dof, dtype=bool)
        self._hand = None

    # what a master and the drives see ------------------------------------------------------
    def snapshot(self) -> BusSnapshot:
        """The virtual bus's reading."""
        return self.bus.snapshot()

    def read(self) -> JointState:
        """The plant's joint state, in the rig's drive order."""
        return self.plant.state()

    def write(self, tau: np.ndarray, hold: np.ndarray | None = None) -> None:
        """Torque references for the drives; where `hold` is set a drive holds its position
        with its own loop instead (see sim.drives)."""
        self._tau = tau
        self._hold = np.zeros(len(tau), dtype=bool) if hold is None else np.asarray(hold, dtype=bool)

    def actuate(self, serial: int, width: float) -> None:
        """A tool's command, as its drive takes it from the process data: the width (m) its
        fingers go to. Refused for a unit that has none."""
        if serial not in self.plant.grippers.serials:
            raise PlugworkError(f"unit {serial}: no tool with fingers on this rig (its tools: "
                                f"{', '.join(map(str, self.plant.grippers.serials)) or 'none'})")
        self.plant.grippers.command(serial, width)

    def tools(self) -> dict[int, ToolReading]:
        """What each tool's drive reports, by unit serial (its process data's inputs)."""
        return self.plant.tools()

    def objects(self) -> dict[str, dict]:
        """The objects on the simulated table (for the views: no bus reports them)."""
        return self.plant.objects()

    def advance(self) -> None:
        """One plant step."""
        if self._hand is not None:
            self._apply_hand()
        measured = self.plant.state()  # a holding drive keeps its place by its own encoder
        tau = self.drives.torque(self._tau, self._hold, measured.q, measured.v, self.plant.dt)
        self.plant.brake(self.drives.holding, self.drives.loop.brake)
        self.plant.step(tau, local=self.drives.holding)

    # a person's hand on the tool (teaching) ---------------------------------------------------
    def hand(self, target: np.ndarray | None, site: str = "ee_A") -> np.ndarray | None:
        """Guide `site` to `target` (base frame) like a hand would, or let go (None). A hand
        already on the site takes the new target without letting go (a drag); the target is
        kept above the table. Returns the target the hand goes to."""
        if target is None:
            self._hand = None
            self.plant.push(site, None)
            return None
        goal = above_table(target)
        if self._hand is not None and self._hand.site == site:
            self._hand.target = goal
            return goal
        sid = self.plant.model.site(site).id
        p = self.plant.site_position(sid).copy()
        z = self.plant.site_axis(sid).copy()
        self._hand = _Hand(site, sid, goal, p, p, z, z)
        return goal

    def push(self, site: str, force: np.ndarray | None) -> None:
        """A hand pushing `site` with a constant force (base axes, N); None lets go."""
        self._hand = None
        self.plant.push(site, force)

    def _apply_hand(self) -> None:
        h = self._hand
        p = self.plant.site_position(h.sid).copy()
        z = self.plant.site_axis(h.sid).copy()
        dt = self.plant.dt
        v = (p - h.last) / dt
        to = h.target - h.grip
        dist = float(np.linalg.norm(to))
        if dist <= HAND_SPEED * dt:
            h.grip, h.grip_v = h.target.copy(), np.zeros(3)
        else:  # as fast as it can still stop at the target, speeding up and slowing down as a hand does
            wanted = to * (min(HAND_SPEED, np.sqrt(2.0 * HAND_ACCELERATION * dist)) / dist)
            h.grip_v = h.grip_v + _bounded(wanted - h.grip_v, HAND_ACCELERATION * dt)
            h.grip = h.grip + h.grip_v * dt
        h.last = p
        h.axis = _turned(h.axis, DOWN, HAND_TURN_SPEED * dt)
        if dist <= HAND_SPEED * dt:  # there: a person pushes on until the pen is where they want it
            h.push = _bounded(h.push + HAND_INTEGRAL * (h.target - p) * dt, HAND_FORCE / HAND_STIFFNESS)
        else:  # on the way, the hand just carries the pen
            h.push = np.zeros(3)
        force = _bounded(HAND_STIFFNESS * (h.grip + h.push - p) - HAND_DAMPING * v, HAND_FORCE)
        w = np.cross(z, (z - h.last_axis) / dt)  # the axis's turning rate (about axes across it)
        h.last_axis = z
        torque = _bounded(HAND_ANGULAR_STIFFNESS * np.cross(z, h.axis) - HAND_ANGULAR_DAMPING * w, HAND_TORQUE)
        self.plant.push(h.site, force, torque)

    # what a person with a torque wrench does -------------------------------------------------
    def prepare(self, kind: str, label: str, module: str | None = None, parent: str | None = None,
                connector: str | None = None, omega_deg: float = 0.0):
        """Build the rig after a change (`plug`, `insert` or `unplug`) without touching the
        running one; returns the function that swaps it in (cheap: call it between two
        cycles). Raises PlugworkError for a change that cannot be made."""
        return self.prepare_assembly(changed(self.assembly, kind, label, module, parent, connector, omega_deg))

    def prepare_assembly(self, assembly: Assembly):
        """As `prepare`, for any assembly the rig is to become (e.g. a pulled cable put back)."""
        made = self._make(assembly)
        return lambda: self._swap(made)

    def _swap(self, made: tuple) -> None:
        q, v = self.plant.joints()
        self._install(made, {serial: (qi, vi) for serial, qi, vi in zip(self.serials, q, v)})
        self.changes += 1

    def reassemble(self, assembly: Assembly) -> None:
        """Become `assembly` at once, joints keeping their state."""
        self.prepare_assembly(assembly)()

    def plug(self, label: str, module: str, parent: str, connector: str, omega_deg: float = 0.0) -> None:
        """Plug a module onto a free connector (the bus shows it at the next reading)."""
        self.prepare("plug", label, module, parent, connector, omega_deg)()

    def insert(self, label: str, module: str, parent: str, connector: str) -> None:
        """Insert a module between a connector and what hangs there."""
        self.prepare("insert", label, module, parent, connector)()

    def unplug(self, label: str) -> None:
        """Take a module and everything below it off."""
        self.prepare("unplug", label)()


def _bounded(x: np.ndarray, limit: float) -> np.ndarray:
    norm = float(np.linalg.norm(x))
    return x * (limit / norm) if norm > limit else x


def _turned(a: np.ndarray, b: np.ndarray, angle: float) -> np.ndarray:
    """Unit vector `a` turned towards `b` by at most `angle` (rad)."""
    between = float(np.arccos(np.clip(a @ b, -1.0, 1.0)))
    if between <= angle:
        return b.copy()
    axis = np.cross(a, b)
    n = float(np.linalg.norm(axis))
    axis = axis / n if n > 1e-12 else np.cross(a, [1.0, 0.0, 0.0]) / np.linalg.norm(np.cross(a, [1.0, 0.0, 0.0]))
    # Rodrigues: a turned about `axis` by `angle` (a ⟂ axis)
    return a * np.cos(angle) + np.cross(axis, a) * np.sin(angle)
