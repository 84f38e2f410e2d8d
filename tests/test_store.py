"""The module store: history and identified parameters by serial, readers beside a writing
runtime, and files that are broken, read-only or locked: clear errors, the robot runs on."""

from __future__ import annotations

import logging
import sqlite3
import threading

import numpy as np
import pytest

from plugwork.app.cli import main
from plugwork.catalog.schema import Inertia
from plugwork.catalog.units import BodyEstimate, FrictionEstimate, PayloadEstimate, UnitParameters
from plugwork.control import PAPER_STACK
from plugwork.errors import StoreError
from plugwork.examples import load_example
from plugwork.runtime import ControllerPlugin, HistoryPlugin, Runtime
from plugwork.sim.rig import VirtualRig
from plugwork.store import ModuleStore, Seen

WRIST = 1007  # arm4_pen's wrist: a joint_elbow_m


def _record(rig, serial=WRIST, mass_scale=1.1):
    """A made-up identification of one unit: its bodies 10 % heavier, some friction."""
    bodies = [b for b in rig.robot.bodies.bodies if b.serial == serial]
    code = next(m.description.identifier.product_code for m in rig.robot.modules.modules if m.serial == serial)
    est = tuple(BodyEstimate(part=b.part, mass=b.mass * mass_scale, com=tuple(b.com), std=(0.0,) * 10,
                             inertia=Inertia(ixx=b.inertia[0, 0], iyy=b.inertia[1, 1], izz=b.inertia[2, 2],
                                             ixy=b.inertia[0, 1], ixz=b.inertia[0, 2], iyz=b.inertia[1, 2]))
                for b in bodies)
    return UnitParameters(serial=serial, product_code=code, bodies=est,
                          friction=FrictionEstimate(viscous=0.7, coulomb=0.5, viscous_std=0.01, coulomb_std=0.01))


def _runtime(catalog, store, flush_s=None):
    rig = VirtualRig(load_example("arm4_pen"), catalog)
    history = HistoryPlugin(store)
    if flush_s is not None:
        history.FLUSH_S = flush_s
    rt = Runtime(rig, catalog, [ControllerPlugin(PAPER_STACK), history], store=store)
    return rig, rt.start()


def test_history_is_kept_per_serial(catalog, store_at):
    store = ModuleStore(store_at)
    rig, rt = _runtime(catalog, store, flush_s=0.2)
    rt.run(1.0)
    rt.stop()
    units = {u.serial: u for u in store.units()}
    assert sorted(units) == [1001 + k for k in range(8)]
    wrist = units[WRIST]
    assert wrist.module == "joint_elbow_m" and wrist.robots == ["plugwork v001"]
    assert wrist.operation_s == pytest.approx(1.0, abs=0.01)
    assert 0 < wrist.peak_torque_ratio < 1
    assert units[1001].peak_torque_ratio == 0  # the base has no joint
    assert wrist.first_seen <= wrist.last_seen


def test_faults_are_recorded_for_the_units_that_saw_them(catalog, extra_catalog, store_at):
    store = ModuleStore(store_at)
    rig = VirtualRig(load_example("arm4_pen"), extra_catalog)
    rt = Runtime(rig, catalog, [ControllerPlugin(PAPER_STACK), HistoryPlugin(store)], store=store).start()
    rig.plug("odd", "link_p3", "base", "branch_2")  # exists physically, not in plugwork's catalog: held
    rt.run(0.5)
    assert rt.holding
    rig.unplug("odd")
    rt.run(0.5)
    assert not rt.holding
    rt.stop()
    faults = store.unit(WRIST).faults
    assert len(faults) == 1 and "unknown module link id=3" in faults[0][1]
    assert store.unit(WRIST).robots == ["plugwork v001", "plugwork v002"]


def test_parameters_merge_the_newest_record_of_each_kind(catalog, store_at):
    rig = VirtualRig(load_example("arm4_pen"), catalog)
    store = ModuleStore(store_at)
    first = _record(rig, mass_scale=1.1)
    store.identified("v001", "full", [first], {"rms": 1})
    payload = UnitParameters(serial=1008, product_code=first.product_code, payload=PayloadEstimate(mass=0.5, com=(0, 0, 0), mass_std=0.01))
    store.identified("v001", "payload", [payload], {})
    second = _record(rig, mass_scale=1.2)
    store.identified("v002", "full", [second], {})
    got = store.parameters()
    assert got[WRIST].bodies == second.bodies and got[1008].payload.mass == 0.5
    assert store.forget(WRIST) == 2
    assert WRIST not in store.parameters()


def test_a_runtime_models_with_the_store_and_remodels_when_it_changes(catalog, store_at, caplog):
    store = ModuleStore(store_at)
    rig, rt = _runtime(catalog, store)
    assert rt.robot.identified == ()
    store.identified("v001", "full", [_record(rig)], {})
    rt.remodel("new identified parameters")
    rt.run(0.5)
    assert WRIST in rt.robot.identified and not rt.holding
    assert rt.reconfigurations[-1].change == "new identified parameters"
    assert "(identified parameters)" in rt.robot.summary()


