"""The module store on a PostgreSQL server that a lab's runtimes share: runtimes in two
processes writing at once, a unit that moves between robots with its parameters, a server
that goes away mid-run and comes back, and errors that name the server."""

from __future__ import annotations

import json
import logging
import subprocess
import sys
from pathlib import Path

import pytest

import pg
from plugwork.app.cli import main
from plugwork.control import PAPER_STACK
from plugwork.errors import StoreError
from plugwork.examples import load_example
from plugwork.runtime import ControllerPlugin, HistoryPlugin, Plugin, Runtime
from plugwork.sim.rig import VirtualRig
from plugwork.store import ModuleStore

WORKER = Path(__file__).parent / "store_worker.py"
SHARED = 4000  # the unit that moves from robot A to robot B


def _worker(url, name, base, *extra):
    return subprocess.Popen([sys.executable, str(WORKER), "--store", url, "--name", name, "--base", str(base),
                             "--wrist", str(SHARED if name == "A" or "--identify" in extra else base + 6), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _done(proc) -> dict:
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    return json.loads(out.strip().splitlines()[-1])


def test_two_runtimes_write_at_once_and_a_unit_brings_its_parameters(postgres):
    url = postgres.new_database()
    a, b = _worker(url, "A", 2001, "--identify"), _worker(url, "B", 3001)  # at the same time, each its own robot
    ran_a, ran_b = _done(a), _done(b)
    assert ran_a["identified"] == [SHARED] and ran_b["identified"] == [] and not ran_a["holding"]
    store = ModuleStore(url)
    units = {u.serial: u for u in store.units()}
    robot_a = [2001 + k for k in range(8) if k != 6] + [SHARED]
    robot_b = [3001 + k for k in range(8)]
    assert sorted(units) == sorted(robot_a + robot_b)
    for serial in robot_a:  # nothing lost, nothing mixed: 3 s of operation each, one robot each
        assert units[serial].robots == ["A v001"] and units[serial].operation_s == pytest.approx(3.0, abs=0.01)
    for serial in robot_b:
        assert units[serial].robots == ["B v001"] and units[serial].operation_s == pytest.approx(3.0, abs=0.01)

    # the identified wrist unit is taken off robot A and bolted onto robot B, run by another runtime
    moved = _done(_worker(url, "B", 3001, "--wrist", str(SHARED)))
    assert moved["identified"] == [SHARED]  # its parameters came with it
    assert moved["wrist_mass"] == pytest.approx(ran_a["wrist_mass"], rel=1e-9)
    assert ModuleStore(url).unit(SHARED).robots == ["A v001", "B v001"]


class _Ran(Plugin):
    """Counts the cycles the plugins ran (the robot in operation, not held)."""

    cycles = 0

    def run(self, rt, t):
        self.cycles += 1


def test_a_store_that_goes_away_mid_run_never_stops_the_robot(catalog, caplog):
    cluster = pg.Cluster.new()  # a server of its own: this test stops it
    try:
        url = cluster.new_database()
        store = ModuleStore(url, timeout=0.5)
        rig = VirtualRig(load_example("arm4_pen"), catalog)
        history = HistoryPlugin(store)
        history.FLUSH_S = 0.1
        ran = _Ran()
        rt = Runtime(rig, catalog, [ControllerPlugin(PAPER_STACK), history, ran], store=store).start()
        with caplog.at_level(logging.WARNING):
            rt.run(0.5)
            history._pool.submit(lambda: None).result()  # what was flushed so far is written
            cluster.stop()
            rt.run(1.0)
            rig.plug("side", "joint_straight_m", "base", "branch_2")  # remodelled meanwhile, from the catalog
            rt.run(1.0)
            assert rt.robot.dof == 5 and not rt.holding and rt.stats.cycles == 2500
            history._pool.submit(lambda: None).result()
            assert history.waiting > 0  # kept here
            cluster.start()
            rt.run(0.5)
            rt.stop()
        said = [r.getMessage() for r in caplog.records]
        assert sum("history kept here until the store is back" in m for m in said) == 1, said
        assert sum("the module store is back" in m for m in said) == 1, said
        assert sum("using the catalog's parameters" in m for m in said) == 1, said
        assert history.waiting == 0
        wrist = ModuleStore(url).unit(1007)
        assert ran.cycles > 2800  # held only while the plugged joint was modelled
        assert wrist.operation_s == pytest.approx(ran.cycles * rt.period, abs=1e-6)  # every flush landed, none twice
        assert wrist.robots == ["plugwork v001", "plugwork v002"]
    finally:
        cluster.close()


def test_a_server_that_cannot_be_reached_is_named_without_its_password(tmp_path, monkeypatch, capsys):
    url = "postgresql://plugwork:s3cret@127.0.0.1:1/modules"
    with pytest.raises(StoreError) as e:
        ModuleStore(url, timeout=0.5).units()
    said = str(e.value)
    assert said.startswith("postgresql://plugwork:***@127.0.0.1:1/modules: cannot reach the module store")
    assert "s3cret" not in said
    monkeypatch.chdir(tmp_path)
    assert main(["modules", "--store", url]) == 2
    assert "cannot reach the module store" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []  # no folder named postgresql: made here (as before)


def test_the_modules_command_reads_a_shared_store(postgres, capsys):
    url = postgres.new_database()
    _done(_worker(url, "A", 2001, "--identify", "--seconds", "0.5"))
    assert main(["modules", "--store", url, "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert listed["store"] == url and len(listed["units"]) == 8
    assert main(["modules", str(SHARED), "--store", url]) == 0
    assert "A v001" in capsys.readouterr().out
