"""The application level: the API over a running robot, its state machine, its stream."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

import hand
from plugwork.examples import load_example
from plugwork.service.api import create_app
from plugwork.service.host import RobotHost
from plugwork.service.modes import ALLOWED, Refused, check_transition
from plugwork.sim import PlantConfig
from plugwork.sim.rig import VirtualRig

TOKEN = "test-token-0123"
WS = "ws://127.0.0.1"  # the test client's requests name the loopback address (others are refused)
AUTH = {"Authorization": f"Bearer {TOKEN}"}


def serve(catalog, example="arm4_pen"):
    """A robot host on a simulated rig of `example` (a generator: stopped when closed), in the
    model's own world: these tests are of the service (the realistic plant's own are in
    test_plant, the web app's drag on it in test_browser)."""
    rig = VirtualRig(load_example(example), catalog, PlantConfig(profile="ideal"))
    h = RobotHost(rig, catalog, rig=rig).start()
    yield h
    h.stop()


def app_client(host):
    """The app over `host`, through Starlette's test client (a generator)."""
    with TestClient(create_app(host, TOKEN), base_url="http://127.0.0.1") as c:
        yield c


host = pytest.fixture(scope="module")(serve)
client = pytest.fixture(scope="module")(app_client)


def ok(r, status=200):
    assert r.status_code == status, r.text
    return r.json()


def mode(client, m):
    return ok(client.post("/api/v1/mode", json={"mode": m}, headers=AUTH))


def wait(client, condition, timeout=10.0, hold=0.0):
    """The state once `condition` has held for `hold` seconds of the robot's time (a pause as
    the joints turn back is not rest)."""
    end, since = time.monotonic() + timeout, None
    while True:
        s = ok(client.get("/api/v1/state", headers=AUTH))
        if not condition(s):
            since = None
        elif since is None:
            since = s["time"]
        if since is not None and s["time"] - since >= hold:
            return s
        assert time.monotonic() < end, f"not reached within {timeout} s: mode {s['mode']}, q {s['q']}"
        time.sleep(0.02)


def still(s, tol=0.01):
    return max(abs(x) for x in s["v"]) < tol


ROUTES = [("GET", "/api/v1/robot"), ("GET", "/api/v1/robot/urdf"), ("GET", "/api/v1/state"), ("POST", "/api/v1/mode"),
          ("PUT", "/api/v1/controller/gains"), ("POST", "/api/v1/pose"), ("POST", "/api/v1/reference"),
          ("POST", "/api/v1/teach/record"), ("GET", "/api/v1/teach"), ("POST", "/api/v1/teach/sheet"),
          ("DELETE", "/api/v1/teach"), ("POST", "/api/v1/drawing"), ("POST", "/api/v1/drawing/x/run"),
          ("GET", "/api/v1/drawing/x"), ("POST", "/api/v1/rig/plug"), ("POST", "/api/v1/rig/hand"), ("GET", "/api/v1/catalog"),
          ("GET", "/api/v1/modules/1002/friction")]


@pytest.mark.parametrize("method, path", ROUTES)
def test_every_call_but_health_needs_the_token(client, host, method, path):
    q = host.state.q.copy()
    for headers in ({}, {"Authorization": "Bearer wrong-token"}, {"Authorization": TOKEN}):
        r = client.request(method, path, headers=headers, json={"mode": "running"})
        assert r.status_code == 401, (headers, r.text)
    r = client.request(method, path + "?token=nope", json={"mode": "running"})
    assert r.status_code == 401
    assert host.mode == "held" and np.abs(host.state.q - q).max() < 0.05  # nothing moved
    assert ok(client.get("/api/v1/health")) == {"ok": True}


def test_robot_and_its_files(client, host):
    robot = ok(client.get("/api/v1/robot", headers=AUTH))
    assert robot["dof"] == 4 and robot["model_version"] == host.rt.version
    assert [c["tip"] for c in robot["chains"]] == ["ee_A"] and robot["chains"][0]["tool"] == "pen"
    assert [j["serial"] for j in robot["joints"]] == [1002, 1003, 1005, 1007]
    assert all(j["lower"] < j["upper"] and j["effort"] > 0 for j in robot["joints"])
    assert [m["module"] for m in robot["modules"]][:2] == ["base_single", "joint_straight_l"]
    assert (robot["modules"][1]["parent"], robot["modules"][1]["connector"]) == ("base", "branch_1")
    assert [s["position"] for s in robot["network"]] == list(range(1, 9)) and robot["network"][1]["parent"] == 1
    aim = robot["aim"]  # χ as its incidence matrix: each connection's parent port and the child's port 0
    assert aim["rows"] == list(range(1, 9)) and len(aim["columns"]) == 7
    for c, (parent, child) in enumerate(aim["columns"]):
        on = {aim["rows"][r]: row[c] for r, row in enumerate(aim["ports"]) if row[c] is not None}
        assert on == {parent: robot["network"][child - 1]["parent_port"], child: 0}
    urdf = client.get("/api/v1/robot/urdf", headers=AUTH).text
    assert urdf.startswith("<?xml") and "A_m1_joint" in urdf and urdf == host.rt.robot.urdf
    assert "<group name=\"chain_A\">" in client.get("/api/v1/robot/srdf", headers=AUTH).text
    assert "<mujoco" in client.get("/api/v1/robot/mjcf", headers=AUTH).text
    assert client.get("/api/v1/robot/step", headers=AUTH).status_code == 404


