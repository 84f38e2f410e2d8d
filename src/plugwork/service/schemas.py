"""The service's contract: every request and answer of ``/api/v1``, typed.

Requests forbid unknown fields and non-finite numbers, so bad input is a 422 that names
the field, before anything reaches the robot.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

from ..limits import MAX_SVG_BYTES
from .modes import Mode

Vec3 = tuple[float, float, float]


class Request(BaseModel):
    """A request body: unknown fields are refused, so a typo is an error rather than a default."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class ModeRequest(Request):
    """POST /api/v1/mode: the mode wanted."""

    mode: Literal["running", "held", "teaching"]


class GainsRequest(Request):
    """PUT /api/v1/controller/gains: Cartesian stiffness (six values) and damping ratio."""

    stiffness: tuple[float, float, float, float, float, float] = Field(
        description="x, y, z (N/m, each 0..5000) and roll, pitch, yaw (N m/rad, each 0..100)")
    damping_ratio: float = Field(ge=0.1, le=2.0)


class PoseRequest(Request):
    """POST /api/v1/pose: a joint target (or home) and the move's duration."""

    q: list[float] | None = Field(None, max_length=1000, description="joint positions (rad or m), in the robot's joint order")
    home: bool = False
    duration: float | None = Field(None, gt=0, le=60, description="s; default: the shortest within the limits")


class ReferenceRequest(Request):
    """POST /api/v1/reference: a frame's target position (and rotation, or tool axis) and the move's duration."""

    frame: str = Field(max_length=64)
    position: Vec3 = Field(description="m, base frame")
    rpy: Vec3 | None = Field(None, description="rad, base frame; default: keep the orientation")
    axis: Vec3 | None = Field(None, description="instead of rpy: point the frame's Z along this (base frame), twist free")
    duration: float | None = Field(None, gt=0, le=60)


class DrawingRequest(Request):
    """POST /api/v1/drawing: a built-in shape or an SVG, and its size on the sheet."""

    shape: str | None = Field(None, max_length=64, description="a built-in drawing")
    svg: str | None = Field(None, max_length=MAX_SVG_BYTES, description="the text of an SVG file")
    size_mm: float | None = Field(None, gt=5, le=2000, description="largest side on the sheet (default: fill it)")
    frame: str | None = Field(None, max_length=64, description="the chain tip that draws, on the sheet taught with it "
                                                              "(default: the first chain's tip)")


class IdentificationRequest(Request):
    """POST /api/v1/identification: an excitation of the running robot, and what to identify."""

    duration_s: float = Field(20.0, ge=6.0, le=600.0, description="the excitation's length (s), after 3 s to its start")
    seed: int = Field(0, ge=0, le=2**32 - 1, description="of the excitation's trajectory")
    payload: bool = Field(False, description="identify only a load the tool holds, everything else as modelled")


class ToolRequest(Request):
    """POST /api/v1/tool: a chain's tool told to open, close, or go to a width."""

    frame: str | None = Field(None, max_length=64, description="the chain tip whose tool acts (default: the first "
                                                              "chain's tip)")
    command: Literal["open", "close"] | Annotated[float, Field(ge=0, le=1)] = Field(
        description="open, close, or a width in metres (a tool whose catalog entry says `width`)")


class RigModuleRequest(Request):
    """POST /api/v1/rig/{kind}: a module to plug, insert or unplug on the simulated rig."""

    label: str = Field(pattern=r"^[A-Za-z0-9_\-]{1,64}$")
    module: str | None = Field(None, max_length=64)
    parent: str | None = Field(None, max_length=64)
    connector: str | None = Field(None, max_length=64)
    omega_deg: float = Field(0.0, ge=-360, le=360)


class MountRequest(Request):
    """PUT /api/v1/modules/{serial}/mount: a unit's mount rotation Ω."""

    omega_deg: float = Field(ge=-360, le=360, description="rotation about the mated connectors' common Z (deg)")


class HandRequest(Request):
    """POST /api/v1/rig/hand: the simulated hand's push while teaching."""

    frame: str | None = Field(None, max_length=64, description="the chain tip the hand holds (default: the first chain's)")
    force: Vec3 | None = Field(None, description="N, base frame: a constant push; (0, 0, 0) lets go")
    target: Vec3 | None = Field(None, description="instead of force: the hand guides the tip to this point (m, base "
                                                  "frame) as a person would: a spring-damper of at most 60 N, evaluated "
                                                  "every cycle, holding the tool upright; sent again while held, it "
                                                  "moves the hand (a drag). Kept 10 mm above the table (z = 0)")


