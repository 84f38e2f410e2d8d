"""The module store in one SQLite file (the default): every call opens its own connection,
so readers in other processes and threads see a consistent file while the runtime writes
(write-ahead log). A file that is not a store, read-only, or locked too long is a
StoreError that names it."""

from __future__ import annotations

import sqlite3
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from ..errors import StoreError
from .schema import SCHEMA_VERSION, SQLITE_STEPS, statements


class SqliteDatabase:
    """The file at `path`; `timeout`: how long a call waits for another writer."""

    def __init__(self, path: Path, timeout: float) -> None:
        self.path, self.timeout = path, timeout
        self.location = str(path)
        self._ready = False

    def exists(self) -> bool:
        """Whether there is a store to read (a file)."""
        return self.path.exists()

    @contextmanager
    def transaction(self, write: bool) -> Iterator:
        """One transaction: yields `run(sql, params)` (`?` placeholders), which returns a cursor."""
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
            yield con.execute
            con.execute("COMMIT")
        except sqlite3.DatabaseError as e:
            if con.in_transaction:
                con.rollback()
            raise StoreError(_explain(self.path, e)) from None
        finally:
            con.close()

    def _prepare(self, con: sqlite3.Connection) -> None:
        """Check the file is a store this plugwork can use; bring its tables up to date, in
        one transaction, so that no other connection ever sees half a schema."""
        version = con.execute("PRAGMA user_version").fetchone()[0]
        if version > SCHEMA_VERSION:
            raise sqlite3.DatabaseError(f"written by a newer plugwork (schema {version}, this one knows {SCHEMA_VERSION})")
        if version < SCHEMA_VERSION:
            con.execute("BEGIN IMMEDIATE")  # waits for another connection making it right now
            version = con.execute("PRAGMA user_version").fetchone()[0]
            if version == 0 and con.execute("SELECT count(*) FROM sqlite_master WHERE type='table'").fetchone()[0]:
                con.execute("ROLLBACK")
                raise sqlite3.DatabaseError("the file is an SQLite database, but not a plugwork module store")
            for step in SQLITE_STEPS[version:]:
                for statement in statements(step):
                    con.execute(statement)
            con.execute(f"PRAGMA user_version={SCHEMA_VERSION}")
            con.execute("COMMIT")
            if version == 0:
                _write_ahead(con)
        self._ready = True

    def close(self) -> None:
        """Nothing held between calls."""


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