def test_state_has_the_contract_keys(client):
    s = ok(client.get("/api/v1/state", headers=AUTH))
    assert {"mode", "time", "q", "v", "tau", "tips", "controller", "loop"} <= set(s)
    assert len(s["q"]) == 4 and set(s["tips"]) == {"ee_A"} and np.array(s["tips"]["ee_A"]["rotation"]).shape == (3, 3)
    assert {"mode", "reason", "fallbacks"} <= set(s["controller"]) and {"cycles", "overruns", "period_us_p99"} <= set(s["loop"])
    t0 = s["time"]
    assert wait(client, lambda s: s["time"] > t0 + 0.05)["loop"]["cycles"] > s["loop"]["cycles"]


def test_transition_table():
    for current, allowed in ALLOWED.items():
        for target in ("held", "running", "teaching", "drawing", "fault"):
            if target in allowed:
                check_transition(current, target)
            else:
                with pytest.raises(Refused, match=f"the robot is {current}"):
                    check_transition(current, target)
    assert "held" in ALLOWED["fault"] and ALLOWED["fault"] == {"held"}


def test_refused_requests_name_the_mode_and_change_nothing(client, host):
    mode(client, "held")
    q = host.state.q.copy()
    for path, body in (("/api/v1/teach/record", None), ("/api/v1/pose", {"home": True}),
                       ("/api/v1/reference", {"frame": "ee_A", "position": [0.7, 0, 0.9]})):
        r = client.post(path, json=body, headers=AUTH)
        assert r.status_code == 409 and r.json()["mode"] == "held" and "the robot is held" in r.json()["detail"], r.text
    r = client.post("/api/v1/mode", json={"mode": "drawing"}, headers=AUTH)  # entered only by running a drawing
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "mode"]
    assert host.mode == "held" and np.abs(host.state.q - q).max() < 0.01


@pytest.mark.parametrize("path, body, field", [
    ("/api/v1/mode", {"mode": "flying"}, "mode"),
    ("/api/v1/controller/gains", {"stiffness": [2500, 2500, 2500, 20, 20], "damping_ratio": 0.7}, "stiffness"),
    ("/api/v1/controller/gains", {"stiffness": [2500, 2500, 2500, 20, 20, 0], "damping_ratio": 9}, "damping_ratio"),
    ("/api/v1/pose", {"q": [0, 0, 0, 0], "duration": -1}, "duration"),
    ("/api/v1/reference", {"frame": "ee_A", "position": [0.5, 0, "x"]}, "position"),
    ("/api/v1/reference", {"frame": "ee_A", "position": [0.5, 0, 0.3], "extra": 1}, "extra"),
    ("/api/v1/drawing", {"shape": "star", "size_mm": 1e9}, "size_mm"),
    ("/api/v1/rig/plug", {"label": "a b", "module": "hub", "parent": "base", "connector": "branch_2"}, "label"),
    ("/api/v1/rig/hand", {"frame": "ee_A", "force": [1, 2]}, "force"),
    ("/api/v1/rig/hand", {"frame": "ee_A", "target": [0.5, 0, "up"]}, "target"),
])
def test_bad_input_is_422_naming_the_field(client, host, path, body, field):
    q = host.state.q.copy()
    r = client.post(path, json=body, headers=AUTH) if "gains" not in path else client.put(path, json=body, headers=AUTH)
    assert r.status_code == 422, r.text
    assert field in json.dumps(r.json()["detail"])
    assert np.abs(host.state.q - q).max() < 0.01


def test_non_finite_numbers_are_refused(client):
    body = '{"frame": "ee_A", "position": [NaN, 0, 0.3]}'
    r = client.post("/api/v1/reference", content=body, headers={**AUTH, "Content-Type": "application/json"})
    assert r.status_code == 422 and "position" in r.text
    body = '{"stiffness": [Infinity, 1, 1, 1, 1, 0], "damping_ratio": 0.7}'
    r = client.put("/api/v1/controller/gains", content=body, headers={**AUTH, "Content-Type": "application/json"})
    assert r.status_code == 422 and "stiffness" in r.text