class HandOut(BaseModel):
    """The hand's answer: where it takes the tip (the target kept above the table), or None."""

    ok: bool = True
    target: list[float] | None


class DesignRequest(Request):
    """POST /api/v1/design: a task (as an object, or a task file's YAML text) and the search's size."""

    task: dict | None = Field(None, description="a design task, as plugwork design reads it (see examples/tasks)")
    task_yaml: str | None = Field(None, max_length=1_000_000, description="instead of task: a task file's text")
    top: int = Field(3, ge=1, le=20, description="proposals to return")
    budget: int = Field(3000, ge=1, le=100_000, description="most candidates to evaluate")
    method: Literal["auto", "exhaustive", "beam"] = "auto"


class DesignBuildRequest(Request):
    """POST /api/v1/design/{job_id}/build: which proposal the simulated rig becomes."""

    rank: int = Field(1, ge=1, le=20)


class DesignProposal(BaseModel):
    """One proposed assembly: how it does on the task, and the assembly itself."""

    rank: int
    file: str
    assembly: str = Field(description="the chain, base first: module@Ω > …")
    modules: int
    dof: int
    mass_kg: float
    objective: float
    reach_margin_m: float | None
    max_position_error_mm: float | None
    max_axis_error_deg: float | None
    worst_torque_ratio: dict[str, float] = Field(description="worst |τ| / effort limit per joint over the task's points")
    modules_list: list[dict] = Field(description="the assembly file's modules (name, module, parent, connector, omega_deg, serial)")
    assembly_yaml: str = Field(description="the assembly file, as plugwork discover --bus virtual:FILE reads it")
    joint_names: list[str] = Field(description="the built robot's joints, in the order of q")
    solutions: list[list[float]] = Field(description="q at each of the task's points (the order of targets)")
    way_home: list[list[float]] | None = Field(
        None, description="the corners of a collision-free way from the home pose to the first point's q "
                          "(joint-space straight lines between them)")


class DesignMiss(BaseModel):
    """A candidate that came close, and why it failed."""

    assembly: str
    stage: str
    reason: str


class DesignOut(BaseModel):
    """A search's ranked proposals, its closest misses, and how it went."""

    id: str
    objective: str
    method: str
    exhaustive: bool
    budget_hit: bool
    space_size: float
    evaluated: int
    pruned: int
    pruned_fraction: float
    evaluations_to_best: int
    seconds: float
    proposals: list[DesignProposal]
    rejected: list[DesignMiss]
    targets: list[dict] = Field(description="the task's points in the base frame: position (m) and tool axis (or null)")


class Ok(BaseModel):
    """A request was taken."""

    ok: bool = True


class ChainOut(BaseModel):
    """A chain: name, tip frame, joints, tool."""

    name: str
    tip: str
    joints: list[str]
    tool: str | None
    tool_command: Literal["width", "open_close"] | None = Field(
        None, description="what its tool takes (POST /tool), if it acts: a width, or only open and close")
    tool_stroke: float | None = Field(None, description="m, its tool's widest opening")
    tool_body: str | None = Field(None, description="the tool's body (URDF link)")
    tool_fingers: dict | None = Field(None, description="its fingers, to draw them: origin (xyz, rpy in the tool's "
                                      "body), size of one finger's box (m)")


class JointOut(BaseModel):
    """A joint: name, unit serial, limits, home."""

    name: str
    serial: int
    lower: float
    upper: float
    velocity: float
    effort: float


class ModuleOut(BaseModel):
    """A module: name, type, serial, where it is mounted, whether its parameters are identified."""

    label: str
    module: str
    kind: str
    type: str
    serial: int
    positions: list[int]
    parent: str | None
    connector: str | None
    omega_deg: float


class FrictionLawOut(BaseModel):
    """A joint's friction law (N m, N m s/rad, rad/s; identify.friction_model's terms), with
    each term's standard deviation when it was identified on the unit."""

    viscous: float
    coulomb: float
    offset: float
    stribeck: float
    stribeck_velocity: float
    load: float
    terms: list[str]
    std: dict[str, float]


class FrictionOut(BaseModel):
    """GET /api/v1/modules/{serial}/friction: a joint unit's friction, the catalog's law and the
    one identified on the unit (null when it has none), and both as torque (N m) against
    speed (rad/s, up to the joint's limit) with no load transmitted."""

    serial: int
    joint: str
    module: str
    catalog: FrictionLawOut
    identified: FrictionLawOut | None
    velocity: list[float]
    catalog_torque: list[float]
    identified_torque: list[float] | None


class SlaveOut(BaseModel):
    """A slave: position, parent, port, identity."""

    position: int
    parent: int
    parent_port: int | None
    open_ports: list[int]
    product_code: int
    serial: int
    module: str


