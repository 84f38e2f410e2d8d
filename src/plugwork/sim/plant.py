"""The MuJoCo plant: torque in, joint position / velocity / measured torque out.

The plant is built from the same body tree as the controller's model (optionally
perturbed), through the MJCF writer. Torques beyond the motors' limits are clamped
and counted (`saturated_steps`); the closed loop logs commanded and applied torque.

By default (`profile="realistic"`) it is measured and driven as real modules are (each
module's `plant` section: see sim.sensors and sim.friction); `profile="ideal"` is the world
the controller's model describes: exact sensors, immediate actuation, viscous + Coulomb.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import mujoco
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ..catalog.schema import IDEAL_PLANT
from ..catalog.schema import Plant as PlantSection
from ..model.mjcf import write_mjcf
from ..model.robot import RobotModel
from .drives import TorqueLoops
from .friction import FrictionLaw
from .kernels import warm_up
from .perturb import ModelErrorSpec, Payload, add_payload, perturb
from .elastic import Gear, rotor, substeps, with_elastic_gears
from .sensors import Actuators, Encoders, TorqueSensors, UnitErrors
from ..bus.master.tool import ToolReading
from .tools import Grippers, SimObject, with_objects


class PlantConfig(BaseModel):
    """How the simulated robot differs from the model: friction, drives' loops, noise, model error, payload."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    rate_hz: float = Field(1000.0, gt=0)
    friction: bool = Field(True, description="joint damping and Coulomb friction from the catalog")
    drive_loop: bool = Field(False, description="each drive's own link-torque loop (the catalog's `drive`): it "
                                                "compensates the joint friction down to a residual; off, the drive "
                                                "applies the reference as it is and the friction acts on the link")
    contacts: bool = Field(False, description="collisions with environment geoms (none by default; costs time)")
    profile: Literal["realistic", "ideal"] = Field(
        "realistic", description="realistic: sensors, actuation and friction as each module's `plant` section says; "
                                 "ideal: as the controller's model has them")
    overrides: dict[str, Any] = Field(default_factory=dict, description="`plant` keys set for every module "
                                      "(a --plant FILE.yaml; realistic profile only)")
    model_error: ModelErrorSpec = ModelErrorSpec()
    payload: Payload | None = Field(None, description="a load the tool holds (not in the controller's model)")
    objects: tuple[SimObject, ...] = Field((), description="boxes on the table for a gripper to pick up (they "
                                                         "turn contacts on)")
    seed: int = 0

    def sections(self, robot: RobotModel) -> list[PlantSection]:
        """Each joint's plant section, in joint order."""
        if self.profile == "ideal":
            return [IDEAL_PLANT] * robot.dof
        edges = {e.name: e.joint for e in robot.bodies.actuated}
        return [PlantSection.model_validate({**edges[j.name].plant.model_dump(), **self.overrides}) if self.overrides
                else edges[j.name].plant for j in robot.joints]


@dataclass
class JointState:
    """What the drives report: position, velocity, measured torque, time."""

    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray  # measured joint torque
    time: float


