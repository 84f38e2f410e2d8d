"""The module store on a PostgreSQL server (`--store postgresql://…`), which a lab's cells
share: a unit identified on one robot brings its parameters to the next. The same tables
and behaviour as the SQLite file; connections from a pool (psycopg 3); the schema made or
brought up to date on first use under an advisory lock, so that two runtimes starting at
once never make it twice. A server that cannot be reached is a StoreError naming it
(password hidden), within `timeout`."""

from __future__ import annotations

import logging
from contextlib import contextmanager
from typing import Iterator
from urllib.parse import urlsplit, urlunsplit

from ..errors import StoreError
from .schema import POSTGRES_STEPS, SCHEMA_VERSION, statements

SCHEMES = ("postgresql://", "postgres://")
_LOCK = 0x706C7567  # the advisory lock that serialises making the schema ("plug")


def is_postgres(location: str) -> bool:
    """Whether a --store value names a PostgreSQL server."""
    return location.startswith(SCHEMES)


def shown(url: str) -> str:
    """The URL as errors name it: without its password."""
    parts = urlsplit(url)
    if parts.password is None:
        return url
    netloc = parts.netloc.replace(f":{parts.password}@", ":***@")
    return urlunsplit(parts._replace(netloc=netloc))


class PostgresDatabase:
    """The server at `url`; `timeout`: how long a call waits for a connection (or a lock)."""

    def __init__(self, url: str, timeout: float) -> None:
        self.url, self.timeout = url, timeout
        self.location = shown(url)
        self._pool = None
        self._ready = False

    def exists(self) -> bool:
        """A server always has a store (made on first use)."""
        return True

    def _connections(self):
        if self._pool is None:
            from psycopg_pool import ConnectionPool

            _quiet_pool()
            # no connection held while idle: a server that restarts is met afresh at the next call
            self._pool = ConnectionPool(self.url, min_size=0, max_size=4, open=True, timeout=self.timeout,
                                        kwargs={"connect_timeout": max(1, int(round(self.timeout)))},
                                        reconnect_timeout=0, name="plugwork-store")
        return self._pool

    @contextmanager
    def transaction(self, write: bool) -> Iterator:
        """One transaction: yields `run(sql, params)` (`?` placeholders), which returns a cursor."""
        import psycopg
        from psycopg_pool import PoolTimeout

        try:
            with self._connections().connection() as con:
                with con.transaction():
                    if not self._ready:
                        self._prepare(con)
                    yield lambda sql, params=(): con.execute(sql.replace("?", "%s"), params)
        except PoolTimeout as e:
            raise StoreError(f"{self.location}: cannot reach the module store within {self.timeout:g} s ({e})") from None
        except psycopg.OperationalError as e:
            raise StoreError(f"{self.location}: cannot reach the module store ({str(e).strip()})") from None
        except psycopg.Error as e:
            raise StoreError(f"{self.location}: module store error: {str(e).strip()}") from None

    def _prepare(self, con) -> None:
        """Make or bring up to date the tables, once, whoever else starts now."""
        con.execute("SELECT pg_advisory_xact_lock(%s)", (_LOCK,))
        con.execute("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
        row = con.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
        version = int(row[0]) if row else 0
        if version > SCHEMA_VERSION:
            raise StoreError(f"{self.location}: written by a newer plugwork (schema {version}, this one knows "
                             f"{SCHEMA_VERSION})")
        for step in POSTGRES_STEPS[version:]:
            for statement in statements(step):
                con.execute(statement)
        if version < SCHEMA_VERSION:
            con.execute("INSERT INTO meta VALUES ('schema_version', %s) ON CONFLICT (key) DO UPDATE SET value = "
                        "excluded.value", (str(SCHEMA_VERSION),))
        self._ready = True

    def close(self) -> None:
        """Close the pool's connections."""
        if self._pool is not None:
            self._pool.close()
            self._pool = None


class _Reconnecting(logging.Filter):
    """The pool's own word on each failed connection, dropped: plugwork says once that the
    store is away, and once that it is back."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not (record.levelno <= logging.WARNING and record.name == "psycopg.pool")


def _quiet_pool() -> None:
    pool_log = logging.getLogger("psycopg.pool")
    if not any(isinstance(f, _Reconnecting) for f in pool_log.filters):
        pool_log.addFilter(_Reconnecting())