def test_run_hold_pose_and_reference(client, host):
    mode(client, "running")
    robot = ok(client.get("/api/v1/robot", headers=AUTH))
    r = client.post("/api/v1/pose", json={"q": [0, 0, 0]}, headers=AUTH)
    assert r.status_code == 422 and "the robot has 4 joints" in r.json()["detail"]
    r = client.post("/api/v1/pose", json={"q": [0, 3.0, 0, 0]}, headers=AUTH)
    assert r.status_code == 422 and "outside its limits" in r.json()["detail"]
    r = client.post("/api/v1/pose", json={"q": [0.3, 0.6, 0.6, 0.3], "duration": 0.01}, headers=AUTH)
    assert r.status_code == 422 and "too short" in r.json()["detail"]
    target = [0.3, 0.6, 0.6, 0.3]
    tip_goal = tip_at(host, target)
    seq = host.events[-1]["seq"]
    move = ok(client.post("/api/v1/pose", json={"q": target}, headers=AUTH))
    # the Cartesian task (top priority) follows the pose's forward kinematics; joint friction
    # holds a compliant arm short until the move settles (service.settling), then it says so
    report = wait_event(host, "arrived", after=seq, timeout=move["duration_s"] + 10)
    s = wait(client, still, 5)
    assert np.linalg.norm(np.array(s["tips"]["ee_A"]["position"]) - tip_goal) < 0.001, report["message"]
    assert np.abs(np.array(s["q"]) - target).max() < 0.01 and s["controller"]["fallbacks"] == 0
    assert report["arrived"] and report["message"].startswith("arrived: ") and "mrad from the target" in report["message"]
    # a Cartesian reference, then one out of reach (refused, nothing moves)
    tip = np.array(s["tips"]["ee_A"]["position"])
    goal = tip + [-0.04, 0.03, -0.05]
    seq = host.events[-1]["seq"]
    ok(client.post("/api/v1/reference", json={"frame": "ee_A", "position": goal.tolist()}, headers=AUTH))
    # judged once the move says it settled, not by a deadline
    report = wait_event(host, "arrived", after=seq, timeout=20)
    s = wait(client, still, 5)
    tip_now = np.array(s["tips"]["ee_A"]["position"])
    assert np.linalg.norm(tip_now - goal) < 0.001, tip_now - goal
    assert report["error_mm"] == pytest.approx(np.linalg.norm(tip_now - goal) * 1e3, abs=1.0)
    said = "arrived" if report["error_mm"] <= 2.0 else "stopped short"
    assert report["message"].startswith(f"{said}: {report['error_mm']:.1f} mm from the target"), report
    q = np.array(s["q"])
    r = client.post("/api/v1/reference", json={"frame": "ee_A", "position": [2.0, 0, 0.2]}, headers=AUTH)
    assert r.status_code == 422 and "cannot move ee_A" in r.json()["detail"]
    r = client.post("/api/v1/reference", json={"frame": "ee_Q", "position": [0.5, 0, 0.2]}, headers=AUTH)
    assert r.status_code == 422 and "ee_Q" in r.json()["detail"]
    time.sleep(0.3)
    assert np.abs(np.array(ok(client.get("/api/v1/state", headers=AUTH))["q"]) - q).max() < 0.005
    seq = host.events[-1]["seq"]
    ok(client.post("/api/v1/pose", json={"home": True}, headers=AUTH))
    home_tip = tip_at(host, robot["home"])
    report = wait_event(host, "arrived", after=seq, timeout=20)
    s = wait(client, still, 5)
    assert report["arrived"] and np.abs(np.array(s["q"]) - robot["home"]).max() < 0.01
    assert np.linalg.norm(np.array(s["tips"]["ee_A"]["position"]) - home_tip) < 0.005
    # from home, a goal the four joints cannot reach with the pen's tilt held: settling spends
    # its offsets, and the move says that, not friction, holds it short
    seq = host.events[-1]["seq"]
    ok(client.post("/api/v1/reference", json={"frame": "ee_A", "position": (home_tip + [0.03, -0.02, 0.04]).tolist()},
                   headers=AUTH))
    report = wait_event(host, "arrived", after=seq, timeout=20)
    assert not report["arrived"] and "settling pushed as far as it may" in report["message"], report
    seq = host.events[-1]["seq"]
    ok(client.post("/api/v1/pose", json={"home": True}, headers=AUTH))  # home again, for the tests after this one
    assert wait_event(host, "arrived", after=seq, timeout=20)["arrived"]


def tip_at(host, q) -> np.ndarray:
    """ee_A's position at `q`, on a Data of this thread's own (the robot's is the loop's)."""
    import pinocchio as pin

    model = host.rt.robot.dynamics.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.asarray(q, float))
    return data.oMf[model.getFrameId("ee_A")].translation.copy()


def wait_event(host, kind, after: int = 0, timeout: float = 10.0) -> dict:
    end = time.monotonic() + timeout
    while True:
        found = [e for e in host.events_since(after) if e["event"] == kind]
        if found:
            return found[-1]
        assert time.monotonic() < end, f"no {kind!r} event within {timeout} s"
        time.sleep(0.02)


def test_a_drag_guides_the_tip_smoothly_and_never_through_the_table(client, host):
    """The page's hand: targets sent while the handle moves (20 a second), the hand following
    without letting go; a target below the table taken above it; the pen stays where it is let go."""
    mode(client, "running")
    mode(client, "teaching")
    s = ok(client.get("/api/v1/state", headers=AUTH))
    start, goal = np.array(s["tips"]["ee_A"]["position"]), np.array([0.55, 0.05, 0.15])
    vmax, zmin = 0.0, np.inf
    for k in range(1, 21):  # a one-second drag
        r = ok(client.post("/api/v1/rig/hand", json={"frame": "ee_A", "target": (start + (goal - start) * k / 20).tolist()},
                           headers=AUTH))
        assert r["target"] == pytest.approx((start + (goal - start) * k / 20).tolist())
        time.sleep(0.05)
        s = ok(client.get("/api/v1/state", headers=AUTH))
        vmax, zmin = max(vmax, np.abs(s["v"]).max()), min(zmin, s["tips"]["ee_A"]["position"][2])
    s = wait(client, lambda s: np.linalg.norm(np.array(s["tips"]["ee_A"]["position"]) - goal) < 0.003 and still(s), 10,
             hold=0.3)
    assert vmax < 1.0 and zmin > 0.1
    tilt = np.degrees(np.arccos(-np.array(s["tips"]["ee_A"]["rotation"])[2, 2]))
    assert tilt < 5.0  # the hand holds the pen upright, as a person teaching a sheet does
    below = ok(client.post("/api/v1/rig/hand", json={"frame": "ee_A", "target": [0.55, 0.05, -0.2]}, headers=AUTH))
    assert below["target"] == pytest.approx([0.55, 0.05, 0.01])
    s = wait(client, lambda s: s["tips"]["ee_A"]["position"][2] < 0.02 and still(s), 10)
    assert s["tips"]["ee_A"]["position"][2] > 0.0
    assert ok(client.delete("/api/v1/rig/hand", headers=AUTH))["target"] is None
    time.sleep(1.0)
    after = ok(client.get("/api/v1/state", headers=AUTH))
    assert np.linalg.norm(np.array(after["tips"]["ee_A"]["position"]) - s["tips"]["ee_A"]["position"]) < 0.003
    ok(client.post("/api/v1/rig/hand", json={"frame": "ee_A", "target": [0.55, 0.0, 0.35]}, headers=AUTH))
    wait(client, lambda s: s["tips"]["ee_A"]["position"][2] > 0.34 and still(s), 10)
    ok(client.delete("/api/v1/rig/hand", headers=AUTH))
    mode(client, "running")
    assert any(e["message"] == "mode: running → teaching" and e["from"] == "running" for e in host.events_since(0))


