"""The design assistant in the service: POST /api/v1/design, its progress events, and a
proposal built on the simulated rig, which the runtime then discovers and runs."""

from __future__ import annotations

import json
import time

import pytest
import yaml
from test_design import SEVERAL
from test_service import AUTH, app_client, ok, serve

host = pytest.fixture(scope="module")(serve)  # its own robot: a test here rebuilds the rig
client = pytest.fixture(scope="module")(app_client)


@pytest.fixture(scope="module")
def design(client):
    return ok(client.post("/api/v1/design", json={"task_yaml": yaml.safe_dump(SEVERAL), "top": 2, "method": "exhaustive",
                                                  "budget": 8000}, headers=AUTH))


def test_a_task_in_gives_ranked_assemblies_out(design, catalog):
    assert design["method"] == "exhaustive" and design["exhaustive"]
    assert [p["rank"] for p in design["proposals"]] == [1, 2]
    best = design["proposals"][0]
    assert best["modules"] == 5 and best["dof"] == 2 and best["max_position_error_mm"] < 1.0
    assert [m["module"] for m in best["modules_list"]][0] == "base_single"
    assert yaml.safe_load(best["assembly_yaml"])["modules"] == [
        {k: v for k, v in m.items() if v is not None and not (k == "omega_deg" and v == 0)} for m in best["modules_list"]]


def test_the_search_reports_its_progress_on_the_stream(design, host):
    mine = [e for e in host.events_since(0) if e["event"] == "design" and e["id"] == design["id"]]
    assert mine[0]["evaluated"] == 0 and mine[-1].get("done") and mine[-1]["evaluated"] == design["evaluated"]
    assert [e["evaluated"] for e in mine] == sorted(e["evaluated"] for e in mine)


@pytest.mark.parametrize("body, words", [
    ({"task_yaml": "points: []\n"}, "the task has no points"),
    ({"task_yaml": "tool: hammer\npoints: [{xyz: [0.5, 0, 0.2]}]\n"}, "tool: no module named 'hammer'"),
    ({"task": {"points": [{"xyz": [0.5, 0, 0.2]}]}, "task_yaml": "points: []"}, "give either task"),
    ({"task_yaml": "points: [\n"}, "not valid YAML"),
])
def test_a_bad_task_is_422_naming_the_field(client, body, words):
    r = client.post("/api/v1/design", json=body, headers=AUTH)
    assert r.status_code == 422 and words in json.dumps(r.json()), r.text


def test_one_search_at_a_time(client, host):
    assert host.designs._busy.acquire(blocking=False)
    try:
        r = client.post("/api/v1/design", json={"task": SEVERAL}, headers=AUTH)
        assert r.status_code == 409 and "running" in r.json()["detail"]
    finally:
        host.designs._busy.release()


def test_a_proposal_built_on_the_rig_is_discovered_and_runs(client, host, design):
    assert client.post("/api/v1/design/nope/build", json={"rank": 1}, headers=AUTH).status_code == 404
    assert client.post(f"/api/v1/design/{design['id']}/build", json={"rank": 9}, headers=AUTH).status_code == 404
    before = host.rig.sim.assembly
    best = design["proposals"][1]  # an elbow of it is mounted at 270°
    assert any(m["omega_deg"] for m in best["modules_list"])
    ok(client.post(f"/api/v1/design/{design['id']}/build", json={"rank": 2}, headers=AUTH))
    end = time.monotonic() + 15
    while True:
        robot = ok(client.get("/api/v1/robot", headers=AUTH))
        if robot["dof"] == best["dof"] and len(robot["modules"]) == best["modules"]:
            break
        assert time.monotonic() < end, robot["dof"]
        time.sleep(0.05)
    assert [m["module"] for m in robot["modules"]] == [m["module"] for m in best["modules_list"]]
    # the runtime's model has the proposal's mount rotations (no bus shows them), so its tip is the rig's
    assert [m["omega_deg"] for m in robot["modules"]] == pytest.approx([m["omega_deg"] for m in best["modules_list"]])
    assert host.rig.sim.assembly.serial_of(0) == before.serial_of(0)  # the same base unit
    assert not {host.rig.sim.assembly.serial_of(i) for i in range(1, best["modules"])} & {
        before.serial_of(i) for i in range(len(before.modules))}  # every other module a fresh unit
    ok(client.post("/api/v1/mode", json={"mode": "running"}, headers=AUTH))
    state = ok(client.get("/api/v1/state", headers=AUTH))
    assert state["mode"] == "running" and len(state["q"]) == best["dof"]
