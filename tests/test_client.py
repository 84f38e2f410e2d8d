"""The paper's experiment driven only through the network API, by `plugwork.client`, against
`plugwork serve` running in another process; and the loop's isolation from its clients."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

import hand
from plugwork.client import Client
from plugwork.service.server import launch

TOKEN = "client-test-token"


@pytest.fixture
def server():
    proc, url, line = launch(TOKEN, "--plant", "ideal")  # the API and its client, in the model's world
    assert f"{url}/?token={TOKEN}" in line, line
    client = Client(url, TOKEN)
    yield client, proc
    client.close()
    proc.terminate()  # SIGTERM: uvicorn stops, the robot is held, the loop stops
    out, err = proc.communicate(timeout=20)
    assert "robot held, loop stopped" in out, out + err
    assert "Traceback" not in err, err


def guide(robot: Client, target, timeout: float = 25.0) -> None:
    hand.guide(robot.state, robot.hand_to, robot.let_go, target, timeout=timeout)


def above(sheet: dict, height: float = 0.03) -> list[float]:
    """A point `height` above the middle of a sheet (from the API's sheet description)."""
    o, x, y, z = (np.array(sheet[k]) for k in ("origin", "x", "y", "z"))
    return (o + sheet["width"] / 2 * x + sheet["height"] / 2 * y + height * z).tolist()


def teach(robot: Client, corners, point: bool = True) -> dict:
    robot.mode("teaching")
    robot.clear_points()
    for c in corners:
        guide(robot, c)
        robot.record()
    sheet = robot.sheet()
    guide(robot, above(sheet))  # and lifts the pen off the paper before letting go
    robot.mode("running")
    if not point:
        return sheet
    # then points the pen at the paper (as with the app's Cartesian target), ready to draw
    move = robot.reference("ee_A", above(sheet), axis=(-np.array(sheet["z"])).tolist())
    time.sleep(move["duration_s"])
    robot.wait(lambda s: max(abs(x) for x in s["v"]) < 0.005, timeout=5)
    return sheet


def draw(robot: Client, shape: str, size_mm: float) -> dict:
    d = robot.drawing(shape, size_mm=size_mm)
    assert d["reachable"], d["reason"]
    robot.run_drawing(d["id"])
    robot.wait(lambda s: s["mode"] == "running" and s["drawing"] is None, timeout=d["duration_s"] + 20)
    p = robot.drawing_progress(d["id"])
    assert p["state"] == "done"
    s = robot.state()
    print("drawing", d["duration_s"], p["max_xy_error_mm"], s["controller"], s["loop"])
    return p


@pytest.mark.slow
def test_the_papers_experiment_through_the_api(server):
    robot, _ = server
    assert robot.robot()["dof"] == 4 and robot.state()["mode"] == "held"
    robot.mode("running")
    sheet1 = teach(robot, [[0.47, -0.06, 0.10], [0.59, -0.06, 0.10], [0.47, 0.06, 0.10]])
    assert sheet1["width"] == pytest.approx(0.12, abs=0.01)
    p1 = draw(robot, "square", 60)
    assert 0 < p1["rms_xy_error_mm"] <= p1["max_xy_error_mm"] < 5.0  # the bounds `plugwork demo` is held to
    # sheet 2, farther away: the 4-DOF arm's tip gets to its corners, but it cannot hold the pen
    # normal to it there, so the drawing is refused before anything moves
    far = [[0.80, -0.04, 0.10], [0.88, -0.04, 0.10], [0.80, 0.04, 0.10]]
    teach(robot, far, point=False)
    q = robot.state()["q"]
    refused = robot.drawing("square", size_mm=40)
    assert not refused["reachable"] and "the 4-DOF robot cannot reach" in refused["reason"]
    assert np.abs(np.array(robot.state()["q"]) - q).max() < 0.01
    robot.mode("held")
    # plug one more joint module between the fore link and the wrist: 5 DOF, without a restart
    robot.insert("extra", "joint_elbow_m", "fore_link", "output")
    robot.wait(lambda s: len(s["q"]) == 5 and s["mode"] == "held", timeout=10)
    assert robot.robot()["dof"] == 5
    robot.mode("running")
    teach(robot, far)
    p2 = draw(robot, "square", 40)
    assert 0 < p2["rms_xy_error_mm"] <= p2["max_xy_error_mm"] < 5.0
    assert robot.state()["controller"]["fallbacks"] == 0


@pytest.mark.slow
def test_the_loop_runs_on_under_clients(server):
    """A streaming client, requests in a loop, and a client that never reads its stream."""
    robot, _ = server
    time.sleep(1.0)
    idle = robot.state()["loop"]
    from websockets.sync.client import connect

    stop = threading.Event()
    counts = {"stream": 0, "requests": 0}

    def stream():
        for m in robot.stream(hz=100):
            counts["stream"] += m["type"] == "state"
            if stop.is_set():
                return

    def requests():
        while not stop.is_set():
            robot.state()
            robot.robot()
            counts["requests"] += 1

    url = robot.url.replace("http", "ws", 1) + f"/api/v1/stream?token={TOKEN}&hz=200"
    with connect(url):  # a client that never reads its stream
        threads = [threading.Thread(target=stream, daemon=True), threading.Thread(target=requests, daemon=True)]
        for t in threads:
            t.start()
        time.sleep(4.0)
        t0 = time.monotonic()
        loaded = robot.state()["loop"]
        answer_s = time.monotonic() - t0
        stop.set()
    assert counts["stream"] > 100 and counts["requests"] > 20
    assert answer_s < 5.0  # the server stays responsive
    # the loop runs on, not blocked by the client that never reads; how well it keeps its
    # period under load is `plugwork bench app`'s figure, which a busy machine may change
    assert loaded["cycles"] - idle["cycles"] > 500