def test_gains_ramp_without_a_jump(client, host):
    mode(client, "running")
    r = client.put("/api/v1/controller/gains", json={"stiffness": [6000, 1, 1, 1, 1, 0], "damping_ratio": 0.7}, headers=AUTH)
    assert r.status_code == 422 and "stiffness" in r.json()["detail"]
    r = client.put("/api/v1/controller/gains", json={"stiffness": [2500, 2500, 2500, 20, 20, 5], "damping_ratio": 0.7}, headers=AUTH)
    assert r.status_code == 422 and "cannot be freed or bound" in r.json()["detail"]
    ok(client.put("/api/v1/controller/gains", json={"stiffness": [1000, 1000, 1000, 10, 10, 0], "damping_ratio": 1.0}, headers=AUTH))
    first = ok(client.get("/api/v1/state", headers=AUTH))["controller"]["stiffness"][0]
    assert first > 1000  # ramping, not stepped
    s = wait(client, lambda s: s["controller"]["stiffness"][0] == 1000, 3)
    assert s["controller"]["damping_ratio"] == 1.0 and s["controller"]["fallbacks"] == 0
    ok(client.put("/api/v1/controller/gains", json={"stiffness": [2500, 2500, 2500, 20, 20, 0], "damping_ratio": 0.7}, headers=AUTH))
    wait(client, lambda s: s["controller"]["stiffness"][0] == 2500, 3)


def guide_by_force(client, target):
    def hand_says(body):
        return ok(client.post("/api/v1/rig/hand", json={"frame": "ee_A", **body}, headers=AUTH))

    hand.guide(lambda: ok(client.get("/api/v1/state", headers=AUTH)), lambda p: hand_says({"target": p}),
               lambda: hand_says({"force": [0, 0, 0]}), target)


def test_teach_a_sheet_by_hand_and_draw_on_it(client, host):
    mode(client, "running")
    ok(client.post("/api/v1/pose", json={"home": True}, headers=AUTH))
    r = client.post("/api/v1/drawing", json={"shape": "square"}, headers=AUTH)
    if host.teaching.sheet() is None:
        assert r.status_code == 409 and "no sheet" in r.json()["detail"]
    mode(client, "teaching")
    ok(client.delete("/api/v1/teach", headers=AUTH))
    c = np.array([0.47, -0.05, 0.10])
    corners = [c, c + [0.10, 0, 0], c + [0, 0.10, 0]]
    for k, corner in enumerate(corners):
        guide_by_force(client, corner)
        rec = ok(client.post("/api/v1/teach/record", headers=AUTH))
        assert np.linalg.norm(np.array(rec["position"]) - corner) < 0.006
        assert len(ok(client.get("/api/v1/teach", headers=AUTH))["points"]) == k + 1
    sheet = ok(client.post("/api/v1/teach/sheet", headers=AUTH))
    assert sheet["width"] == pytest.approx(0.10, abs=0.01) and sheet["z"][2] == pytest.approx(1, abs=0.02)
    ok(client.post("/api/v1/teach/record", headers=AUTH))  # a fourth point on top of the third: too close
    ok(client.post("/api/v1/teach/record", headers=AUTH))
    r = client.post("/api/v1/teach/sheet", headers=AUTH)
    assert r.status_code == 422 and "sheet" in r.json()["detail"]
    guide_by_force(client, np.array([0.55, 0.0, 0.35]))  # lift the pen off the paper
    mode(client, "running")
    # a drawing: preview and verdict, refused inputs, then run it
    assert client.post("/api/v1/drawing", json={"shape": "dragon"}, headers=AUTH).status_code == 422
    r = client.post("/api/v1/drawing", json={"svg": "<svg"}, headers=AUTH)
    assert r.status_code == 422 and "svg" in r.json()["detail"]
    d = ok(client.post("/api/v1/drawing", json={"shape": "square", "size_mm": 50}, headers=AUTH))
    assert d["reachable"] and d["reason"] == "" and d["duration_s"] > 1 and len(d["preview"]) == 1
    pts = np.array(d["preview"][0])
    assert np.ptp(pts, axis=0).max() == pytest.approx(0.05, abs=1e-6)
    assert client.post("/api/v1/drawing/nope/run", headers=AUTH).status_code == 404
    ok(client.post(f"/api/v1/drawing/{d['id']}/run", headers=AUTH))
    assert wait(client, lambda s: s["mode"] == "drawing", 2)["drawing"]["id"] == d["id"]
    assert client.post("/api/v1/mode", json={"mode": "teaching"}, headers=AUTH).status_code == 409
    wait(client, lambda s: s["mode"] == "running", d["duration_s"] + 10)
    p = ok(client.get(f"/api/v1/drawing/{d['id']}", headers=AUTH))
    assert p["state"] == "done" and p["progress"] == 1.0
    assert 0 < p["rms_xy_error_mm"] <= p["max_xy_error_mm"] < 5.0
    assert sum(a[0] is not None for a in p["actual"]) > 100


