from __future__ import annotations

from pathlib import Path

import pytest

from plugwork.bus.backends import read_assembly
from plugwork.catalog import load_catalog
from plugwork.examples import example_names, load_example
from plugwork.model import build_robot

DATA = Path(__file__).parent / "data"
EXAMPLES = example_names()


def pytest_sessionstart(session):
    """Compile the numba kernels once, before the workers and the servers they start: in a
    fresh clone there is no cache yet, and every process that met a kernel first compiled it
    again (about 25 s of a core each for the controller's, 20 s for the design's and the
    plant's). The two sets compile side by side, in this process and in a child."""
    import subprocess
    import sys

    if hasattr(session.config, "workerinput"):  # a worker: the controller did it before it started
        return
    child = subprocess.Popen([sys.executable, "-c", "from plugwork.design.chain import warm_up; warm_up(); "
                              "from plugwork.sim.kernels import warm_up; warm_up()"])
    from plugwork.control.controller import warm_up

    warm_up()
    child.wait()


@pytest.fixture(scope="session", autouse=True)
def own_module_store_and_cache(tmp_path_factory):
    """No test reads or writes the user's module store or cache: fresh ones for the session."""
    import os

    saved = {k: os.environ.get(k) for k in ("PLUGWORK_STORE", "PLUGWORK_CACHE")}
    os.environ["PLUGWORK_STORE"] = str(tmp_path_factory.mktemp("store") / "modules.sqlite")
    os.environ["PLUGWORK_CACHE"] = str(tmp_path_factory.mktemp("cache"))
    yield
    for k, v in saved.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


@pytest.fixture(scope="session")
def catalog():
    return load_catalog()


@pytest.fixture(scope="session")
def extra_catalog():
    return load_catalog([DATA / "extra_catalog"])


@pytest.fixture(scope="session")
def robots(catalog):
    """Every shipped example, discovered through the virtual bus."""
    out = {}
    for name in EXAMPLES:
        reading = read_assembly(load_example(name), catalog)
        out[name] = build_robot(reading.snapshot, catalog, mounts=reading.mounts)
    return out


def snapshot_of(name: str, catalog):
    return read_assembly(load_example(name), catalog).snapshot


@pytest.fixture(scope="session")
def postgres():
    """A throw-away PostgreSQL server for the session (skipped, saying why, without one)."""
    import pg

    if pg.bindir() is None:
        pytest.skip("no PostgreSQL server binaries (initdb, pg_ctl): Debian's postgresql package provides them")
    cluster = pg.Cluster.new()
    yield cluster
    cluster.close()


@pytest.fixture(params=["sqlite", "postgresql"])
def store_at(request, tmp_path):
    """Where a module store test keeps its store: an SQLite file, or a database of its own on
    the session's PostgreSQL server (the same tests, both stores)."""
    if request.param == "sqlite":
        return tmp_path / "modules.sqlite"
    return request.getfixturevalue("postgres").new_database()
