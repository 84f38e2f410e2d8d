"""`plugwork bench control`: controller step and closed-loop speed on the example robots."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..bus.backends import read_assembly
from ..catalog import load_catalog
from ..control import PAPER_STACK, Controller
from ..control.qp import solve_levels
from ..control.trajectory import Circle, MinJerk
from ..examples import load_example
from ..model import build_robot
from ..sim import Plant, PlantConfig
from ..sim.closed_loop import run
from .timing import per_call_seconds

ROBOTS = {"arm4": "arm4_pen", "arm5": "arm5_pen", "arm7": "arm7_gripper", "two_arms": "two_arms"}
WITHOUT_SELF_COLLISION = PAPER_STACK.model_copy(
    update={"constraints": tuple(c for c in PAPER_STACK.constraints if c != "self_collision")})
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _raw_pinocchio(controller: Controller, q, v) -> float:
    """The Pinocchio calls one controller step makes (each frame's Jacobian, acceleration and
    pose read out), without anything around them."""
    model, data = controller.model, controller.data
    frames = [t.frame_id for t in controller.cartesian_tasks]

    def calls():
        pin.computeAllTerms(model, data, q, v)
        pin.updateFramePlacements(model, data)
        pin.computeMinverse(model, data, q)
        for fid in frames:
            pin.getFrameJacobian(model, data, fid, _LWA)
            pin.getFrameClassicalAcceleration(model, data, fid, _LWA).vector
            data.oMf[fid].homogeneous

    return per_call_seconds(calls, 2000)


def _qp_only(controller: Controller, q, v) -> float:
    """The DAQP levels alone, on the problem of this state (through DAQP's Python entry:
    what a step without plugwork's own work around the solver would pay)."""
    p = controller.problem(q, v)
    tol = controller.spec.priority_tolerance
    return per_call_seconds(lambda: solve_levels(p.rows, p.accel_rows, p.lower, p.upper, tol), 2000)


def bench_control(args) -> dict[str, tuple[float, str]]:
    """`plugwork bench control`: the step in a closed loop per robot, and its floor."""
    duration = (args.repeat or 3) * 1.0
    catalog = load_catalog()
    out: dict[str, tuple[float, str]] = {}
    for key, example in ROBOTS.items():
        reading = read_assembly(load_example(example), catalog)
        robot = build_robot(reading.snapshot, catalog)
        controller = Controller(robot)
        plant = Plant(robot, PlantConfig())
        plant.reset(robot.q_home)
        f = controller.frames[0]
        circle = Circle(controller.reference(f).pose[:3, 3], 0.04, 2.0, u=(0, 0, 1), w=(1, 0, 0))
        log = run(controller, plant, duration, {f: circle})
        q, v = log.q[len(log.q) // 2], log.v[len(log.v) // 2]
        out[f"step_us_median_{key}"] = (float(np.median(log.step_s) * 1e6), "us")
        out[f"step_us_p99_{key}"] = (float(np.percentile(log.step_s, 99) * 1e6), "us")
        out[f"real_time_factor_{key}"] = (log.real_time_factor, "x")
        pinocchio, qp = _raw_pinocchio(controller, q, v) * 1e6, _qp_only(controller, q, v) * 1e6
        out[f"pinocchio_us_{key}"] = (pinocchio, "us")
        out[f"qp_us_{key}"] = (qp, "us")
        out[f"floor_us_{key}"] = (pinocchio + qp, "us (the step's Pinocchio calls and DAQP solves, made alone)")
        out[f"step_over_floor_{key}"] = (out[f"step_us_median_{key}"][0] / (pinocchio + qp), "x")
        out[f"fallbacks_{key}"] = (float(log.fallback.sum()), "steps")
    out.update(_collision_cost(catalog))
    return out


def _collision_cost(catalog) -> dict[str, tuple[float, str]]:
    """The 7-DOF arm's step with the self-collision constraint busy (its tip's reference
    driven into its base, the arm folding onto itself), and the circle without the constraint."""
    robot = build_robot(read_assembly(load_example(ROBOTS["arm7"]), catalog).snapshot, catalog)
    out = {}
    for key, spec, busy in (("collision", PAPER_STACK, True), ("no_collision", WITHOUT_SELF_COLLISION, False)):
        controller = Controller(robot, spec)
        plant = Plant(robot, PlantConfig())
        plant.reset(robot.q_home)
        f = controller.frames[0]
        start = controller.reference(f).pose[:3, 3]
        path = (MinJerk.within(start, np.array([0.0, 0.0, 0.05]), 0.2, 1.0) if busy
                else Circle(start, 0.04, 2.0, u=(0, 0, 1), w=(1, 0, 0)))
        log = run(controller, plant, path.duration + 1.0 if busy else 3.0, {f: path})
        out[f"step_us_median_arm7_{key}"] = (float(np.median(log.step_s) * 1e6), "us")
        out[f"step_us_p99_arm7_{key}"] = (float(np.percentile(log.step_s, 99) * 1e6), "us")
    return out