def test_each_chain_of_two_arms_is_taught_on_its_own(catalog):
    """On a robot with two arms, points recorded with chain B's tip are B's alone: A keeps
    none and has no sheet to draw on; a tip the robot does not have is refused by name."""
    for h in serve(catalog, "two_arms"):
        for c in app_client(h):
            mode(c, "running")
            mode(c, "teaching")
            at_b = ok(c.post("/api/v1/teach/record?frame=ee_B", headers=AUTH))["position"]
            assert np.allclose(at_b, ok(c.get("/api/v1/state", headers=AUTH))["tips"]["ee_B"]["position"], atol=1e-3)
            b, a = ok(c.get("/api/v1/teach?frame=ee_B", headers=AUTH)), ok(c.get("/api/v1/teach", headers=AUTH))
            assert b["frame"] == "ee_B" and [p["position"] for p in b["points"]] == [at_b]
            assert a["frame"] == "ee_A" and a["points"] == [] and a["sheet"] is None
            r = c.delete("/api/v1/teach/last?frame=ee_A", headers=AUTH)
            assert r.status_code == 409 and "no recorded point of ee_A" in r.json()["detail"]
            r = c.post("/api/v1/teach/sheet?frame=ee_B", headers=AUTH)
            assert r.status_code == 422 and "three points recorded with ee_B" in r.json()["detail"] and "1 recorded" in r.json()["detail"]
            r = c.post("/api/v1/teach/record?frame=ee_C", headers=AUTH)
            assert r.status_code == 422 and "'ee_C'" in r.json()["detail"] and "ee_A, ee_B" in r.json()["detail"]
            mode(c, "running")
            r = c.post("/api/v1/drawing", json={"shape": "square", "frame": "ee_B"}, headers=AUTH)
            assert r.status_code == 409 and "no sheet for ee_B" in r.json()["detail"]
            ok(c.delete("/api/v1/teach/last?frame=ee_B", headers=AUTH))
            assert ok(c.get("/api/v1/teach?frame=ee_B", headers=AUTH))["points"] == []


def test_rig_changes_reconfigure_and_the_stream_says_so(client, host):
    seen = []
    with client.websocket_connect(f"{WS}/api/v1/stream?token={TOKEN}") as ws:
        first = ws.receive_json()
        assert first["type"] == "state" and len(first["q"]) == host.rt.robot.dof
        r = client.post("/api/v1/rig/plug", json={"label": "x", "module": "warp_drive", "parent": "base", "connector": "branch_2"},
                        headers=AUTH)
        assert r.status_code == 422 and "warp_drive" in r.json()["detail"]
        ok(client.post("/api/v1/rig/plug", json={"label": "side", "module": "joint_straight_m", "parent": "base",
                                                  "connector": "branch_2"}, headers=AUTH))
        t0 = time.monotonic()
        while time.monotonic() - t0 < 5:  # the stream flows on through the reconfiguration
            m = ws.receive_json()
            seen.append(m)
            done = any(x["type"] == "event" and x["event"] == "reconfigured" for x in seen)
            if done and sum(x["type"] == "state" for x in seen) >= 3:
                break
        states = [m for m in seen if m["type"] == "state"]
        assert any(m["type"] == "event" and m["event"] == "reconfigured" and m["dof"] == 5 for m in seen), [m.get("event") for m in seen]
        assert len(states) >= 3
    assert host.mode == "held" and ok(client.get("/api/v1/robot", headers=AUTH))["dof"] == 5
    assert any(m.get("message", "").startswith("reconfigured: 4 → 5 DOF") for m in seen)
    ok(client.post("/api/v1/rig/unplug", json={"label": "side"}, headers=AUTH))
    wait(client, lambda s: len(s["q"]) == 4 and s["mode"] == "held", 5)


def test_taught_points_undo_and_survive_a_reconfiguration(client, host):
    mode(client, "running")
    mode(client, "teaching")
    ok(client.delete("/api/v1/teach", headers=AUTH))
    r = client.delete("/api/v1/teach/last", headers=AUTH)
    assert r.status_code == 409 and "no recorded point" in r.json()["detail"]
    first = ok(client.post("/api/v1/teach/record", headers=AUTH))["position"]
    ok(client.post("/api/v1/teach/record", headers=AUTH))
    assert ok(client.delete("/api/v1/teach/last", headers=AUTH))["position"] is not None
    points = ok(client.get("/api/v1/teach", headers=AUTH))
    assert [p["position"] for p in points["points"]] == [first]
    assert points["points"][0]["dof"] == 4 and [s["name"] for s in points["suggested"]] == ["sheet 1", "sheet 2"]
    version = points["points"][0]["model_version"]
    ok(client.post("/api/v1/rig/plug", json={"label": "side", "module": "joint_straight_m", "parent": "base",
                                              "connector": "branch_2"}, headers=AUTH))
    wait(client, lambda s: len(s["q"]) == 5, 5)
    kept = ok(client.get("/api/v1/teach", headers=AUTH))["points"]
    assert kept == [{"position": first, "model_version": version, "dof": 4}]  # a place in the base frame: kept
    ok(client.post("/api/v1/rig/unplug", json={"label": "side"}, headers=AUTH))
    wait(client, lambda s: len(s["q"]) == 4 and s["mode"] == "held", 5)
    ok(client.delete("/api/v1/teach", headers=AUTH))


