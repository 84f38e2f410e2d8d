"""MuJoCo as an independent reader of the generated URDF (test helper)."""

from __future__ import annotations

import mujoco
import numpy as np

COMPILER = (
    '<mujoco><compiler fusestatic="false" balanceinertia="false" boundmass="0" boundinertia="0" '
    'discardvisual="true"/></mujoco>'
)


def load_urdf(urdf: str) -> mujoco.MjModel:
    """Compile as-is (no inertia balancing, no mass bounds, fixed bodies kept), passive terms off."""
    start = urdf.index("<robot")
    end = urdf.index(">", start) + 1
    m = mujoco.MjModel.from_xml_string(urdf[:end] + COMPILER + urdf[end:])
    m.dof_damping[:] = 0
    m.dof_frictionloss[:] = 0
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT | mujoco.mjtDisableBit.mjDSBL_CONTACT
    return m


def dof_order(m: mujoco.MjModel, names) -> np.ndarray:
    """Index into MuJoCo's dofs for Pinocchio's joint order."""
    return np.array([m.jnt_dofadr[m.joint(n).id] for n in names])


class MjProbe:
    def __init__(self, urdf: str, joint_names, armature=None) -> None:
        self.m = load_urdf(urdf)
        self.d = mujoco.MjData(self.m)
        self.idx = dof_order(self.m, joint_names)
        if armature is not None:  # the URDF cannot carry rotor inertia: give MuJoCo the same numbers
            self.m.dof_armature[self.idx] = armature

    def set(self, q, v=None):
        self.d.qpos[self.idx] = q
        self.d.qvel[:] = 0
        if v is not None:
            self.d.qvel[self.idx] = v
        mujoco.mj_forward(self.m, self.d)

    def mass_matrix(self):
        M = np.zeros((self.m.nv, self.m.nv))
        mujoco.mj_fullM(self.m, self.d, M)
        return M[np.ix_(self.idx, self.idx)]

    def bias(self):
        return self.d.qfrc_bias[self.idx].copy()

    def inverse(self, q, v, a):
        self.set(q, v)
        self.d.qacc[self.idx] = a
        mujoco.mj_inverse(self.m, self.d)
        return self.d.qfrc_inverse[self.idx].copy()

    def forward(self, q, v, tau):
        self.d.qpos[self.idx] = q
        self.d.qvel[self.idx] = v
        self.d.qfrc_applied[self.idx] = tau
        mujoco.mj_forward(self.m, self.d)
        self.d.qfrc_applied[:] = 0
        return self.d.qacc[self.idx].copy()

    def pose(self, body: str):
        b = self.m.body(body).id
        T = np.eye(4)
        T[:3, :3] = self.d.xmat[b].reshape(3, 3)
        T[:3, 3] = self.d.xpos[b]
        return T

    def jacobian(self, body: str):
        jp, jr = np.zeros((3, self.m.nv)), np.zeros((3, self.m.nv))
        mujoco.mj_jacBody(self.m, self.d, jp, jr, self.m.body(body).id)
        return np.vstack([jp, jr])[:, self.idx]