def test_readers_see_a_consistent_store_while_the_runtime_writes(catalog, store_at):
    store = ModuleStore(store_at)
    store.check_writable()  # the file exists before the readers start
    rig, rt = _runtime(catalog, store, flush_s=0.01)  # a write every 10 cycles
    errors, seen = [], []
    done = threading.Event()

    def read():
        reader = ModuleStore(store_at, timeout=5.0)
        last = 0.0
        while not done.is_set():
            try:
                units = {u.serial: u for u in reader.units()}
                reader.parameters()
            except StoreError as e:
                errors.append(e)
                return
            if WRIST in units:
                op = units[WRIST].operation_s
                if op < last:
                    errors.append(f"operation time went back: {last} -> {op}")
                last = op
                seen.append(op)

    readers = [threading.Thread(target=read) for _ in range(2)]
    for t in readers:
        t.start()
    rt.run(1.5)
    rt.stop()
    done.set()
    for t in readers:
        t.join()
    assert not errors
    assert len(seen) > 10 and max(seen) > 0
    assert store.unit(WRIST).operation_s == pytest.approx(1.5, abs=0.02)


def test_a_corrupt_store_is_reported_and_the_robot_runs_on_the_catalog(catalog, tmp_path, caplog, capsys):
    bad = tmp_path / "modules.sqlite"
    bad.write_bytes(b"this is not a database" * 200)
    store = ModuleStore(bad)
    with pytest.raises(StoreError, match="not a usable plugwork module store"):
        store.parameters()
    with caplog.at_level(logging.WARNING):
        rig, rt = _runtime(catalog, store, flush_s=0.1)
        rt.run(0.5)
        rt.stop()
    assert not rt.holding and rt.robot.identified == ()
    text = caplog.text
    assert str(bad) in text and "catalog's parameters" in text and "history kept here until the store is back" in text
    assert text.count("history kept here") == 1  # said once, not every write
    assert main(["modules", "--store", str(bad)]) == 2
    assert str(bad) in capsys.readouterr().err
    other = tmp_path / "other.sqlite"
    sqlite3.connect(other).execute("CREATE TABLE t (x)").connection.commit()
    with pytest.raises(StoreError, match="not a plugwork module store"):
        ModuleStore(other).units()


def test_a_read_only_store_is_read_and_not_written(catalog, tmp_path, caplog, capsys):
    path = tmp_path / "modules.sqlite"
    rig = VirtualRig(load_example("arm4_pen"), catalog)
    ModuleStore(path).identified("v001", "full", [_record(rig)], {})
    path.chmod(0o444)
    store = ModuleStore(path)
    assert WRIST in store.parameters()
    with pytest.raises(StoreError, match="read-only"):
        store.saw("v9", [Seen(1, 1, "x")])
    with caplog.at_level(logging.WARNING):
        rig, rt = _runtime(catalog, store, flush_s=0.1)
        rt.run(0.4)
        rt.stop()
    assert WRIST in rt.robot.identified and not rt.holding  # its parameters are used all the same
    assert "read-only" in caplog.text
    code = main(["identify", "--example", "arm4_pen", "--store", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and "read-only" in err and "exciting" not in err  # refused before anything moves


def test_a_locked_store_times_out_with_a_clear_error_and_the_loop_never_waits(catalog, tmp_path, caplog):
    path = tmp_path / "modules.sqlite"
    ModuleStore(path).saw("v001", [Seen(1, 1, "x")])
    holder = sqlite3.connect(path, isolation_level=None)
    holder.execute("BEGIN EXCLUSIVE")
    try:
        store = ModuleStore(path, timeout=0.2)
        with pytest.raises(StoreError, match="locked"):
            store.saw("v002", [Seen(2, 1, "y")])
        with caplog.at_level(logging.WARNING):
            rig = VirtualRig(load_example("arm4_pen"), catalog)
            history = HistoryPlugin(store)
            history.FLUSH_S = 0.05
            rt = Runtime(rig, catalog, [ControllerPlugin(PAPER_STACK), history], store=store).start()
            rt.run(0.5)
            cycle = np.array(rt.stats.cycle_s)
            assert np.median(cycle) < 0.01  # the writes wait on their own thread, not in the loop
            assert not rt.holding
            rt.stop()  # waits for the queued writes, each giving up after 0.2 s
    finally:
        holder.execute("ROLLBACK")
        holder.close()
    assert "locked" in caplog.text and str(path) in caplog.text


def test_discover_uses_the_store_and_says_so(catalog, tmp_path, capsys):
    path = tmp_path / "modules.sqlite"
    rig = VirtualRig(load_example("arm4_pen"), catalog)
    ModuleStore(path).identified("v001", "full", [_record(rig)], {})
    assert main(["discover", "--example", "arm4_pen", "--out", str(tmp_path / "plain"),
                 "--store", str(tmp_path / "none.sqlite")]) == 0
    assert "(identified parameters)" not in capsys.readouterr().out
    assert main(["discover", "--example", "arm4_pen", "--out", str(tmp_path / "ident"), "--store", str(path)]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if f"serial {WRIST}" in x)
    assert line.endswith("(identified parameters)") and out.count("(identified parameters)") == 1
    plain = (tmp_path / "plain" / "current" / "robot.urdf").read_text()
    ident = (tmp_path / "ident" / "current" / "robot.urdf").read_text()
    assert plain != ident  # the wrist's bodies are heavier in the written model
    (tmp_path / "bad.sqlite").write_bytes(b"garbage" * 300)
    assert main(["discover", "--example", "arm4_pen", "--out", str(tmp_path / "bad"),
                 "--store", str(tmp_path / "bad.sqlite")]) == 0
    captured = capsys.readouterr()
    assert "using the catalog's parameters" in captured.err and "bad.sqlite" in captured.err
    assert (tmp_path / "bad" / "current" / "robot.urdf").read_text() == plain
