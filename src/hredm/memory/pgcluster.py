"""A throw-away PostgreSQL server in a temporary folder, on a loopback port: for the tests and ``make fleet``.

Debian's ``postgresql`` package provides the binaries (``initdb``, ``pg_ctl``; on PATH or in
``/usr/lib/postgresql/<version>/bin``). The server refuses to run as root, so when this process is root it runs
as the ``postgres`` user the package creates (through ``runuser``). Nothing listens beyond 127.0.0.1, the
cluster trusts local connections only, and its folder is deleted when it stops.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import socket
import subprocess
import tempfile
from collections.abc import Iterator
from pathlib import Path

from hredm.errors import ConfigError, StorageError

USER = "hredm"


def binaries() -> Path | None:
    """The folder of PostgreSQL's server binaries, or ``None`` where the server is not installed."""
    found = shutil.which("initdb")
    if found:
        return Path(os.path.realpath(found)).parent
    versions = sorted(Path("/usr/lib/postgresql").glob("*/bin/initdb"), key=lambda p: int(p.parent.parent.name))
    return versions[-1].parent if versions else None


def unavailable_reason() -> str | None:
    """Why a temporary server cannot run here (``None``: it can)."""
    if binaries() is None:
        return "PostgreSQL's server binaries (Debian's postgresql package) are not installed"
    if os.geteuid() == 0:
        if shutil.which("runuser") is None:
            return "running as root without runuser, and PostgreSQL refuses to run as root"
        try:
            import pwd

            pwd.getpwnam("postgres")
        except KeyError:
            return "running as root and there is no postgres user to run the server as"
    return None


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


class TemporaryCluster:
    """A PostgreSQL cluster that lives as long as the ``with`` block (or until :meth:`stop`).

    Args:
        port: Loopback port (default: a free one).

    Raises:
        ConfigError: If the server cannot run here (see :func:`unavailable_reason`).
        StorageError: If it fails to start (the server's log is in the message).
    """

    def __init__(self, port: int | None = None) -> None:
        reason = unavailable_reason()
        if reason is not None:
            raise ConfigError(f"cannot start a temporary PostgreSQL server: {reason}")
        self.bin = binaries()
        self.port = port or free_port()
        self.folder = Path(tempfile.mkdtemp(prefix="hredm-pg-"))
        self.data = self.folder / "data"
        self._as_root = os.geteuid() == 0
        self._databases = 0
        if self._as_root:
            shutil.chown(self.folder, "postgres")
        try:
            self._run("initdb", "-D", str(self.data), "-A", "trust", "-U", USER, "-E", "UTF8", "--no-sync")
            options = f"-p {self.port} -k {self.folder} -c listen_addresses=127.0.0.1 -c fsync=off"
            self._run("pg_ctl", "-D", str(self.data), "-o", options, "-l", str(self.folder / "log"), "-w", "start")
        except BaseException:
            self._remove()
            raise

    def _run(self, tool: str, *args: str) -> None:
        assert self.bin is not None
        command = [str(self.bin / tool), *args]
        if self._as_root:
            command = ["runuser", "-u", "postgres", "--", *command]
        done = subprocess.run(command, capture_output=True, text=True, timeout=120, cwd=self.folder)
        if done.returncode != 0:
            log = self.folder / "log"
            tail = log.read_text(errors="replace")[-1500:] if log.is_file() else ""
            raise StorageError(f"{tool} failed ({done.returncode}): {done.stderr.strip()[-1500:]} {tail}".strip())

    def url(self, database: str = "postgres") -> str:
        return f"postgresql://{USER}@127.0.0.1:{self.port}/{database}"

    def new_database(self) -> str:
        """A new empty database on the cluster; its URL."""
        import psycopg

        self._databases += 1
        name = f"hredm_{self._databases}"
        with psycopg.connect(self.url(), autocommit=True) as conn:
            conn.execute(f'CREATE DATABASE "{name}"')
        return self.url(name)

    def stop(self) -> None:
        with contextlib.suppress(StorageError, subprocess.TimeoutExpired):
            self._run("pg_ctl", "-D", str(self.data), "-m", "immediate", "-w", "stop")
        self._remove()

    def _remove(self) -> None:
        shutil.rmtree(self.folder, ignore_errors=True)

    def __enter__(self) -> TemporaryCluster:
        return self

    def __exit__(self, *_: object) -> None:
        self.stop()


@contextlib.contextmanager
def temporary_cluster(port: int | None = None) -> Iterator[TemporaryCluster]:
    cluster = TemporaryCluster(port)
    try:
        yield cluster
    finally:
        cluster.stop()
