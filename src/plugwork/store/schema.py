"""The module store's tables, as each database writes them, version by version.

Version k of the schema is made by running steps[0..k-1] in order; a store at an older
version is brought up to date on first use, in one transaction, and a store written by a
newer plugwork is refused."""

from __future__ import annotations

SCHEMA_VERSION = 1

#: SQLite: the version is the file's user_version
SQLITE_STEPS = ("""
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
""",)

#: PostgreSQL: the version is meta's 'schema_version' (serials and product codes are 32-bit
#: unsigned: BIGINT; times are seconds since the epoch: DOUBLE PRECISION)
POSTGRES_STEPS = ("""
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS units (
    serial BIGINT PRIMARY KEY, product_code BIGINT NOT NULL, module TEXT NOT NULL,
    first_seen DOUBLE PRECISION NOT NULL, last_seen DOUBLE PRECISION NOT NULL,
    operation_s DOUBLE PRECISION NOT NULL DEFAULT 0, peak_torque_ratio DOUBLE PRECISION NOT NULL DEFAULT 0);
CREATE TABLE IF NOT EXISTS robots (
    serial BIGINT NOT NULL, robot TEXT NOT NULL, first_seen DOUBLE PRECISION NOT NULL, PRIMARY KEY (serial, robot));
CREATE TABLE IF NOT EXISTS faults (serial BIGINT NOT NULL, time DOUBLE PRECISION NOT NULL, what TEXT NOT NULL);
CREATE INDEX IF NOT EXISTS faults_serial ON faults (serial);
CREATE TABLE IF NOT EXISTS identifications (
    id BIGINT GENERATED ALWAYS AS IDENTITY PRIMARY KEY, serial BIGINT NOT NULL, time DOUBLE PRECISION NOT NULL,
    robot TEXT NOT NULL, kind TEXT NOT NULL, parameters TEXT NOT NULL, fit TEXT NOT NULL);
CREATE INDEX IF NOT EXISTS identifications_serial ON identifications (serial);
""",)


def statements(step: str) -> list[str]:
    """One step's statements, one by one."""
    return [s.strip() for s in step.split(";") if s.strip()]