class Plant:
    """The MuJoCo twin of a robot model, built from its MJCF, with the configured error."""

    def __init__(self, robot: RobotModel, config: PlantConfig = PlantConfig()) -> None:
        self.config = config
        self.robot = robot
        self.mjcf = write_mjcf(add_payload(perturb(robot.bodies, config.model_error), config.payload), robot.name, 1.0 / config.rate_hz)
        self.sections = config.sections(robot)
        gears = [Gear(j.name, s.gear_stiffness, s.gear_damping_ratio) for j, s in zip(robot.joints, self.sections)
                 if s.gear_stiffness]
        if gears or config.objects:
            spec = mujoco.MjSpec.from_string(self.mjcf)
            with_elastic_gears(spec, gears)
            with_objects(spec, config.objects)
            self.model = spec.compile()
        else:
            self.model = mujoco.MjModel.from_xml_string(self.mjcf)
        if not (config.contacts or config.objects):
            self.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
        self.data = mujoco.MjData(self.model)
        self._dt = float(self.model.opt.timestep)
        # a stiff gear on a light link is a fast mode, which MuJoCo integrates explicitly in position:
        # substeps short enough for it (sim.elastic.substeps), the control period unchanged
        self._substeps = substeps(self.model, gears, self._dt)
        self.model.opt.timestep = self._dt / self._substeps
        names = [j.name for j in robot.joints]
        self.qadr = np.array([self.model.jnt_qposadr[self.model.joint(n).id] for n in names], dtype=int)
        self.vadr = np.array([self.model.jnt_dofadr[self.model.joint(n).id] for n in names], dtype=int)
        # the motor's side of each joint: the joint itself, or an elastic gear's rotor (sim.elastic),
        # where the friction, the brake and the motor act; the link's side is what the sensors see
        self.elastic = np.isin(names, [g.joint for g in gears])
        motors = [rotor(n) if e else n for n, e in zip(names, self.elastic)]
        self.mqadr = np.array([self.model.jnt_qposadr[self.model.joint(n).id] for n in motors], dtype=int)
        self.mvadr = np.array([self.model.jnt_dofadr[self.model.joint(n).id] for n in motors], dtype=int)
        if not config.friction:  # the joints' (a gripper's fingers keep their damping)
            self.model.dof_damping[self.mvadr] = 0
            self.model.dof_frictionloss[self.mvadr] = 0
        self._tendons = np.array([self.model.tendon(rotor(g.joint)).id for g in gears], dtype=int)
        self._gear_k = self.model.tendon_stiffness[self._tendons].copy()
        self._gear_d = self.model.tendon_damping[self._tendons].copy()
        self.act = np.array([self.model.actuator(n).id for n in names], dtype=int)
        self.effort = np.array([j.effort for j in robot.joints])
        self._effort_tolerance = self.effort * (1 + 1e-9)
        self._applied = np.zeros(len(names))
        self._push: tuple[int, np.ndarray, np.ndarray | None] | None = None
        self.saturated_steps = 0  # steps whose commanded torque the motors could not give
        self._damping = self.model.dof_damping[self.mvadr].copy()
        self._braked, self._brake = np.zeros(len(names), dtype=bool), 0.0
        errors = UnitErrors.draw(self.sections, [j.serial for j in robot.joints], config.seed)
        self.errors = errors
        self.encoders = Encoders(self.sections, self.dt, np.random.default_rng([config.seed, 1]))
        self.torque_sensors = TorqueSensors(self.sections, errors, np.random.default_rng([config.seed, 2]))
        self.actuators = Actuators(self.sections, errors)
        self.law = FrictionLaw(self._damping, self.model.dof_frictionloss[self.mvadr].copy(), self.sections,
                               errors.asymmetry)
        drives = {e.name: e.joint.drive for e in robot.bodies.actuated}
        self.loops = (TorqueLoops([drives[n] for n in names], self.effort, self.dt, np.random.default_rng([config.seed, 402]),
                                  errors) if config.drive_loop else None)
        self._state = JointState(np.zeros(len(names)), np.zeros(len(names)), np.zeros(len(names)), 0.0)
        self.grippers = Grippers(self.model, robot.bodies)
        self._object_ids = [self.model.body(o.name).id for o in config.objects]
        if self.law.varies or not self.encoders.ideal:
            warm_up()  # the kernels ready before any loop steps this plant

    def joints(self) -> tuple[np.ndarray, np.ndarray]:
        """The joints' true position and velocity (what no sensor gives: for the simulation's own checks)."""
        return self.data.qpos[self.qadr].copy(), self.data.qvel[self.vadr].copy()

    def brake(self, engaged: np.ndarray, damping: float) -> None:
        """Joint brakes: `engaged` joints get `damping` (N m s/rad), the others their own."""
        engaged = np.asarray(engaged, dtype=bool)
        if damping == self._brake and np.array_equal(engaged, self._braked):
            return  # as it is (the usual case, every step)
        self._braked, self._brake = engaged.copy(), damping
        self.model.dof_damping[self.mvadr] = np.where(self._braked, damping, self._viscous())

    def _viscous(self) -> np.ndarray:
        return self.law.warmth(float(self.data.time)) * self._damping if self.law.varies else self._damping

    def friction(self) -> np.ndarray:
        """The friction torque acting on each joint now (damping and friction loss; brakes excluded)."""
        d = self.data
        f = -self._viscous() * d.qvel[self.mvadr]
        rows = d.efc_type[:d.nefc] == mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF
        if rows.any():
            loss = np.zeros(self.model.nv)
            np.add.at(loss, d.efc_id[:d.nefc][rows], d.efc_force[:d.nefc][rows])
            f = f + loss[self.mvadr]
        return f

    def transmitted(self) -> np.ndarray:
        """The torque each elastic gear transmits to its link now (N m, the elastic joints
        only): its stiffness times motor − link, and its damping on their speeds."""
        d = self.data
        return self._gear_k * d.ten_length[self._tendons] + self._gear_d * d.ten_velocity[self._tendons]

    @property
    def applied(self) -> np.ndarray:
        """The torque the motors gave over the last step (after delay, torque constant, limits)."""
        return self._applied.copy()

    @property
    def dt(self) -> float:
        """The simulation step (s)."""
        return self._dt

    def reset(self, q: np.ndarray, v: np.ndarray | None = None) -> JointState:
        """Put the robot at `q`, at rest."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self.qadr] = self.data.qpos[self.mqadr] = q  # an elastic gear relaxed
        if v is not None:
            self.data.qvel[self.vadr] = self.data.qvel[self.mvadr] = v
        mujoco.mj_forward(self.model, self.data)
        self._applied[:] = 0
        self.actuators.reset()
        if self.loops is not None:
            self.loops.sensed[:] = 0
            self.loops.integrator[:] = 0
        qm, vm = self.encoders.reset(self.data.qpos[self.qadr], self.data.qvel[self.vadr])
        self._state = JointState(qm, vm, self._sensed(), float(self.data.time))
        return self.state()

    def state(self) -> JointState:
        """The joints as the drives reported them at the last step (one sample per step;
        each step makes new arrays, so what a caller holds stays what it was)."""
        return self._state

    def _sensed(self) -> np.ndarray:
        if self.loops is not None:
            return self.loops.sensed.copy()
        torque = self._applied
        if len(self._tendons):  # on the link's side of an elastic gear the sensor sees what it transmits
            torque = torque.copy()
            torque[self.elastic] = self.transmitted()
        return self.torque_sensors.read(torque)

    def step(self, tau: np.ndarray, local: np.ndarray | None = None) -> JointState:
        """Apply a torque for one period (clamped to the motors' limits, and logged); `local`
        joints' torques come from their own drives, not over the bus (no transport delay)."""
        reference = np.minimum(np.maximum(tau, -self.effort), self.effort)
        if not np.array_equal(reference, tau) and (np.abs(tau) > self._effort_tolerance).any():
            self.saturated_steps += 1
        applied = self.actuators.apply(reference, local)
        self._applied = applied
        if self.law.varies:
            self.law.write(self.data.qvel, self.mvadr, applied, float(self.data.time), self._braked, self._brake,
                           self.model.dof_damping, self.model.dof_frictionloss)
        if self.loops is None:
            self.data.ctrl[self.act] = applied
        else:
            self.data.ctrl[self.act] = self.loops.motor(applied, self.friction(), self._braked)
        if self._push is not None:
            self._apply_push()
        self.grippers.step(self.data, self._dt)
        for _ in range(self._substeps):
            mujoco.mj_step(self.model, self.data)
        qm, vm = self.encoders.read_at(self.data.qpos, self.qadr, self.data.qvel, self.vadr)
        self._state = JointState(qm, vm, self._sensed(), float(self.data.time))
        return self._state

    def tools(self) -> dict[int, ToolReading]:
        """What each gripper's drive reports, by its unit's serial."""
        return self.grippers.readings(self.data)

    def objects(self) -> dict[str, dict]:
        """The objects on the table as a view shows them: centre (m), orientation (w, x, y, z), sides (m)."""
        d = self.data
        return {o.name: {"position": d.xpos[i].tolist(), "quaternion": d.xquat[i].tolist(), "size": list(o.size)}
                for o, i in zip(self.config.objects, self._object_ids)}

    def push(self, site: str, force: np.ndarray | None, torque: np.ndarray | None = None) -> None:
        """A constant external force (world axes, N) and moment (N m) at a site, e.g. a hand on
        the TCP; a force of None releases."""
        self.data.xfrc_applied[:] = 0
        self._push = None if force is None else (
            self.model.site(site).id, np.asarray(force, dtype=float), None if torque is None else np.asarray(torque, float))

    def _apply_push(self) -> None:
        sid, force, torque = self._push
        body = self.model.site_bodyid[sid]
        # xfrc_applied acts at the body's CoM: add the moment of the force about it
        arm = self.data.site_xpos[sid] - self.data.xipos[body]
        self.data.xfrc_applied[body, :3] = force
        self.data.xfrc_applied[body, 3:] = np.cross(arm, force) + (0.0 if torque is None else torque)

    def site_axis(self, site_id: int) -> np.ndarray:
        """A site's Z axis in world axes (a tool's axis)."""
        return self.data.site_xmat[site_id].reshape(3, 3)[:, 2]

    def site_position(self, site_id: int) -> np.ndarray:
        """A site's world position (a tip, a TCP)."""
        return self.data.site_xpos[site_id]

    def site_pose(self, site: str) -> np.ndarray:
        """A site's world pose (4×4)."""
        sid = self.model.site(site).id
        T = np.eye(4)
        T[:3, :3] = self.data.site_xmat[sid].reshape(3, 3)
        T[:3, 3] = self.data.site_xpos[sid]
        return T