def test_stream_rate_and_origin_check(client):
    with client.websocket_connect(f"{WS}/api/v1/stream?token={TOKEN}") as ws:
        stamps = []
        while len(stamps) < 40:
            if ws.receive_json()["type"] == "state":
                stamps.append(time.monotonic())
    assert np.median(np.diff(stamps)) < 0.03  # 50 Hz, with margin for a busy machine
    for url, headers in ((f"/api/v1/stream?token={TOKEN}", {"origin": "http://evil.example"}),
                         (f"/api/v1/stream?token={TOKEN}&hz=nan", {}), (f"/api/v1/stream?token={TOKEN}&hz=fast", {}),
                         (f"/api/v1/stream?token={TOKEN}&hz=1e6", {}),
                         ("/api/v1/stream", {}), ("/api/v1/stream?token=wrong", {})):
        with pytest.raises(WebSocketDisconnect) as e:
            with client.websocket_connect(WS + url, headers=headers) as ws:
                ws.receive_json()
        assert e.value.code == 1008
    with client.websocket_connect(f"{WS}/api/v1/stream?token={TOKEN}", headers={"origin": "http://127.0.0.1"}) as ws:
        assert ws.receive_json()["type"] == "state"


def test_page_needs_the_token_and_ships_its_assets(client):
    """The page: refused without the token, served with it (which leaves the token in a cookie on
    this module's shared client: taken away after, so that no other test finds it there)."""
    try:
        assert client.get("/").status_code == 401
        page = client.get(f"/?token={TOKEN}")
        assert page.status_code == 200 and "/static/app.js" in page.text and "importmap" in page.text
        assert "https://" not in page.text and "http://" not in page.text  # nothing from a CDN
        for asset in ("/static/app.js", "/static/vendor/three/three.module.min.js", "/static/vendor/urdf-loader/URDFLoader.js",
                      "/static/vendor/uplot/uPlot.iife.min.js"):
            assert client.get(asset).status_code == 200, asset
        # the app's own modules, as the browser finds them: the page's scripts and what each imports
        import re

        todo, seen = re.findall(r'src="(/static/[\w.]+\.js)"', page.text), set()
        while todo:
            module = todo.pop()
            if module in seen:
                continue
            seen.add(module)
            r = client.get(module)
            assert r.status_code == 200 and "javascript" in r.headers["content-type"], module
            todo += re.findall(r"from '(/static/[\w.]+\.js)'", r.text)
        assert {"/static/app.js", "/static/ui.js", "/static/scene.js", "/static/teaching.js", "/static/modules.js"} <= seen
    finally:
        client.cookies.clear()


def test_rig_endpoints_are_404_on_a_real_bus(catalog):
    rig = VirtualRig(load_example("arm4_pen"), catalog, PlantConfig())
    h = RobotHost(rig, catalog, rig=None).start()  # the rig stands for hardware: no hand, no wrench
    try:
        with TestClient(create_app(h, TOKEN), base_url="http://127.0.0.1") as c:
            for path, body in (("/api/v1/rig/plug", {"label": "a", "module": "hub", "parent": "base", "connector": "branch_2"}),
                               ("/api/v1/rig/hand", {"frame": "ee_A", "force": [1, 0, 0]})):
                r = c.post(path, json=body, headers=AUTH)
                assert r.status_code == 404 and "real bus" in r.json()["detail"]
            assert ok(c.get("/api/v1/catalog", headers=AUTH))["rig"] == {"modules": [], "free_connectors": []}
    finally:
        h.stop()


def test_a_mount_rotation_set_from_the_app_remodels_the_robot(client, host):
    robot = ok(client.get("/api/v1/robot", headers=AUTH))
    shoulder = next(m for m in robot["modules"] if m["module"] == "joint_elbow_l")
    assert shoulder["omega_deg"] == 0
    assert client.put("/api/v1/modules/999/mount", json={"omega_deg": 90}, headers=AUTH).status_code == 404
    assert client.put(f"/api/v1/modules/{robot['modules'][0]['serial']}/mount", json={"omega_deg": 90}, headers=AUTH).status_code == 422
    r = client.put(f"/api/v1/modules/{shoulder['serial']}/mount", json={"omega_deg": 1e9}, headers=AUTH)
    assert r.status_code == 422 and "omega_deg" in r.text
    version = robot["model_version"]
    urdf = client.get("/api/v1/robot/urdf", headers=AUTH).text
    ok(client.put(f"/api/v1/modules/{shoulder['serial']}/mount", json={"omega_deg": 90}, headers=AUTH))
    wait(client, lambda s: s["model_version"] > version and s["mode"] == "held", 5)
    after = ok(client.get("/api/v1/robot", headers=AUTH))
    assert next(m for m in after["modules"] if m["serial"] == shoulder["serial"])["omega_deg"] == pytest.approx(90)
    assert client.get("/api/v1/robot/urdf", headers=AUTH).text != urdf  # the mount joint turned by 90°
    ok(client.put(f"/api/v1/modules/{shoulder['serial']}/mount", json={"omega_deg": 0}, headers=AUTH))
    wait(client, lambda s: s["model_version"] > version + 1, 5)