class BodyOut(BaseModel):
    """A body of φ: name, module, mass."""

    name: str
    module: str
    mass: float


class EdgeOut(BaseModel):
    """An edge of φ: name, kind, parent and child bodies."""

    name: str
    kind: str
    parent: str
    child: str


class IncidenceOut(BaseModel):
    """χ as its assembly incidence matrix (topology.incidence): a row per slave (ring
    position), a column per connection [parent, child], the row's ESC port on it (null: not on it)."""

    rows: list[int]
    columns: list[list[int]]
    ports: list[list[int | None]]


class RobotOut(BaseModel):
    """GET /api/v1/robot: the current robot."""

    model_version: int
    dof: int
    chains: list[ChainOut]
    joints: list[JointOut]
    modules: list[ModuleOut]
    network: list[SlaveOut]
    aim: IncidenceOut
    bodies: list[BodyOut]
    edges: list[EdgeOut]
    home: list[float]


class TipOut(BaseModel):
    """A chain tip's position and rotation."""

    position: list[float]
    rotation: list[list[float]]


class ControllerOut(BaseModel):
    """The controller's mode, why, and its fallbacks."""

    mode: str
    reason: str
    fallbacks: int
    stiffness: list[float]
    damping_ratio: float


class LoopOut(BaseModel):
    """The loop's cycles, overruns and period p99, and the bus's clocks."""

    cycles: int
    overruns: int
    period_us_p99: float
    dc_sync_error_ns: int | None = Field(None, description="with distributed clocks: the largest difference of a "
                                         "slave's system time from the reference clock's at the last bus poll (0x092C)")


class ToolStateOut(BaseModel):
    """A tool's reading: where its fingers stand, where they were told to go, whether they hold something."""

    width: float = Field(description="m, between the fingers")
    command: float = Field(description="m, the width it was told")
    holding: bool = Field(description="its fingers stopped wider than told: something is between them")
    moving: bool


class ObjectOut(BaseModel):
    """An object on a simulated rig's table: where it is (a gripper may carry it)."""

    position: list[float] = Field(description="m, world frame: its centre")
    quaternion: list[float] = Field(description="w, x, y, z")
    size: list[float] = Field(description="m: its sides")


class ToolOut(ToolStateOut):
    """POST /api/v1/tool's answer, once the fingers have stopped (or the time for a full stroke is up)."""

    frame: str
    kind: str | None = Field(description="the end effector's kind (gripper, ...)")
    serial: int = Field(description="its unit's serial")


class StateOut(BaseModel):
    """GET /api/v1/state and the stream: the published state."""

    mode: str
    reason: str
    time: float
    model_version: int
    q: list[float]
    v: list[float]
    tau: list[float]
    tips: dict[str, TipOut]
    controller: ControllerOut
    loop: LoopOut
    drive_inputs: dict[str, dict[str, int]] = Field(
        default_factory=dict, description="CiA 402 drives, by unit serial: the inputs their descriptions map beyond "
        "what torque control needs (catalog `drive.cia402.inputs`), raw as the last process data brought them")
    tools: dict[str, ToolStateOut] = Field(default_factory=dict, description="by chain tip: the tools that act")
    objects: dict[str, ObjectOut] = Field(default_factory=dict, description="a simulated rig's objects on the table "
                                          "(`serve --object`), by name")
    drawing: dict | None = None


class TeachPoint(BaseModel):
    """A recorded teaching point and the robot that taught it."""

    position: list[float] = Field(description="m, base frame")
    model_version: int
    dof: int


class SuggestedSheet(BaseModel):
    """A horizontal sheet of the paper's experiment: a place to teach."""

    name: str
    corner: Vec3 = Field(description="m, base frame")
    width: float
    height: float


class TeachOut(BaseModel):
    """A tip's recorded points and the sheet they make, if any (with the robot that taught it)."""

    frame: str = Field(description="the chain tip they were recorded with")
    points: list[TeachPoint]
    sheet: "SheetOut | None" = None
    suggested: list[SuggestedSheet] = Field(description="the paper's sheets, where its experiment draws")


class DrawingOut(BaseModel):
    """A planned drawing: its id, the tip that draws it, whether the robot reaches it and why not."""

    id: str
    frame: str
    preview: list[list[list[float]]] = Field(description="strokes on the sheet, each a list of [x, y] (m)")
    reachable: bool
    reason: str
    duration_s: float


