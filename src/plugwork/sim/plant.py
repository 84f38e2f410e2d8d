"""The MuJoCo plant: torque in, joint position / velocity / measured torque out.

The plant is built from the same body tree as the controller's model (optionally
perturbed), through the MJCF writer. Torques beyond the motors' limits are clamped
and counted (`saturated_steps`); the closed loop logs commanded and applied torque.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ..model.mjcf import write_mjcf
from ..model.robot import RobotModel
from .drives import TorqueLoops
from .perturb import ModelErrorSpec, Payload, add_payload, perturb


class PlantConfig(BaseModel):
    """How the simulated robot differs from the model: friction, drives' loops, noise, model error, payload."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    rate_hz: float = Field(1000.0, gt=0)
    friction: bool = Field(True, description="joint damping and Coulomb friction from the catalog")
    drive_loop: bool = Field(False, description="each drive's own link-torque loop (the catalog's `drive`): it "
                                                "compensates the joint friction down to a residual; off, the drive "
                                                "applies the reference as it is and the friction acts on the link")
    contacts: bool = Field(False, description="collisions with environment geoms (none by default; costs time)")
    noise_q: float = Field(0.0, ge=0, description="std of position noise (rad)")
    noise_v: float = Field(0.0, ge=0, description="std of velocity noise (rad/s)")
    noise_tau: float = Field(0.0, ge=0, description="std of torque-sensor noise (N m)")
    model_error: ModelErrorSpec = ModelErrorSpec()
    payload: Payload | None = Field(None, description="a load the tool holds (not in the controller's model)")
    seed: int = 0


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
        self.model = mujoco.MjModel.from_xml_string(self.mjcf)
        if not config.friction:
            self.model.dof_damping[:] = 0
            self.model.dof_frictionloss[:] = 0
        if not config.contacts:
            self.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
        self.data = mujoco.MjData(self.model)
        self._noisy = bool(config.noise_q or config.noise_v or config.noise_tau)
        names = [j.name for j in robot.joints]
        self.qadr = np.array([self.model.jnt_qposadr[self.model.joint(n).id] for n in names], dtype=int)
        self.vadr = np.array([self.model.jnt_dofadr[self.model.joint(n).id] for n in names], dtype=int)
        self.act = np.array([self.model.actuator(n).id for n in names], dtype=int)
        self.effort = np.array([j.effort for j in robot.joints])
        self.rng = np.random.default_rng(config.seed)
        self._applied = np.zeros(len(names))
        self._push: tuple[int, np.ndarray, np.ndarray | None] | None = None
        self.saturated_steps = 0  # steps whose commanded torque the motors could not give
        self._damping = self.model.dof_damping[self.vadr].copy()
        self._braked = np.zeros(len(names), dtype=bool)
        drives = {e.name: e.joint.drive for e in robot.bodies.actuated}
        self.loops = (TorqueLoops([drives[n] for n in names], self.effort, self.dt, np.random.default_rng([config.seed, 402]))
                      if config.drive_loop else None)


    def joints(self) -> tuple[np.ndarray, np.ndarray]:
        """Position and velocity as the drives' own encoders see them (no sensor noise)."""
        return self.data.qpos[self.qadr].copy(), self.data.qvel[self.vadr].copy()

    def brake(self, engaged: np.ndarray, damping: float) -> None:
        """Joint brakes: `engaged` joints get `damping` (N m s/rad), the others their own."""
        self.model.dof_damping[self.vadr] = np.where(engaged, damping, self._damping)
        self._braked = np.asarray(engaged, dtype=bool).copy()

    def friction(self) -> np.ndarray:
        """The friction torque acting on each joint now (damping and friction loss; brakes excluded)."""
        d = self.data
        f = -self._damping * d.qvel[self.vadr]
        rows = d.efc_type[:d.nefc] == mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF
        if rows.any():
            loss = np.zeros(self.model.nv)
            np.add.at(loss, d.efc_id[:d.nefc][rows], d.efc_force[:d.nefc][rows])
            f = f + loss[self.vadr]
        return f

    @property
    def dt(self) -> float:
        """The simulation step (s)."""
        return self.model.opt.timestep

    def reset(self, q: np.ndarray, v: np.ndarray | None = None) -> JointState:
        """Put the robot at `q`, at rest."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self.qadr] = q
        if v is not None:
            self.data.qvel[self.vadr] = v
        mujoco.mj_forward(self.model, self.data)
        self._applied[:] = 0
        if self.loops is not None:
            self.loops.sensed[:] = 0
            self.loops.integrator[:] = 0
        return self.state()

    def state(self) -> JointState:
        """The joints as the drives report them (with sensor noise, if configured)."""
        c = self.config
        q = self.data.qpos[self.qadr].copy()
        v = self.data.qvel[self.vadr].copy()
        tau = self._applied.copy() if self.loops is None else self.loops.sensed.copy()
        if not self._noisy:
            return JointState(q, v, tau, float(self.data.time))
        if c.noise_q:
            q += self.rng.normal(0, c.noise_q, q.shape)
        if c.noise_v:
            v += self.rng.normal(0, c.noise_v, v.shape)
        if c.noise_tau:
            tau += self.rng.normal(0, c.noise_tau, tau.shape)
        return JointState(q, v, tau, float(self.data.time))

    def step(self, tau: np.ndarray) -> JointState:
        """Apply a torque for one period (clamped to the motors' limits, and logged)."""
        applied = np.clip(tau, -self.effort, self.effort)
        if (np.abs(tau) > self.effort * (1 + 1e-9)).any():
            self.saturated_steps += 1
        self._applied = applied
        if self.loops is None:
            self.data.ctrl[self.act] = applied
        else:
            self.data.ctrl[self.act] = self.loops.motor(applied, self.friction(), self._braked)
        if self._push is not None:
            self._apply_push()
        mujoco.mj_step(self.model, self.data)
        return self.state()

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