def test_a_joint_units_friction_is_shown_against_the_catalogs(catalog, tmp_path, client):
    """The module panel's curve: for a unit with an identified law in the store, that law and
    the catalog's, as torque against speed up to the joint's limit, with the spreads; for a
    unit without, the catalog's alone; a serial that is no joint unit is named back."""
    from plugwork.catalog.units import FrictionEstimate, UnitParameters, friction_torque
    from plugwork.store import ModuleStore

    robot = ok(client.get("/api/v1/robot", headers=AUTH))
    plain = robot["joints"][1]
    shown = ok(client.get(f"/api/v1/modules/{plain['serial']}/friction", headers=AUTH))
    assert shown["identified"] is None and shown["identified_torque"] is None
    assert shown["joint"] == plain["name"] and max(shown["velocity"]) == pytest.approx(plain["velocity"])
    v, t = np.array(shown["velocity"]), np.array(shown["catalog_torque"])
    law = shown["catalog"]
    np.testing.assert_allclose(t, friction_torque(law["viscous"], law["coulomb"], v, law["stribeck"], law["stribeck_velocity"],
                                                  law["offset"]), atol=1e-12)
    assert t[-1] > law["coulomb"] > 0 and np.all(np.diff(t) >= 0)

    first = robot["joints"][0]
    unit = next(m for m in robot["modules"] if m["serial"] == first["serial"])
    code = catalog.by_name(unit["module"]).identifier.product_code
    store = ModuleStore(tmp_path / "modules.sqlite")
    estimate = FrictionEstimate(viscous=0.9, coulomb=1.5, viscous_std=0.02, coulomb_std=0.05,
                                terms=("viscous", "coulomb", "stribeck"), stribeck=0.6, stribeck_std=0.1,
                                stribeck_velocity=0.06)
    store.identified("arm4", "full", [UnitParameters(serial=first["serial"], product_code=code, friction=estimate)], {})
    rig = VirtualRig(load_example("arm4_pen"), catalog, PlantConfig(profile="ideal"))
    h = RobotHost(rig, catalog, rig=rig, store=tmp_path / "modules.sqlite").start()
    try:
        with TestClient(create_app(h, TOKEN), base_url="http://127.0.0.1") as c:
            shown = ok(c.get(f"/api/v1/modules/{first['serial']}/friction", headers=AUTH))
            assert shown["identified"]["terms"] == ["viscous", "coulomb", "stribeck"]
            assert shown["identified"]["std"]["coulomb"] == 0.05 and shown["identified"]["stribeck"] == 0.6
            v, t = np.array(shown["velocity"]), np.array(shown["identified_torque"])
            np.testing.assert_allclose(t, friction_torque(0.9, 1.5, v, 0.6, 0.06), atol=1e-12)
            slow = np.argmin(np.abs(v - 0.03))  # the Stribeck bump: above Coulomb at a crawl
            assert t[slow] > 1.5 + 0.9 * v[slow] + 0.3
            assert shown["catalog"] == ok(client.get(f"/api/v1/modules/{first['serial']}/friction", headers=AUTH))["catalog"]
            r = c.get("/api/v1/modules/4242/friction", headers=AUTH)
            assert r.status_code == 404 and f"{first['serial']} ({first['name']})" in r.json()["detail"]
    finally:
        h.stop()


def test_the_robot_is_identified_from_the_api_and_its_units_keep_it(catalog, tmp_path):
    """POST /identification on the running robot (the realistic plant: the catalog is not the
    world): it excites, estimates, keeps every unit's parameters by serial, and the robot is
    held and remodelled with them; GET /modules/{serial} shows the unit's record. One that is
    stopped midway by a change of mode says so and keeps nothing; a second at once is refused."""
    import threading

    rig = VirtualRig(load_example("arm4_pen"), catalog, PlantConfig())
    h = RobotHost(rig, catalog, rig=rig, store=tmp_path / "modules.sqlite").start()
    try:
        with TestClient(create_app(h, TOKEN), base_url="http://127.0.0.1") as c:
            serial = ok(c.get("/api/v1/robot", headers=AUTH))["joints"][1]["serial"]
            end = time.monotonic() + 10
            while (u := ok(c.get(f"/api/v1/modules/{serial}", headers=AUTH)))["history"] is None:  # written after discovery
                assert time.monotonic() < end
                time.sleep(0.1)
            assert u["kind"] == "joint" and u["identified"] is None and u["history"]["identifications"] == []
            assert c.get("/api/v1/modules/4242", headers=AUTH).status_code == 404
            r = c.post("/api/v1/identification", json={"duration_s": 6}, headers=AUTH)
            assert r.status_code == 409 and "needs it running" in r.json()["detail"]
            mode(c, "running")
            version = ok(c.get("/api/v1/state", headers=AUTH))["model_version"]
            d = ok(c.post("/api/v1/identification", json={"duration_s": 6}, headers=AUTH))
            assert d["outcome"] == "improved" and d["kind"] == "full" and len(d["units"]) >= 4
            # the catalog is not the world: the held-out residual falls overall, and on no joint
            # does it grow (a joint the catalog already fits may come out "same")
            assert "worse" not in d["verdict"] and d["verdict"].count("better") >= 2, d
            assert sum(d["rms_after_nm"]) < 0.5 * sum(d["rms_before_nm"]), d
            s = wait(c, lambda s: s["model_version"] == version + 1, 5)
            assert s["mode"] == "held"  # remodelled with what was found
            u = ok(c.get(f"/api/v1/modules/{serial}", headers=AUTH))
            assert u["identified"]["friction"]["viscous"] > 0 and len(u["history"]["identifications"]) == 1
            assert any(e["event"] == "identification" and e.get("done") for e in h.events)

            mode(c, "running")
            answer = {}
            th = threading.Thread(target=lambda: answer.update(r=c.post("/api/v1/identification", json={"duration_s": 6},
                                                                         headers=AUTH)))
            th.start()
            wait(c, lambda s: s["mode"] == "identifying", 20)
            r = c.post("/api/v1/identification", json={"duration_s": 6}, headers=AUTH)
            assert r.status_code == 409 and "an identification is running" in r.json()["detail"]
            mode(c, "running")  # the person stops it
            th.join(20)
            assert answer["r"].status_code == 409 and "stopped: mode: identifying → running" in answer["r"].json()["detail"]
            assert ok(c.get("/api/v1/state", headers=AUTH))["mode"] == "running"
            assert len(ok(c.get(f"/api/v1/modules/{serial}", headers=AUTH))["history"]["identifications"]) == 1
    finally:
        h.stop()


