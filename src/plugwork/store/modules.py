"""The module store: one SQLite file that keeps, per unit serial, what was identified on the
unit and its history (first and last seen, the robots it was part of, time in operation,
peak torque against its limit, faults, identifications).

Every call opens its own connection, so readers in other processes and threads see a
consistent file while the runtime writes (write-ahead log). Any failure of the file, a
file that is not a store, read-only, locked too long, becomes a StoreError naming it; the
runtime catches those and runs on with the catalog's values.
"""

from __future__ import annotations

import json
import os
import sqlite3
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Iterator

from ..bus.snapshot import is_anonymous
from ..catalog.units import UnitParameters
from ..errors import StoreError

ENV_STORE = "PLUGWORK_STORE"
SCHEMA_VERSION = 1
_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS units (
    serial INTEGER PRIMARY KEY, product_code INTEGER NOT NULL, module TEXT NOT NULL,
    first_seen REAL NOT NULL, last_seen REAL NOT NULL,
    operation_s REAL NOT NULL DEFAULT 0, peak_torque_ratio REAL NOT NULL DEFAULT 0);
CREATE TABLE IF NOT EXISTS robots (
    serial INTEGER NOT NULL, robot TEXT NOT NULL, first_seen REAL NOT NULL, PRIMARY KEY (serial, robot));
CREATE TABLE IF NOT EXISTS faults (serial INTEGER NOT NULL, time REAL NOT NULL, what TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS identifications (
    id INTEGER PRIMARY KEY AUTOINCREMENT, serial INTEGER NOT NULL, time REAL NOT NULL, robot TEXT NOT NULL,
    kind TEXT NOT NULL, parameters TEXT NOT NULL, fit TEXT NOT NULL);
"""


def default_store() -> Path:
    """$PLUGWORK_STORE, else the user's data folder."""
    if os.environ.get(ENV_STORE):
        return Path(os.environ[ENV_STORE])
    base = Path(os.environ.get("XDG_DATA_HOME") or Path.home() / ".local" / "share")
    return base / "plugwork" / "modules.sqlite"


@dataclass(frozen=True)
class Seen:
    """One unit as a robot had it."""

    serial: int
    product_code: int
    module: str  # the catalog name of its type


@dataclass
class UnitHistory:
    """One unit's record: when seen, robots, operating time, peak torque, faults, identifications."""

    serial: int
    product_code: int
    module: str
    first_seen: float
    last_seen: float
    operation_s: float
    peak_torque_ratio: float
    robots: list[str] = field(default_factory=list)
    faults: list[tuple[float, str]] = field(default_factory=list)
    identifications: list[dict] = field(default_factory=list)

    def to_json(self) -> dict:
        """The record as plain data (`plugwork modules --json`)."""
        return {
            "serial": self.serial, "product_code": self.product_code, "module": self.module,
            "first_seen": _iso(self.first_seen), "last_seen": _iso(self.last_seen),
            "operation_s": self.operation_s, "peak_torque_ratio": self.peak_torque_ratio,
            "robots": self.robots,
            "faults": [{"time": _iso(t), "what": w} for t, w in self.faults],
            "identifications": self.identifications,
        }


def _iso(t: float) -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(t))


