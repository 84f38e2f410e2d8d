"""Elastic gears in the simulated world: a second state per joint whose module declares a
gear stiffness (`plant.gear_stiffness`).

The model the controller has is rigid; the plant's joint becomes two: the motor's side (a
rotor on the joint's axis in the parent body, carrying the reflected rotor inertia, the
gear's friction, the brake and the motor) and the link on the original hinge, coupled by a
fixed tendon θ − q with the gear's stiffness and damping (MuJoCo integrates it, implicitly
in its damping). The encoders and the torque sensor are on the link's side, as in
torque-controlled modules: the sensor reads the torque the gear transmits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

#: a rotor body's own mass and inertia: negligible (the reflected rotor inertia is its joint's armature)
ROTOR_MASS, ROTOR_INERTIA = 1e-6, 1e-9


@dataclass(frozen=True)
class Gear:
    """One elastic joint: its stiffness (N m/rad) and damping ratio."""

    joint: str
    stiffness: float
    damping_ratio: float


def rotor(joint: str) -> str:
    """The name of an elastic joint's motor-side hinge (and of its body and tendon)."""
    return f"{joint}_rotor"


def with_elastic_gears(spec: mujoco.MjSpec, gears: list[Gear]) -> None:
    """Each of `gears` made elastic in the plant's model (see the module's docstring)."""
    for g in gears:
        link = spec.joint(g.joint)
        body = link.parent
        r = body.parent.add_body(name=rotor(g.joint), pos=body.pos, quat=body.quat, mass=ROTOR_MASS,
                                 inertia=[ROTOR_INERTIA] * 3)
        motor = r.add_joint(name=rotor(g.joint), type=mujoco.mjtJoint.mjJNT_HINGE, axis=link.axis)
        motor.armature, motor.frictionloss, motor.solref_friction = link.armature, link.frictionloss, link.solref_friction
        motor.damping, motor.range, motor.limited = link.damping.copy(), link.range, link.limited
        link.armature, link.frictionloss, link.damping = 0.0, 0.0, [0.0, 0.0, 0.0]
        spec.actuator(g.joint).target = rotor(g.joint)
        tendon = spec.add_tendon(name=rotor(g.joint))
        critical = 2 * math.sqrt(g.stiffness * max(float(motor.armature), 1e-9))
        tendon.stiffness, tendon.damping = [g.stiffness, 0.0, 0.0], [g.damping_ratio * critical, 0.0, 0.0]
        tendon.springlength = [0.0, 0.0]  # relaxed where motor and link agree
        tendon.wrap_joint(rotor(g.joint), 1.0)
        tendon.wrap_joint(g.joint, -1.0)


#: a substep's share of the fastest gear mode's period (ω·dt): MuJoCo's explicit position update is
#: stable well below 2, and accurate below about a third
STEP_OF_MODE = 0.3


def substeps(model: mujoco.MjModel, gears: list[Gear], dt: float) -> int:
    """How many steps of MuJoCo each period of `dt` needs for the gears' fastest mode: each
    gear's stiffness on the link's inertia about its joint at the model's reference pose."""
    if not gears:
        return 1
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    fastest = max(math.sqrt(g.stiffness / max(M[i, i], 1e-9))
                  for g in gears for i in [model.jnt_dofadr[model.joint(g.joint).id]])
    return max(1, math.ceil(fastest * dt / STEP_OF_MODE))
