"""The module description: what the catalog knows about one module type and revision.

Units are SI. Frames follow the convention of the project (connector Z points downstream):
the *input frame* of a module is its upstream connector; a joint module's proximal body
lives in the input frame and its distal body in the joint frame, whose Z is the axis.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

MODULE_TYPES = {"joint": 1, "base": 2, "end_effector": 3, "link": 4, "hub": 5}
MODULE_SIZES = {"small": 1, "medium": 2, "large": 3}
#: Vendor id written into the SII of the default module family.
PLUGWORK_VENDOR_ID = 0x00504C57

ModuleTypeName = Literal["joint", "base", "end_effector", "link", "hub"]
SizeName = Literal["small", "medium", "large"]


#: bounds every number of a description must keep (SI): far beyond any real module, close
#: enough that nothing downstream overflows
MAX_LENGTH = 10.0  # m: positions, CoMs, shape sizes
MAX_ANGLE = 4 * math.pi  # rad: rpy values
MAX_MASS = 1e4  # kg
MAX_INERTIA = 1e4  # kg m²

Length = Annotated[float, Field(ge=-MAX_LENGTH, le=MAX_LENGTH)]
Angle = Annotated[float, Field(ge=-MAX_ANGLE, le=MAX_ANGLE)]
Moment = Annotated[float, Field(ge=-MAX_INERTIA, le=MAX_INERTIA)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Identifier(_Strict):
    """Key of the catalog; travels in the SII product code."""

    type: ModuleTypeName
    id: int = Field(ge=0, le=255)
    size: SizeName
    revision: int = Field(ge=0, le=255)

    @property
    def product_code(self) -> int:
        """The 32-bit product code the module's ESC reports: type, id, size, revision in one number."""
        return (MODULE_TYPES[self.type] << 24) | (self.id << 16) | (MODULE_SIZES[self.size] << 8) | self.revision

    @classmethod
    def from_product_code(cls, code: int) -> "Identifier":
        """Decode; raises ValueError when the type or size field holds no known value."""
        types = {v: k for k, v in MODULE_TYPES.items()}
        sizes = {v: k for k, v in MODULE_SIZES.items()}
        t, i, s, r = (code >> 24) & 0xFF, (code >> 16) & 0xFF, (code >> 8) & 0xFF, code & 0xFF
        if code >> 32 or t not in types or s not in sizes:
            raise ValueError(f"product code 0x{code:08X} has type {t} / size {s}, not a module identifier")
        return cls(type=types[t], id=i, size=sizes[s], revision=r)

    def __str__(self) -> str:
        return f"{self.type} id={self.id} size={self.size} rev={self.revision} (product code 0x{self.product_code:08X})"


class Pose(_Strict):
    """A frame: translation (m) and URDF roll-pitch-yaw (rad)."""

    xyz: tuple[Length, Length, Length] = (0.0, 0.0, 0.0)
    rpy: tuple[Angle, Angle, Angle] = (0.0, 0.0, 0.0)

    @property
    def is_identity(self) -> bool:
        """Whether the pose is the identity (an input connector's must be)."""
        return not any(self.xyz) and not any(self.rpy)


class Inertia(_Strict):
    """Inertia tensor about the centre of mass, in the body frame's axes (kg m²)."""

    ixx: Moment
    iyy: Moment
    izz: Moment
    ixy: Moment = 0.0
    ixz: Moment = 0.0
    iyz: Moment = 0.0

    def matrix(self) -> np.ndarray:
        """The 3×3 inertia tensor about the CoM."""
        return np.array(
            [[self.ixx, self.ixy, self.ixz], [self.ixy, self.iyy, self.iyz], [self.ixz, self.iyz, self.izz]]
        )

    @model_validator(mode="after")
    def _physical(self) -> "Inertia":
        principal = np.linalg.eigvalsh(self.matrix())
        if principal[0] <= 0:
            raise ValueError(f"inertia tensor is not positive definite (principal moments {principal.tolist()})")
        a, b, c = principal
        tol = 1e-9 * c
        if a + b < c - tol:
            raise ValueError(
                f"principal moments {principal.tolist()} break the triangle inequality (no real body has them)"
            )
        return self