class DrawingProgress(BaseModel):
    """A drawing's progress and, once done, its errors."""

    id: str
    frame: str
    state: Literal["planned", "running", "done", "aborted"]
    progress: float
    reference: list[list[float | None]] = Field(description="[x, y] on the sheet (m), decimated; [null, null] while the pen is up")
    actual: list[list[float | None]]
    max_xy_error_mm: float | None
    rms_xy_error_mm: float | None
    reason: str = ""


class ModeOut(BaseModel):
    """POST /api/v1/mode's answer: the mode now."""

    mode: Mode


class GainsOut(BaseModel):
    """PUT /api/v1/controller/gains's answer: the gains the loop ramps to."""

    stiffness: list[float] = Field(min_length=6, max_length=6)
    damping_ratio: float


class MoveOut(BaseModel):
    """POST /api/v1/pose's and POST /api/v1/reference's answer: how long the move takes (and,
    for a joint move, its target); its end comes as an `arrived` event."""

    duration_s: float
    q: list[float] | None = Field(None, description="the joint target (a joint move)")


class MountOut(BaseModel):
    """PUT /api/v1/modules/{serial}/mount's answer: the rotation set (the model is rebuilt)."""

    serial: int
    omega_deg: float


class PointOut(BaseModel):
    """POST /api/v1/teach/record's and DELETE /api/v1/teach/last's answer: the point (base frame, m)."""

    position: list[float] = Field(min_length=3, max_length=3)


class SheetOut(BaseModel):
    """POST /api/v1/teach/sheet's answer: the sheet the points make, and the robot that taught it."""

    origin: list[float]
    x: list[float]
    y: list[float]
    z: list[float]
    width: float
    height: float
    taught_with: dict | None


class DrawingRunOut(BaseModel):
    """POST /api/v1/drawing/{job_id}/run's answer: the drawing started."""

    id: str
    state: Literal["planned", "running", "done", "aborted"]
    duration_s: float


class DesignTasksOut(BaseModel):
    """GET /api/v1/design/tasks's answer: the shipped design tasks."""

    tasks: list[dict]


class DesignBuiltOut(BaseModel):
    """POST /api/v1/design/{job_id}/build's answer: the assembly the simulated rig became."""

    ok: bool = True
    assembly: str
    modules: int


class CatalogModuleOut(BaseModel):
    """One module type of the catalog (bases left out: a rig has one)."""

    name: str
    kind: str
    type: str
    summary: str
    input: str | None


class RigLayoutOut(BaseModel):
    """The simulated rig: its modules and the connectors free for another."""

    modules: list[dict]
    free_connectors: list[dict]


class CatalogOut(BaseModel):
    """GET /api/v1/catalog's answer: what may be plugged, and the rig it would go on."""

    modules: list[CatalogModuleOut]
    rig: RigLayoutOut


class UnitFault(BaseModel):
    """A fault the store recorded on a unit."""

    time: str = Field(description="UTC, ISO 8601")
    what: str


class UnitIdentification(BaseModel):
    """An identification the store recorded on a unit: when, on which robot, and the fit."""

    time: str
    robot: str
    kind: Literal["full", "payload"]
    fit: dict = Field(description="samples, rank, condition number, outcome, per-joint verdict and residuals")


class UnitHistoryOut(BaseModel):
    """A unit's life as the module store saw it."""

    first_seen: str
    last_seen: str
    operation_s: float = Field(description="time in operation (s)")
    peak_torque_ratio: float = Field(description="the highest torque it gave, as a fraction of its limit")
    robots: list[str]
    faults: list[UnitFault]
    identifications: list[UnitIdentification]


class UnitOut(BaseModel):
    """GET /api/v1/modules/{serial}: a unit of the robot, its history in the module store and
    the parameters identified on it (null where the store has none)."""

    serial: int
    label: str
    module: str
    kind: str
    store: str | None = Field(description="the module store read (null: the service has none)")
    history: UnitHistoryOut | None
    identified: dict | None = Field(description="the unit's identified parameters (bodies, friction, actuator, payload)")


class IdentificationOut(BaseModel):
    """POST /api/v1/identification's answer: what was identified and how well (the report of
    `plugwork identify`); the units are kept by serial and the robot remodelled with them."""

    robot: str
    dof: int
    joints: list[str]
    kind: Literal["full", "payload"]
    excitation_s: float
    store: str
    samples: int
    rank: int
    parameters: int
    condition_number: float
    outcome: str = Field(description="improved, or confirmed (the model was as good already)")
    verdict: list[str] = Field(description="per joint: better, same or worse than the model on held-out data")
    rms_before_nm: list[float]
    rms_after_nm: list[float]
    friction_laws: dict[str, dict[str, float]]
    units: list[dict]