def test_a_settled_tip_gives_way_to_a_push_and_comes_back(client, host):
    """After a move has settled, a hand pushing the tip 30 N sideways moves it (compliance:
    the settling does not fight a push, and its offsets stay bounded); let go, the tip comes
    back to the goal and settles there again."""
    from plugwork.service.settling import REACH

    mode(client, "running")
    tip = np.array(ok(client.get("/api/v1/state", headers=AUTH))["tips"]["ee_A"]["position"])
    goal = tip + [0.02, 0.0, -0.02]
    seq = host.events[-1]["seq"]
    ok(client.post("/api/v1/reference", json={"frame": "ee_A", "position": goal.tolist()}, headers=AUTH))
    assert wait_event(host, "arrived", after=seq, timeout=20)["arrived"]
    ok(client.post("/api/v1/rig/hand", json={"frame": "ee_A", "force": [0.0, 30.0, 0.0]}, headers=AUTH))
    pushed = wait(client, lambda s: still(s) and np.linalg.norm(np.array(s["tips"]["ee_A"]["position"]) - goal) > 0.008, 5)
    time.sleep(1.0)  # held there: the offsets do not wind up against the hand
    assert max(np.linalg.norm(g.offset) for g in host.moves.plugin.settle.goals) < REACH
    gave = np.linalg.norm(np.array(pushed["tips"]["ee_A"]["position"]) - goal)
    ok(client.delete("/api/v1/rig/hand", headers=AUTH))
    s = wait(client, lambda s: still(s, 0.002) and np.linalg.norm(np.array(s["tips"]["ee_A"]["position"]) - goal) < 0.001, 10)
    assert gave > 0.008 and s["controller"]["fallbacks"] == 0


def test_the_edges_refuse_foreign_hosts_and_big_bodies_and_keep_the_page_to_its_assets(client, host):
    r = client.get("/api/v1/health", headers={"host": "evil.example:8321"})  # a DNS-rebinding page's request
    assert r.status_code == 421 and "evil.example" in r.json()["detail"] and "--allow-host" in r.json()["detail"]
    assert client.get("/api/v1/state", headers={**AUTH, "host": "localhost:8321"}).status_code == 200
    with pytest.raises(WebSocketDisconnect):
        with client.websocket_connect(f"{WS}/api/v1/stream?token={TOKEN}", headers={"host": "evil.example"}) as ws:
            ws.receive_json()
    # a body is refused by its length before it is read, or, sent without one, once it passes the bound
    r = client.post("/api/v1/design", headers={**AUTH, "content-length": str(64 * 1024 * 1024)}, content=b"{}")
    assert r.status_code == 413 and "over 4 MB" in r.json()["detail"]
    chunks = (b" " * (1024 * 1024) for _ in range(64))
    r = client.post("/api/v1/design", headers={**AUTH, "content-type": "application/json"}, content=chunks)
    assert r.status_code == 413 and "over 4 MB" in r.json()["detail"]
    # the page: the token moves into a cookie the page's scripts cannot read, which then carries it
    page = client.get(f"/?token={TOKEN}")
    cookie = page.headers["set-cookie"]
    assert "plugwork_token=" in cookie and "HttpOnly" in cookie and "SameSite=strict" in cookie.replace("Strict", "strict")
    policy = page.headers["content-security-policy"]
    assert "default-src 'self'" in policy and "script-src 'self' 'sha256-" in policy and "unsafe" not in policy
    assert page.headers["referrer-policy"] == "no-referrer"
    client.cookies.set("plugwork_token", TOKEN)
    try:
        assert client.get("/").status_code == 200 and client.get("/api/v1/state").status_code == 200
    finally:
        client.cookies.clear()
    assert client.get("/api/v1/state").status_code == 401


def test_every_route_a_schema_names_is_served():
    """The request and answer models name their route in their docstrings (the OpenAPI page
    shows them): each one names a route that exists, with its method."""
    import inspect
    import re

    from plugwork.service import schemas

    paths = create_app(None, TOKEN).openapi()["paths"]  # what the OpenAPI page describes
    served = {(method.upper(), path) for path, ops in paths.items() for method in ops}
    named = []
    for name, cls in inspect.getmembers(schemas, inspect.isclass):
        doc = inspect.getdoc(cls) or ""
        for method, path in re.findall(r"\b(GET|POST|PUT|DELETE) (/api/v1/[\w/{}\-]+)", doc):
            named.append((name, method, path))
            assert (method, path) in served, f"{name} names {method} {path}, which is not served"
    assert len(named) >= 12


def test_every_answer_is_what_its_route_declares(client, host):
    """Every JSON route declares its answer's model (the OpenAPI page shows it); FastAPI checks
    each handler's answer against it, and the two hot reads, sent as ready JSON, are checked
    here against theirs."""
    from plugwork.service.schemas import RobotOut, StateOut

    paths = create_app(None, TOKEN).openapi()["paths"]
    for path, ops in paths.items():
        if not path.startswith("/api/v1/") or path == "/api/v1/robot/{kind}":  # the robot's files are text
            continue
        for method, op in ops.items():
            content = op["responses"]["200"].get("content", {}).get("application/json", {})
            assert "$ref" in content.get("schema", {}), f"{method.upper()} {path} declares no answer model"
    RobotOut.model_validate(ok(client.get("/api/v1/robot", headers=AUTH)))
    StateOut.model_validate(ok(client.get("/api/v1/state", headers=AUTH)))