class Shape(_Strict):
    """Exactly one of box [x, y, z], cylinder [radius, length] (along Z), sphere radius, mesh file."""

    box: tuple[Length, Length, Length] | None = None
    cylinder: tuple[Length, Length] | None = None
    sphere: Length | None = None
    mesh: str | None = None
    scale: tuple[float, float, float] = Field((1.0, 1.0, 1.0), description="each in (0, 1000]")

    @model_validator(mode="after")
    def _one(self) -> "Shape":
        given = [k for k in ("box", "cylinder", "sphere", "mesh") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(f"give exactly one of box, cylinder, sphere, mesh (got {given or 'none'})")
        dims = self.box or self.cylinder or ((self.sphere,) if self.sphere is not None else ())
        if any(d <= 0 for d in dims):
            raise ValueError(f"{given[0]} dimensions must be positive, got {dims}")
        if not all(0 < k <= 1000 for k in self.scale):
            raise ValueError(f"scale values must be in (0, 1000], got {list(self.scale)}")
        return self


class Geometry(_Strict):
    """A visual or collision shape, placed in its body's frame."""

    shape: Shape
    origin: Pose = Pose()
    rgba: tuple[float, float, float, float] = Field((0.7, 0.7, 0.72, 1.0), description="each in [0, 1]")

    @field_validator("rgba")
    @classmethod
    def _rgba(cls, v):
        if not all(0 <= c <= 1 for c in v):
            raise ValueError(f"rgba values must be in [0, 1], got {list(v)}")
        return v


class Body(_Strict):
    """A rigid part of a module: mass, CoM and inertia about it, and its shapes."""

    name: str
    mass: float = Field(gt=0, le=MAX_MASS, description="kg; every body of a module moves once the module is mounted")
    com: tuple[Length, Length, Length] = Field(description="centre of mass in the body frame (m)")
    inertia: Inertia
    visual: list[Geometry] = []
    collision: list[Geometry] = []


class Connector(_Strict):
    """Where a module mates with another: gender, type and size must match."""

    name: str
    body: str | None = Field(None, description="body carrying it; default the module's first body")
    pose: Pose = Pose()
    gender: Literal["male", "female"]
    type: str = "emi"
    size: SizeName = "medium"

    def mates_with(self, other: "Connector") -> bool:
        """Whether a connector of this kind can be bolted to `other`."""
        return self.gender != other.gender and self.type == other.type and self.size == other.size


class Esc(_Strict):
    """One slave controller: its implemented ports and what each port serves.

    A port serves a connector (by name), the master (``master``, base port 0 only) or
    another ESC of the same module (``esc1``: that ESC's port 0 is wired to this port).
    """

    implemented: tuple[int, ...]
    ports: dict[int, str]
    mailbox: Literal["none", "coe"] = Field("none", description="coe: a CoE mailbox with an SDO server (SII words 0x18-0x1C)")

    @field_validator("implemented")
    @classmethod
    def _ports(cls, v: tuple[int, ...]) -> tuple[int, ...]:
        if 0 not in v or any(p not in (0, 1, 2, 3) for p in v) or len(set(v)) != len(v):
            raise ValueError(f"implemented ports must be distinct values of 0..3 including 0, got {list(v)}")
        return tuple(sorted(v))

    @property
    def port_descriptor(self) -> int:
        """Register 0x0007: 0b11 (MII) for every implemented port, 0b00 otherwise."""
        return sum(0b11 << (2 * p) for p in self.implemented)


class Limits(_Strict):
    """A joint's position, velocity, acceleration and torque limits at the output."""

    lower: float = Field(ge=-1e3, le=1e3)
    upper: float = Field(ge=-1e3, le=1e3)
    velocity: float = Field(gt=0, le=1e3)
    acceleration: float = Field(gt=0, le=1e5)
    effort: float = Field(gt=0, le=1e5)

    @model_validator(mode="after")
    def _range(self) -> "Limits":
        if not self.lower < self.upper:
            raise ValueError(f"lower ({self.lower}) must be below upper ({self.upper})")
        return self


class Friction(_Strict):
    """Friction at the output: viscous and Coulomb (catalog values; identification refines them
    per unit), and the terms identification may add where a unit's data asks for them."""

    viscous: float = Field(0.0, ge=0, le=1e4, description="N m s / rad at the output")
    coulomb: float = Field(0.0, ge=0, le=1e4, description="N m at the output")
    offset: float = Field(0.0, ge=-1e4, le=1e4, description="N m while moving, whatever the direction (a torque "
                          "sensor's offset, or one direction rubbing more)")
    stribeck: float = Field(0.0, ge=0, le=1e4, description="N m of static friction above Coulomb's")
    stribeck_velocity: float = Field(0.05, gt=0, le=10, description="rad/s: where the static excess has fallen by 1/e")
    load: float = Field(0.0, ge=0, lt=1, description="N m of friction per N m the joint transmits")


#: the objects a torque-controlled joint maps anyway (bus.cia402's RX_NEEDED, TX_NEEDED, CSP_HOLD)
_MAPPED_ANYWAY = {0x6040, 0x6060, 0x6071, 0x6041, 0x6061, 0x6064, 0x606C, 0x6077, 0x603F, 0x607A}


class PdoObject(_Strict):
    """One object a drive maps beyond what a torque-controlled joint needs: an input the
    runtime reports (0x60FD digital inputs, say), or an output sent with a fixed value every
    cycle (0x6072 max torque, say)."""

    name: str = Field(pattern=r"^[a-z][a-z0-9_]*$", description="what the runtime calls it (state's drive_inputs)")
    object: int = Field(ge=0x2000, le=0xFFFF, description="object index (manufacturer 0x2000-0x5FFF, profile 0x6000-)")
    subindex: int = Field(0, ge=0, le=255)
    bits: Literal[8, 16, 32]
    value: int | None = Field(None, description="outputs: the value sent (in the object's own units); inputs take none")

    @field_validator("object")
    @classmethod
    def _not_needed(cls, v: int) -> int:
        if v in _MAPPED_ANYWAY:
            raise ValueError(f"0x{v:04X} is mapped anyway (a torque-controlled joint needs it)")
        return v


class Cia402(_Strict):
    """A CiA 402 servo drive's units and how it holds (what its objects 0x608F, 0x6076 say;
    the gear ratio, 0x6091, is the joint's), and the objects it maps beyond the needed ones."""

    counts_per_revolution: int = Field(131072, ge=1, le=2**31 - 1, description="encoder increments per motor revolution")
    rated_torque: float = Field(gt=0, le=1e4, description="the motor's rated torque (N m): target torque is in thousandths of it")
    hold: Literal["halt", "quick_stop", "csp"] = Field(
        "halt", description="how the drive holds when the runtime holds: the halt bit, a quick stop, or position mode at the measured position")
    inputs: list[PdoObject] = Field(default_factory=list, description="more objects in the drive's inputs, reported by name")
    outputs: list[PdoObject] = Field(default_factory=list, description="more objects in its outputs, each with its value")

    @model_validator(mode="after")
    def _extras(self) -> "Cia402":
        for side in ("inputs", "outputs"):
            for k, o in enumerate(getattr(self, side)):
                if (o.value is None) == (side == "outputs"):
                    raise ValueError(f"{side}[{k}] ({o.name}): " + ("an output needs the value it is sent" if side == "outputs"
                                                                    else "an input takes no value"))
                if o.value is not None and not -(1 << o.bits - 1) <= o.value < (1 << o.bits):
                    raise ValueError(f"{side}[{k}] ({o.name}): {o.value} does not fit {o.bits} bits")
        seen: set = set()
        for o in self.inputs + self.outputs:
            if o.name in seen or o.object in seen:
                raise ValueError(f"{o.name} (0x{o.object:04X}): each name and each object once")
            seen |= {o.name, o.object}
        return self


class Drive(_Strict):
    """The joint module's own torque loop (paper Sec. V-A): a link-side torque sensor and a
    loop faster than the master that drives the measured torque to the master's reference,
    compensating the motor-side friction (the joint's `friction`) down to a residual.
    `profile` says how the master talks to it: plugwork's fixed process data, or CiA 402."""

    profile: Literal["plugwork", "cia402"] = "plugwork"
    cia402: Cia402 | None = None

    loop_hz: float = Field(5000.0, ge=1000, le=50000, description="rate of the drive's torque loop")
    gain: float = Field(1.0, ge=0, le=100, description="proportional gain on the link torque error")
    integral: float = Field(4000.0, ge=0, le=1e5, description="integral gain (1/s)")
    sensor_bandwidth_hz: float = Field(1000.0, gt=0, le=1e5, description="first-order bandwidth of the torque sensor")
    sensor_noise: float = Field(0.02, ge=0, le=100, description="std of the torque sensor's noise per sample (N m)")

    @model_validator(mode="after")
    def _profile(self) -> "Drive":
        if (self.profile == "cia402") != (self.cia402 is not None):
            raise ValueError("profile: cia402 needs a 'cia402' section (counts_per_revolution, rated_torque), "
                             "and only that profile takes one")
        return self


class Plant(_Strict):
    """How a module's joint behaves in the simulated world beyond its model (what real
    modules do and no catalog value says): sensors, actuation, friction beyond viscous +
    Coulomb. The defaults are typical of torque-controlled joint modules of 1-10 kg; a
    unit's own offsets and errors are drawn from the ranges given here, per serial."""

    encoder_bits: int | None = Field(20, ge=8, le=32, description="link-side encoder resolution in bits per turn "
                                     "(none: exact positions)")
    velocity_filter_hz: float = Field(200.0, gt=0, le=1e5, description="bandwidth of the drive's velocity estimate: "
                                      "the filtered difference of its encoder")
    velocity_noise: float = Field(1e-3, ge=0, le=10, description="std of further velocity noise (rad/s)")
    torque_noise: float = Field(0.02, ge=0, le=100, description="std of the torque sensor's noise (N m)")
    torque_offset: float = Field(0.05, ge=0, le=100, description="a unit's torque-sensor offset, within ± this (N m)")
    torque_gain_error: float = Field(0.01, ge=0, lt=0.5, description="a unit's torque-sensor gain error, within ± this")
    delay_cycles: int = Field(1, ge=0, le=10, description="cycles from a torque reference to its action")
    torque_constant_error: float = Field(0.03, ge=0, lt=0.5, description="a unit's torque-constant error, within ± "
                                         "this: what it applies against what it is told")
    stribeck_ratio: float = Field(1.3, ge=1, le=5, description="static friction over Coulomb friction")
    stribeck_velocity: float = Field(0.05, gt=0, le=10, description="speed at which static friction has fallen "
                                     "towards Coulomb's (rad/s)")
    coulomb_asymmetry: float = Field(0.05, ge=0, lt=1, description="Coulomb friction in one direction over the "
                                     "other, 1 ± this (the direction drawn per unit)")
    load_friction: float = Field(0.01, ge=0, lt=1, description="friction that grows with the transmitted torque: "
                                 "N m per N m of it")
    temperature_drift: float = Field(-0.002, ge=-0.05, le=0.05, description="friction's relative change per "
                                     "minute of running (the gear's grease warms)")
    gear_stiffness: float | None = Field(None, gt=0, le=1e7, description="torsional stiffness of the gear (N m/rad) "
                                         "between the motor's side and the link: a second state per joint; none: a "
                                         "rigid joint")
    gear_damping_ratio: float = Field(0.1, ge=0, le=2, description="the gear's damping, as a ratio of the critical "
                                      "damping of the motor's inertia on its stiffness")


#: the world as the controller's model has it: exact sensors, immediate actuation, the model's friction law
IDEAL_PLANT = Plant(encoder_bits=None, velocity_noise=0, torque_noise=0, torque_offset=0, torque_gain_error=0,
                    delay_cycles=0, torque_constant_error=0, stribeck_ratio=1, coulomb_asymmetry=0,
                    load_friction=0, temperature_drift=0)


class Joint(_Strict):
    """A joint module's actuated joint: its frame in the parent body, limits, rotor and friction."""

    type: Literal["revolute", "prismatic"]
    parent: str = "proximal"
    child: str = "distal"
    origin: Pose = Field(description="T(input -> joint): the joint frame in the parent body frame")
    limits: Limits
    gear_ratio: float = Field(1.0, gt=0, le=1e4)
    rotor_inertia: float = Field(0.0, ge=0, le=1.0, description="kg m² on the motor side")
    friction: Friction = Friction()
    drive: Drive = Drive()
    plant: Plant = Plant()
    home: float = Field(0.0, description="value in the SRDF home state; within the limits")

    @model_validator(mode="after")
    def _home(self) -> "Joint":
        if not self.limits.lower <= self.home <= self.limits.upper:
            raise ValueError(f"home {self.home} is outside the limits [{self.limits.lower}, {self.limits.upper}]")
        return self

    @property
    def armature(self) -> float:
        """Rotor inertia reflected to the output: what MuJoCo calls armature."""
        return self.rotor_inertia * self.gear_ratio**2


class Tcp(_Strict):
    """An end effector's tool centre point, in one of its bodies."""

    body: str | None = None
    pose: Pose


class ToolEntry(_Strict):
    """One entry of a tool's process data: an object of its own slave. A digital output is a
    1-bit entry (ETG.5001's 0x7000:0n channels); a width is a REAL in metres."""

    object: int = Field(ge=0x2000, le=0xFFFF, description="object index")
    subindex: int = Field(ge=0, le=255)
    bits: Literal[1, 32] = Field(description="1: a digital output or input (0 open, 1 closed); 32: a REAL, metres")


class Fingers(_Strict):
    """A parallel gripper's two fingers as the simulation builds them: boxes that slide
    towards each other along the body's Y, their inner faces `stroke` apart when open."""

    origin: Pose = Field(description="the point between the fingers (in the tool's body)")
    size: tuple[Annotated[float, Field(gt=0, le=1)], Annotated[float, Field(gt=0, le=1)],
                Annotated[float, Field(gt=0, le=1)]] = Field(description="one finger's box (m): x, thickness, length")
    mass: float = Field(0.02, gt=0, le=10, description="each finger's mass (kg), taken from the body's")
    friction: float = Field(1.0, gt=0, le=5, description="sliding friction of their pads")


class Actuation(_Strict):
    """How an end effector acts (a gripper's fingers): what it takes, where its slave takes
    it, and how strong and fast it is. `open_close` tools (a pneumatic gripper on a digital
    output) take only open and close; `width` tools a width between 0 and `stroke`."""

    command: Literal["width", "open_close"]
    output: ToolEntry = Field(description="what the master writes: the width, or closed (1) / open (0)")
    input: ToolEntry | None = Field(None, description="what the tool reports: its measured width, or closed")
    stroke: float = Field(gt=0, le=1, description="the widest opening (m)")
    force: float = Field(gt=0, le=1e4, description="each finger's grip force (N)")
    speed: float = Field(gt=0, le=10, description="how fast each finger moves (m/s)")
    fingers: Fingers | None = Field(None, description="the fingers the simulation builds (none: it builds none)")

    @model_validator(mode="after")
    def _entries(self) -> "Actuation":
        if self.command == "width" and self.output.bits != 32:
            raise ValueError("output: a width is a REAL (bits: 32)")
        if self.input is not None and self.input.bits != self.output.bits:
            raise ValueError(f"input: {self.input.bits} bits where the output has {self.output.bits}")
        return self


class BusMatch(_Strict):
    """How a slave that does not use plugwork's identifier encoding is recognised (a
    commercial drive): its vendor id and product code, and its revision if given."""

    vendor_id: int = Field(ge=0, le=0xFFFFFFFF)
    product_code: int = Field(ge=0, le=0xFFFFFFFF)
    revision: int | None = Field(None, ge=0, le=0xFFFFFFFF, description="none: any revision")

    def __str__(self) -> str:
        rev = "any revision" if self.revision is None else f"revision 0x{self.revision:08X}"
        return f"vendor 0x{self.vendor_id:08X} product 0x{self.product_code:08X} {rev}"


class ModuleDescription(_Strict):
    """One module type of the catalog: identity, ESC wiring, connectors, bodies, joint or TCP."""

    identifier: Identifier
    vendor_id: int = PLUGWORK_VENDOR_ID
    match: BusMatch | None = Field(None, description="a third-party slave: the identity it reports instead of "
                                   "plugwork's encoding (the identifier then only names the module in the catalog)")
    name: str = Field(pattern=r"^[A-Za-z][A-Za-z0-9_]*$")
    kind: str = Field(description="semantic purpose: joint, link, base, hub, gripper, tool_exchanger, pen, ...")
    summary: str = ""
    variant_of: str | None = Field(None, description="the module whose shape this one has (another drive or "
                                   "electronics): the design assistant and random trees take one of them")
    escs: list[Esc] = Field(min_length=1)
    connectors: list[Connector]
    bodies: list[Body] = Field(min_length=1)
    joint: Joint | None = None
    tcp: Tcp | None = None
    actuation: Actuation | None = Field(None, description="an end effector that acts (a gripper): its command")

    @property
    def bus_identity(self) -> tuple[int, int, int]:
        """(vendor id, product code, revision) its slaves report."""
        if self.match is not None:
            return self.match.vendor_id, self.match.product_code, self.match.revision or 0
        return self.vendor_id, self.identifier.product_code, self.identifier.revision

    @property
    def is_base(self) -> bool:
        """Whether this is a base (its ESC 0 port 0 faces the master)."""
        return self.identifier.type == "base"

    @property
    def input(self) -> Connector | None:
        """The upstream connector (None for a base, whose port 0 faces the master)."""
        name = self.escs[0].ports.get(0)
        return None if self.is_base else self.connector(name)

    @property
    def outputs(self) -> list[Connector]:
        """Downstream connectors in declared order: the order that names chains."""
        inp = self.input
        return [c for c in self.connectors if inp is None or c.name != inp.name]

    def connector(self, name: str) -> Connector:
        """The connector of that name."""
        return next(c for c in self.connectors if c.name == name)

    def body_of(self, connector: Connector) -> str:
        """The body a connector is on."""
        return connector.body or self.bodies[0].name

    @model_validator(mode="after")
    def _consistent(self) -> "ModuleDescription":
        bodies = [b.name for b in self.bodies]
        if len(set(bodies)) != len(bodies):
            raise ValueError(f"body names repeat: {bodies}")
        names = [c.name for c in self.connectors]
        if len(set(names)) != len(names):
            raise ValueError(f"connector names repeat: {names}")
        for c in self.connectors:
            if c.body is not None and c.body not in bodies:
                raise ValueError(f"connector {c.name!r} is on body {c.body!r}, which is not among {bodies}")
        self._check_escs(set(names))
        if self.match is not None and len(self.escs) > 1:
            raise ValueError("match: a third-party module has one ESC (its own slave controller)")
        kind = self.identifier.type
        if (kind == "joint") != (self.joint is not None):
            raise ValueError("a joint module needs a 'joint' section, and only a joint module may have one")
        if self.joint is not None and self.joint.drive.profile == "cia402" and self.escs[0].mailbox != "coe":
            raise ValueError("joint.drive.profile: a CiA 402 drive is configured through its mailbox: escs.0 needs mailbox: coe")
        if self.joint is not None:
            if len(bodies) != 2 or {self.joint.parent, self.joint.child} != set(bodies):
                raise ValueError(f"a joint module has two bodies, joint.parent and joint.child; got {bodies}")
            if self.input is not None and self.body_of(self.input) != self.joint.parent:
                raise ValueError("the input connector must be on the joint's parent (proximal) body")
        elif len(bodies) != 1:
            raise ValueError(f"a {kind} module has one body, got {bodies}")
        if (kind == "end_effector") != (self.tcp is not None):
            raise ValueError("an end_effector module needs a 'tcp', and only an end_effector may have one")
        if self.actuation is not None and kind != "end_effector":
            raise ValueError("actuation: only an end_effector acts")
        if self.tcp is not None and self.tcp.body is not None and self.tcp.body not in bodies:
            raise ValueError(f"tcp.body {self.tcp.body!r} is not among {bodies}")
        if self.input is not None and not self.input.pose.is_identity:
            raise ValueError(f"the input connector {self.input.name!r} defines the input frame: its pose must be zero")
        return self

    def _check_escs(self, connectors: set[str]) -> None:
        served: list[str] = []
        referenced: list[int] = []
        for k, esc in enumerate(self.escs):
            for port, target in esc.ports.items():
                if port not in esc.implemented:
                    raise ValueError(f"escs.{k}.ports: port {port} is not in implemented {list(esc.implemented)}")
                if target == "master":
                    if (k, port) != (0, 0) or not self.is_base:
                        raise ValueError(f"escs.{k}.ports.{port}: only a base's ESC 0 port 0 faces the master")
                elif target.startswith("esc") and target[3:].isdigit():
                    j = int(target[3:])
                    if not k < j < len(self.escs):
                        raise ValueError(f"escs.{k}.ports.{port}: {target} must be a later ESC of this module")
                    if port == 0:
                        raise ValueError(f"escs.{k}.ports.0: port 0 is upstream, it cannot lead to {target}")
                    referenced.append(j)
                elif target in connectors:
                    if k > 0 and port == 0:
                        raise ValueError(f"escs.{k}.ports.0: the port 0 of ESC {k} is wired inside the module")
                    served.append(target)
                else:
                    raise ValueError(f"escs.{k}.ports.{port}: {target!r} is no connector of this module")
        if sorted(referenced) != list(range(1, len(self.escs))):
            raise ValueError(f"every ESC after the first must be wired exactly once from another; got {referenced}")
        first = self.escs[0].ports.get(0)
        if first is None or (self.is_base and first != "master") or (not self.is_base and first == "master"):
            raise ValueError("escs.0.ports.0 must be 'master' for a base and the input connector otherwise")
        missing = connectors - set(served)
        repeated = {c for c in served if served.count(c) > 1}
        if missing or repeated:
            raise ValueError(f"each connector needs exactly one ESC port: unserved {sorted(missing)}, repeated {sorted(repeated)}")