class ModuleStore:
    """The module store (SQLite): identified parameters and history by unit serial."""

    def __init__(self, path: Path | str, *, timeout: float = 2.0) -> None:
        """`timeout`: how long a call waits for another writer before it gives up."""
        self.path = Path(path)
        self.timeout = timeout
        self._ready = False

    @contextmanager
    def _db(self, write: bool = False) -> Iterator[sqlite3.Connection]:
        if not write and not self.path.exists():
            raise StoreError(f"{self.path}: no module store here (nothing was identified or recorded yet)")
        try:
            if write:
                self.path.parent.mkdir(parents=True, exist_ok=True)
            # a file marked read-only is opened read-only, whoever runs (root included)
            ro = self.path.exists() and not self.path.stat().st_mode & 0o222
            target = f"file:{self.path}?mode=ro" if ro else str(self.path)
            con = sqlite3.connect(target, timeout=self.timeout, isolation_level=None, uri=ro)
        except (sqlite3.Error, OSError) as e:
            raise StoreError(f"{self.path}: cannot open the module store: {e}") from None
        try:
            if not self._ready:
                self._prepare(con)
            con.execute("BEGIN IMMEDIATE" if write else "BEGIN")
            yield con
            con.execute("COMMIT")
        except sqlite3.DatabaseError as e:
            if con.in_transaction:
                con.rollback()
            raise StoreError(_explain(self.path, e)) from None
        finally:
            con.close()

    def _prepare(self, con: sqlite3.Connection) -> None:
        """Check the file is a store this plugwork can use; create the tables in a new file, in
        one transaction, so that no other connection ever sees half a schema."""
        version = con.execute("PRAGMA user_version").fetchone()[0]
        if version == 0:
            con.execute("BEGIN IMMEDIATE")  # waits for another connection making it right now
            if con.execute("PRAGMA user_version").fetchone()[0] == 0:
                if con.execute("SELECT count(*) FROM sqlite_master WHERE type='table'").fetchone()[0]:
                    raise sqlite3.DatabaseError("the file is an SQLite database, but not a plugwork module store")
                for statement in _SCHEMA.split(";"):
                    if statement.strip():
                        con.execute(statement)
                con.execute(f"PRAGMA user_version={SCHEMA_VERSION}")
                con.execute("COMMIT")
                _write_ahead(con)
            else:
                con.execute("COMMIT")
        elif version > SCHEMA_VERSION:
            raise sqlite3.DatabaseError(f"written by a newer plugwork (schema {version}, this one knows {SCHEMA_VERSION})")
        self._ready = True

    def check_writable(self) -> None:
        """Raise StoreError now if results could not be kept (before a robot moves for them)."""
        with self._db(write=True) as con:
            con.execute("INSERT OR REPLACE INTO meta VALUES ('checked', ?)", (str(time.time()),))

    # what the runtime writes -------------------------------------------------------------------
    def saw(self, robot: str, units: Iterable[Seen], when: float | None = None) -> None:
        """These units are part of `robot` (a model version) now."""
        now = time.time() if when is None else when
        with self._db(write=True) as con:
            for u in _kept(units, lambda u: u.serial):
                con.execute("INSERT INTO units (serial, product_code, module, first_seen, last_seen) VALUES (?,?,?,?,?) "
                            "ON CONFLICT(serial) DO UPDATE SET product_code=excluded.product_code, "
                            "module=excluded.module, last_seen=excluded.last_seen",
                            (u.serial, u.product_code, u.module, now, now))
                con.execute("INSERT OR IGNORE INTO robots VALUES (?,?,?)", (u.serial, robot, now))

    def operated(self, seconds: float, peaks: dict[int, float], when: float | None = None) -> None:
        """`seconds` more in operation for every unit in `peaks` (serial -> |τ|/limit peak)."""
        now = time.time() if when is None else when
        with self._db(write=True) as con:
            for serial, peak in _kept(peaks.items(), lambda item: item[0]):
                con.execute("UPDATE units SET operation_s = operation_s + ?, last_seen = ?, "
                            "peak_torque_ratio = MAX(peak_torque_ratio, ?) WHERE serial = ?",
                            (seconds, now, float(peak), serial))

    def fault(self, serials: Iterable[int], what: str, when: float | None = None) -> None:
        """Record a fault seen on a unit."""
        now = time.time() if when is None else when
        with self._db(write=True) as con:
            con.executemany("INSERT INTO faults VALUES (?,?,?)", [(s, now, what) for s in _kept(serials, int)])

    def identified(self, robot: str, kind: str, units: Iterable[UnitParameters], fit: dict) -> None:
        """Keep an identification's results; from now on models use them for these serials."""
        now = time.time()
        with self._db(write=True) as con:
            for u in _kept(units, lambda u: u.serial):
                con.execute("INSERT INTO identifications (serial, time, robot, kind, parameters, fit) VALUES (?,?,?,?,?,?)",
                            (u.serial, now, robot, kind, u.model_dump_json(), json.dumps(fit)))

    def forget(self, serial: int) -> int:
        """Drop a unit's identifications (its models go back to the catalog); returns how many."""
        with self._db(write=True) as con:
            return con.execute("DELETE FROM identifications WHERE serial = ?", (serial,)).rowcount

    # what models and people read ---------------------------------------------------------------
    def parameters(self) -> dict[int, UnitParameters]:
        """Each unit's newest identified bodies, friction and payload, merged."""
        if not self.path.exists():
            return {}
        with self._db() as con:
            rows = con.execute("SELECT serial, parameters FROM identifications ORDER BY id").fetchall()
        merged: dict[int, dict] = {}
        for serial, text in rows:
            try:
                p = UnitParameters.model_validate_json(text)
            except ValueError as e:
                raise StoreError(f"{self.path}: identification of serial {serial} does not validate: {e}") from None
            cur = merged.setdefault(serial, {"serial": serial, "product_code": p.product_code})
            if cur["product_code"] != p.product_code:  # identified anew on another module type: start over
                cur.clear()
                cur.update(serial=serial, product_code=p.product_code)
            for key in ("bodies", "friction", "payload"):
                value = getattr(p, key)
                if value:
                    cur[key] = value
        return {s: UnitParameters(**d) for s, d in merged.items()}

    def units(self) -> list[UnitHistory]:
        """Every unit seen, by serial, with its whole history (one consistent reading)."""
        with self._db() as con:
            rows = con.execute("SELECT serial, product_code, module, first_seen, last_seen, operation_s, "
                               "peak_torque_ratio FROM units ORDER BY serial").fetchall()
            return [self._history(con, UnitHistory(*r)) for r in rows]

    def unit(self, serial: int) -> UnitHistory:
        """One unit's record (None if the store never saw it)."""
        with self._db() as con:
            row = con.execute("SELECT serial, product_code, module, first_seen, last_seen, operation_s, "
                              "peak_torque_ratio FROM units WHERE serial = ?", (serial,)).fetchone()
            if row is None:
                raise StoreError(f"{self.path}: no unit with serial {serial} has been seen")
            return self._history(con, UnitHistory(*row))

    @staticmethod
    def _history(con: sqlite3.Connection, h: UnitHistory) -> UnitHistory:
        s = h.serial
        h.robots = [r[0] for r in con.execute("SELECT robot FROM robots WHERE serial = ? ORDER BY first_seen", (s,))]
        h.faults = con.execute("SELECT time, what FROM faults WHERE serial = ? ORDER BY time", (s,)).fetchall()
        h.identifications = [{"time": _iso(t), "robot": r, "kind": k, "fit": json.loads(f)} for t, r, k, f in
                             con.execute("SELECT time, robot, kind, fit FROM identifications WHERE serial = ? "
                                         "ORDER BY id", (s,))]
        return h


def _write_ahead(con: sqlite3.Connection) -> None:
    """Readers beside a writer (persistent in the file). It needs the file to itself a moment:
    when another connection is in it, the file stays in rollback mode, which works, serialised."""
    for _ in range(20):
        try:
            con.execute("PRAGMA journal_mode=WAL")
            return
        except sqlite3.OperationalError:
            time.sleep(0.01)


def _explain(path: Path, e: sqlite3.DatabaseError) -> str:
    text = str(e)
    if "readonly" in text:
        return f"{path}: the module store is read-only ({text}); history and identifications cannot be recorded"
    if "locked" in text or "busy" in text:
        return f"{path}: the module store is locked by another program ({text})"
    if "not a database" in text or "malformed" in text or "plugwork module store" in text or "newer plugwork" in text:
        return f"{path}: not a usable plugwork module store ({text}); move it away to start a new one"
    return f"{path}: module store error: {text}"


def _kept(items, serial_of) -> list:
    """The items of units with an identity: one without (no serial on the bus) is not kept."""
    return [x for x in items if not is_anonymous(serial_of(x))]
