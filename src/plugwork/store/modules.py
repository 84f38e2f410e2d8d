"""The module store: per unit serial, what was identified on the unit and its history
(first and last seen, the robots it was part of, time in operation, peak torque against its
limit, faults, identifications). In one SQLite file by default (store.sqlite), or on a
PostgreSQL server a lab shares (store.postgres): the same tables, the same behaviour, the
same statements here.

Any failure of the store, a file that is not one, read-only, locked too long, a server that
cannot be reached, becomes a StoreError naming it; the runtime catches those and runs on
with the catalog's values (its history plugin keeps what it could not write until the
store comes back).
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable

from ..bus.snapshot import is_anonymous
from ..catalog.units import UnitParameters
from ..errors import StoreError
from .postgres import PostgresDatabase, is_postgres
from .sqlite import SqliteDatabase

ENV_STORE = "PLUGWORK_STORE"


def default_store() -> Path | str:
    """$PLUGWORK_STORE (a file, or a postgresql:// URL), else the user's data folder."""
    if os.environ.get(ENV_STORE):
        given = os.environ[ENV_STORE]
        return given if is_postgres(given) else Path(given)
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
    """The module store: identified parameters and history by unit serial, in an SQLite file
    (a path) or on a PostgreSQL server (a postgresql:// URL)."""

    def __init__(self, location: Path | str, *, timeout: float = 2.0) -> None:
        """`timeout`: how long a call waits (for another writer, or the server) before it gives up."""
        text = str(location)
        self._db = PostgresDatabase(text, timeout) if is_postgres(text) else SqliteDatabase(Path(location), timeout)
        self.location = self._db.location  # how messages name it (a URL without its password)

    def close(self) -> None:
        """Let go of the server's connections (a file holds none between calls)."""
        self._db.close()

    def check_writable(self) -> None:
        """Raise StoreError now if results could not be kept (before a robot moves for them)."""
        with self._db.transaction(write=True) as run:
            run("INSERT INTO meta VALUES ('checked', ?) ON CONFLICT (key) DO UPDATE SET value = excluded.value",
                (str(time.time()),))

    # what the runtime writes -------------------------------------------------------------------
    def saw(self, robot: str, units: Iterable[Seen], when: float | None = None) -> None:
        """These units are part of `robot` (a model version) now."""
        now = time.time() if when is None else when
        with self._db.transaction(write=True) as run:
            for u in _kept(units, lambda u: u.serial):
                run("INSERT INTO units (serial, product_code, module, first_seen, last_seen) VALUES (?,?,?,?,?) "
                    "ON CONFLICT (serial) DO UPDATE SET product_code = excluded.product_code, "
                    "module = excluded.module, last_seen = excluded.last_seen",
                    (u.serial, u.product_code, u.module, now, now))
                run("INSERT INTO robots VALUES (?,?,?) ON CONFLICT DO NOTHING", (u.serial, robot, now))

    def operated(self, seconds: float, peaks: dict[int, float], when: float | None = None) -> None:
        """`seconds` more in operation for every unit in `peaks` (serial -> |τ|/limit peak)."""
        now = time.time() if when is None else when
        with self._db.transaction(write=True) as run:
            for serial, peak in _kept(peaks.items(), lambda item: item[0]):
                run("UPDATE units SET operation_s = operation_s + ?, last_seen = ?, peak_torque_ratio = "
                    "CASE WHEN peak_torque_ratio < ? THEN ? ELSE peak_torque_ratio END WHERE serial = ?",
                    (seconds, now, float(peak), float(peak), serial))

    def fault(self, serials: Iterable[int], what: str, when: float | None = None) -> None:
        """Record a fault seen on a unit."""
        now = time.time() if when is None else when
        with self._db.transaction(write=True) as run:
            for serial in _kept(serials, int):
                run("INSERT INTO faults VALUES (?,?,?)", (serial, now, what))

    def identified(self, robot: str, kind: str, units: Iterable[UnitParameters], fit: dict,
                   when: float | None = None) -> None:
        """Keep an identification's results; from now on models use them for these serials."""
        now = time.time() if when is None else when
        with self._db.transaction(write=True) as run:
            for u in _kept(units, lambda u: u.serial):
                run("INSERT INTO identifications (serial, time, robot, kind, parameters, fit) VALUES (?,?,?,?,?,?)",
                    (u.serial, now, robot, kind, u.model_dump_json(), json.dumps(fit)))

    def forget(self, serial: int) -> int:
        """Drop a unit's identifications (its models go back to the catalog); returns how many."""
        with self._db.transaction(write=True) as run:
            return run("DELETE FROM identifications WHERE serial = ?", (serial,)).rowcount

    # what models and people read ---------------------------------------------------------------
    def parameters(self) -> dict[int, UnitParameters]:
        """Each unit's newest identified bodies, friction and payload, merged."""
        if not self._db.exists():
            return {}
        with self._db.transaction(write=False) as run:
            rows = run("SELECT serial, parameters FROM identifications ORDER BY id").fetchall()
        merged: dict[int, dict] = {}
        for serial, text in rows:
            try:
                p = UnitParameters.model_validate_json(text)
            except ValueError as e:
                raise StoreError(f"{self.location}: identification of serial {serial} does not validate: {e}") from None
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
        with self._db.transaction(write=False) as run:
            rows = run("SELECT serial, product_code, module, first_seen, last_seen, operation_s, "
                       "peak_torque_ratio FROM units ORDER BY serial").fetchall()
            return [_history(run, UnitHistory(*r)) for r in rows]

    def unit(self, serial: int) -> UnitHistory:
        """One unit's record (None if the store never saw it)."""
        with self._db.transaction(write=False) as run:
            row = run("SELECT serial, product_code, module, first_seen, last_seen, operation_s, "
                      "peak_torque_ratio FROM units WHERE serial = ?", (serial,)).fetchone()
            if row is None:
                raise StoreError(f"{self.location}: no unit with serial {serial} has been seen")
            return _history(run, UnitHistory(*row))


def _history(run, h: UnitHistory) -> UnitHistory:
    s = h.serial
    h.robots = [r[0] for r in run("SELECT robot FROM robots WHERE serial = ? ORDER BY first_seen, robot", (s,)).fetchall()]
    h.faults = [tuple(r) for r in run("SELECT time, what FROM faults WHERE serial = ? ORDER BY time", (s,)).fetchall()]
    h.identifications = [{"time": _iso(t), "robot": r, "kind": k, "fit": json.loads(f)} for t, r, k, f in
                         run("SELECT time, robot, kind, fit FROM identifications WHERE serial = ? ORDER BY id",
                             (s,)).fetchall()]
    return h


def _kept(items, serial_of) -> list:
    """The items of units with an identity: one without (no serial on the bus) is not kept."""
    return [x for x in items if not is_anonymous(serial_of(x))]
