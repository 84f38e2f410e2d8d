"""`plugwork bench moves`: how close the API's moves come, on a running `plugwork serve`.

For each plant (realistic, the default, and ideal) the benchmark starts `plugwork serve`
(arm4_pen) and, as a client, asks for three joint moves, each followed by a Cartesian
reference 5 cm off; once the move has settled (service.settling: SETTLE_S at most) and the
robot rests, it measures the worst joint's error and the tip's. The Cartesian goal after the
home pose is one the four joints cannot reach with the orientation held: it is reported on
its own, as the move says (stopped short).
"""

from __future__ import annotations

import secrets
import statistics
import time

import numpy as np

POSES = ([0.3, 0.6, 0.6, 0.3], [-0.2, 0.4, 0.9, -0.3], None)  # None: home
STEP = (0.03, -0.02, 0.04)  # m: each Cartesian reference, from where the joint move left the tip


def bench_moves(args) -> dict[str, tuple[float, str]]:
    """`plugwork bench moves`: the final errors of joint moves and Cartesian references."""
    from ..client import Client
    from ..service.server import launch
    from ..service.settling import SETTLE_S

    figures: dict[str, tuple[float, str]] = {}
    for plant in ("realistic", "ideal"):
        token = secrets.token_urlsafe(16)
        proc, url, _ = launch(token, "--plant", plant)
        robot = Client(url, token)
        suffix = "" if plant == "realistic" else "_ideal"
        try:
            robot.mode("running")
            home = np.array(robot.robot()["home"])
            joint, cartesian, unreachable = [], [], []
            for q in POSES:
                target = home if q is None else np.array(q)
                move = robot.pose(None if q is None else q, home=q is None)
                s = _rested(robot, move["duration_s"] + SETTLE_S)
                joint.append(1e3 * float(np.abs(np.array(s["q"]) - target).max()))
                goal = np.array(s["tips"]["ee_A"]["position"]) + STEP
                move = robot.reference("ee_A", goal.tolist())
                s = _rested(robot, move["duration_s"] + SETTLE_S)
                (unreachable if q is None else cartesian).append(
                    1e3 * float(np.linalg.norm(np.array(s["tips"]["ee_A"]["position"]) - goal)))
            figures[f"joint_error_mrad_max{suffix}"] = (max(joint), "mrad")
            figures[f"joint_error_mrad_median{suffix}"] = (statistics.median(joint), "mrad")
            figures[f"cartesian_error_mm_max{suffix}"] = (max(cartesian), "mm")
            figures[f"cartesian_error_mm_unreachable_orientation{suffix}"] = (unreachable[0], "mm")
        finally:
            robot.close()
            proc.terminate()
            proc.communicate(timeout=20)
    return figures


def _rested(robot, after: float) -> dict:
    """The state once `after` seconds have passed and the robot rests."""
    time.sleep(after + 0.3)
    return robot.wait(lambda s: max(abs(x) for x in s["v"]) < 0.003, timeout=10)
