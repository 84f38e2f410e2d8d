"""The robot's loop in its own process: the state board's seqlock, the state's encoding, and
what each side does when the other dies (`plugwork serve` as a user runs it)."""

from __future__ import annotations

import multiprocessing
import os
import signal
import time
from pathlib import Path

import httpx
import numpy as np
import pytest

from plugwork.app.netns import emulated_link, skip_reason
from plugwork.service.board import StateBoard
from plugwork.service.host import Published, pack_state, unpack_state
from plugwork.service.modes import Mode
from plugwork.service.server import launch

TOKEN = "loop-process-token"


def _writer(name: str, n: int, ready) -> None:
    board = StateBoard(name, create=True)
    ready.set()
    for k in range(1, n + 1):  # each state: its number, repeated as many times as it says (mod 97)
        board.write(k.to_bytes(4, "little") * (1 + k % 97))
        due = time.perf_counter() + 2e-5  # 50 kHz, fifty times the loop's rate
        while time.perf_counter() < due:
            pass
    time.sleep(0.5)
    board.close()


def test_a_reader_never_sees_a_half_written_state():
    """The writer changes both the content and the length of the state as fast as it can;
    every state the reader takes must be one the writer wrote whole."""
    name = f"plugwork-test-{os.getpid()}"
    ctx = multiprocessing.get_context("spawn")
    ready = ctx.Event()
    writer = ctx.Process(target=_writer, args=(name, 100_000, ready))
    writer.start()
    assert ready.wait(30)
    reader = StateBoard(name, create=False)
    seen, last = 0, 0
    try:
        while writer.is_alive() and seen < 20_000:
            data = reader.read()
            if data is None:
                continue
            k = int.from_bytes(data[:4], "little")
            assert data == k.to_bytes(4, "little") * (1 + k % 97), f"state {k} read torn"
            assert k >= last, "an older state after a newer one"
            seen += k != last
            last = k
    finally:
        reader.close()
        writer.join(30)
    assert seen > 100  # the reader did read while the writer wrote


def test_a_published_state_survives_its_encoding():
    rng = np.random.default_rng(3)
    q, v, tau = rng.normal(size=(3, 7))
    tips = {"ee_A": (rng.normal(size=3), np.linalg.qr(rng.normal(size=(3, 3)))[0]), "ee_B": (rng.normal(size=3), np.eye(3))}
    s = Published(1.25, Mode.DRAWING, "why", 3, q, v, tau, tips, ("stack", "", 2), (1.0, 2.0), 0.7, 10, 1, 1003.5,
                  ("abc", 0.5), 120, {7: {"digital_inputs": 5}})
    back = unpack_state(pack_state(s))
    assert back.mode is Mode.DRAWING and back.drawing == ("abc", 0.5) and back.drive_inputs == {7: {"digital_inputs": 5}}
    for name in ("q", "v", "tau"):
        np.testing.assert_array_equal(getattr(back, name), getattr(s, name))
    for k, (p, R) in tips.items():
        np.testing.assert_array_equal(back.tips[k][0], p)
        np.testing.assert_array_equal(back.tips[k][1], R)
    assert (back.time, back.reason, back.model_version, back.cycles, back.dc_sync_error_ns) == (1.25, "why", 3, 10, 120)


def test_a_robot_model_crosses_to_the_service_whole(catalog):
    """The service plans drawings with a copy of the loop's robot: built again from the
    pickled body tree, it has the same joints, kinematics and dynamics."""
    import pickle

    import pinocchio as pin

    from plugwork.examples import load_example
    from plugwork.model.robot import assembled_robot

    robot = assembled_robot(load_example("arm7_gripper"), catalog)
    copy = pickle.loads(pickle.dumps(robot))
    assert [(j.name, j.serial, j.lower, j.upper, j.coulomb) for j in copy.joints] == \
           [(j.name, j.serial, j.lower, j.upper, j.coulomb) for j in robot.joints]
    q = robot.q_home + np.linspace(-0.3, 0.3, robot.dof)
    for r in (robot, copy):
        pin.framesForwardKinematics(r.dynamics.model, r.dynamics.data, q)
    tip = robot.chains[0].tip
    np.testing.assert_allclose(copy.dynamics.data.oMf[copy.dynamics.frame_id(tip)].homogeneous,
                               robot.dynamics.data.oMf[robot.dynamics.frame_id(tip)].homogeneous, atol=1e-12)
    np.testing.assert_allclose(pin.rnea(copy.dynamics.model, copy.dynamics.data, q, q, q),
                               pin.rnea(robot.dynamics.model, robot.dynamics.data, q, q, q), atol=1e-9)
    np.testing.assert_array_equal(copy.dynamics.model.armature, robot.dynamics.model.armature)


def _serve():
    proc, url, line = launch(TOKEN, "--plant", "ideal")
    pid = int(proc.stdout.readline().rsplit(" ", 1)[1])  # "plugwork: the robot's loop runs in process PID"
    return proc, url, pid, httpx.Client(base_url=url + "/api/v1", headers={"Authorization": f"Bearer {TOKEN}"}, timeout=30)


