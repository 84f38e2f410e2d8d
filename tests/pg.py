"""Throw-away PostgreSQL clusters for the module store's tests: Debian's `postgresql` server
binaries (initdb, pg_ctl), a cluster in a temporary folder on a free port, trust
authentication on 127.0.0.1 only. Run as the `postgres` user when the tests run as root
(initdb refuses root)."""

from __future__ import annotations

import glob
import os
import shutil
import socket
import subprocess
import tempfile
import uuid
from pathlib import Path


def bindir() -> Path | None:
    """Where initdb and pg_ctl are (None: no server here)."""
    for candidate in (*sorted(glob.glob("/usr/lib/postgresql/*/bin"), reverse=True),
                      os.path.dirname(shutil.which("pg_ctl") or "")):
        if candidate and (Path(candidate) / "initdb").is_file() and (Path(candidate) / "pg_ctl").is_file():
            return Path(candidate)
    return None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Cluster:
    """One server: `url(db)` for a database of its own, `stop()` and `start()` mid-test."""

    def __init__(self, base: Path) -> None:
        self.bin = bindir()
        self.base, self.data, self.sock = base, base / "data", base / "sock"
        self.port = _free_port()
        self._as = ["runuser", "-u", "postgres", "--"] if os.geteuid() == 0 else []
        self.sock.mkdir(parents=True)
        if self._as:
            shutil.chown(base, "postgres")
            shutil.chown(self.sock, "postgres")
        self._run("initdb", "-D", str(self.data), "-U", "plugwork", "--auth=trust", "-E", "UTF8", "--no-sync")
        self.start()

    @classmethod
    def new(cls) -> "Cluster":
        """A cluster in a new folder of the system's temporary one (pytest's own is closed to
        the postgres user)."""
        return cls(Path(tempfile.mkdtemp(prefix="plugwork-pg-")))

    def _run(self, tool: str, *args: str) -> None:
        out = subprocess.run([*self._as, str(self.bin / tool), *args], capture_output=True, text=True, timeout=60)
        if out.returncode:
            raise RuntimeError(f"{tool} failed: {out.stdout}{out.stderr}")

    def start(self) -> None:
        """Start (again) on the same port."""
        self._run("pg_ctl", "-D", str(self.data), "-l", str(self.base / "server.log"), "-w", "-t", "30", "-o",
                  f"-p {self.port} -k {self.sock} -c listen_addresses=127.0.0.1 -c fsync=off", "start")

    def stop(self) -> None:
        """Stop now (connections cut)."""
        self._run("pg_ctl", "-D", str(self.data), "-m", "immediate", "-w", "stop")

    def url(self, database: str = "postgres") -> str:
        """A URL to a database of this server."""
        return f"postgresql://plugwork@127.0.0.1:{self.port}/{database}"

    def new_database(self) -> str:
        """A fresh database, and its URL."""
        import psycopg

        name = f"t_{uuid.uuid4().hex[:12]}"
        with psycopg.connect(self.url(), autocommit=True) as con:
            con.execute(f"CREATE DATABASE {name}")
        return self.url(name)

    def close(self) -> None:
        """Stop and remove the cluster."""
        try:
            self.stop()
        except RuntimeError:
            pass
        shutil.rmtree(self.base, ignore_errors=True)