def _gone(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/status").read_text().split("State:")[1].split()[0] in ("Z", "X")
    except (FileNotFoundError, IndexError):
        return True


def _wait(what, timeout: float = 30.0) -> None:
    end = time.monotonic() + timeout
    while not what():
        assert time.monotonic() < end, "timed out"
        time.sleep(0.05)


@pytest.mark.slow
def test_the_service_reports_fault_when_the_loop_process_dies():
    proc, url, pid, api = _serve()
    try:
        assert pid != proc.pid
        assert api.post("/mode", json={"mode": "running"}).json() == {"mode": "running"}
        before = api.get("/state").json()
        assert before["mode"] == "running" and before["loop"]["cycles"] > 0
        os.kill(pid, signal.SIGKILL)
        _wait(lambda: api.get("/state").json()["mode"] == "fault")
        state = api.get("/state").json()
        assert "loop process ended (killed by SIGKILL)" in state["reason"]
        refused = api.post("/mode", json={"mode": "held"})
        assert refused.status_code == 503 and "loop is not running" in refused.json()["detail"]
        assert api.post("/pose", json={"home": True}).status_code == 503
        assert api.get("/health").json() == {"ok": True}  # the service itself still answers
    finally:
        api.close()
        proc.terminate()
        out, err = proc.communicate(timeout=30)
    assert "robot held, loop stopped" in out, out + err


@pytest.mark.slow
def test_the_loop_process_goes_on_when_the_service_dies():
    proc, url, pid, api = _serve()
    board = None
    try:
        api.post("/mode", json={"mode": "running"})
        q0 = np.array(api.get("/state").json()["q"])
        proc.kill()  # the service, without a word
        proc.wait(timeout=30)  # (its output pipes stay open: the loop process writes to them too)
        board = StateBoard(f"plugwork-loop-{pid}", create=False)
        first = unpack_state(board.read())
        time.sleep(1.0)
        later = unpack_state(board.read())
        assert not _gone(pid)
        assert later.cycles > first.cycles + 100, "the loop stopped cycling"
        assert later.mode == Mode.RUNNING  # it goes on as it was: holding where it stood
        assert np.max(np.abs(later.q - q0)) < 0.01
        board.close()
        board = None
        os.kill(pid, signal.SIGTERM)  # how the orphaned loop is stopped, robot held first
        _wait(lambda: _gone(pid))
        assert not Path(f"/dev/shm/plugwork-loop-{pid}").exists()
    finally:
        api.close()
        if board is not None:
            board.close()
        if not _gone(pid):
            os.kill(pid, signal.SIGKILL)
        proc.stdout.close()
        proc.stderr.close()


def _run(api, timeout: float = 60.0) -> None:
    """Run, as a person would: a start that tripped a drive's watchdog (a busy machine: the
    state says which, and the runtime takes the drive to OP again) is held first, then run
    once the runtime holds no more."""
    end = time.monotonic() + timeout
    while (r := api.post("/mode", json={"mode": "running"})).status_code != 200:
        state = api.get("/state").json()
        assert time.monotonic() < end, (r.json(), state["reason"])
        if state["mode"] == "fault":
            api.post("/mode", json={"mode": "held"})
        time.sleep(0.2)
    assert r.json() == {"mode": "running"}


@pytest.mark.slow
@pytest.mark.skipif(skip_reason() is not None, reason=skip_reason() or "")
def test_the_drives_hold_when_the_loop_process_dies():
    """`plugwork serve --bus soem:IF` on CiA 402 drives: the loop process killed, the service
    says fault, and the drives hold on their watchdog where the arm was (ETG: SAFE-OP)."""
    import json

    with emulated_link("--example", "arm4_cia402", "--plant", "mujoco") as link:
        proc, url, line = launch(TOKEN, "--bus", f"soem:{link.iface}", timeout=180)
        pid = int(proc.stdout.readline().rsplit(" ", 1)[1])
        api = httpx.Client(base_url=url + "/api/v1", headers={"Authorization": f"Bearer {TOKEN}"}, timeout=30)
        try:
            _run(api)
            motion = lambda: json.loads(link.send("motion"))  # noqa: E731
            _wait(lambda: motion()["holding"] == [])  # the drives follow the master's torques
            robot = api.get("/robot").json()
            serials = [j["serial"] for j in robot["joints"]]
            drives = [p for m in robot["modules"] if m["serial"] in serials for p in m["positions"]]  # ring positions, from 1
            time.sleep(0.3)  # and still following a moment later: not in the middle of a bus re-read, whose
            _wait(lambda: motion()["holding"] == [])  # drives hold, their watchdogs off, until it ends
            assert link.send("mark") == "ok"
            os.kill(pid, signal.SIGKILL)
            _wait(lambda: api.get("/state").json()["mode"] == "fault")
            _wait(lambda: motion()["holding"] == serials, timeout=5)
            states = json.loads(link.send("states"))
            assert [states[p - 1] for p in drives] == [4] * len(drives), states  # SAFE-OP: their watchdog ran out
            time.sleep(0.5)
            assert motion()["joint_mrad"] < 2.0, motion()  # held where the arm was, not dropped
            assert "killed by SIGKILL" in api.get("/state").json()["reason"]
        except AssertionError as e:  # what the service and its loop said of it
            proc.terminate()
            raise AssertionError(f"{e}\nplugwork serve said:\n{proc.communicate(timeout=30)[1][-4000:]}") from None
        finally:
            api.close()
            proc.terminate()
            proc.communicate(timeout=30)
