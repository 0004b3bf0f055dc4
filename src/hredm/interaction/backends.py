"""Where the memory keeps its tables: an SQLite file (the embedded default) or a PostgreSQL server (a fleet).

Both backends take the same SQL (``?`` placeholders, ``RETURNING``, partial unique indexes: the subset the two
dialects share), run each transaction on one writer connection serialised by a lock and reads on a second one,
and turn every database error into hredm's: a broken constraint into :class:`ConflictError`, anything else
(locked, read-only, full, a server gone) into :class:`StorageError` after the transaction was rolled back. The
lock is never held past a failed ``BEGIN`` or ``COMMIT``, so one error never wedges the service. Each has its own
schema scripts (:data:`SQLITE_MIGRATIONS`, :data:`POSTGRES_MIGRATIONS`) that end in the same tables.
"""

from __future__ import annotations

import contextlib
import sqlite3
import threading
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

from hredm.errors import ConflictError, DataFileError, StorageError

SCHEMA_VERSION = 5
# A session is held by one service process (``owner``) until ``lease_until`` (ISO time), which that process
# renews while the session lives: a session whose lease ran out was left by a process that is gone.
LEASE_COLUMNS = """
    ALTER TABLE sessions ADD COLUMN owner TEXT;
    ALTER TABLE sessions ADD COLUMN lease_until TEXT;
    """
# The named robot a session drives (``hredm/robots/<name>``), one open session per robot, fleet-wide.
ROBOT_COLUMN = """
    ALTER TABLE sessions ADD COLUMN robot TEXT;
    CREATE UNIQUE INDEX one_open_session_per_robot ON sessions (robot) WHERE ended IS NULL AND robot IS NOT NULL;
    """
SQLITE_MIGRATIONS: dict[int, str] = {
    1: """
    CREATE TABLE users (
        id TEXT PRIMARY KEY, display_name TEXT NOT NULL, consent INTEGER NOT NULL DEFAULT 1,
        store_frames INTEGER NOT NULL DEFAULT 0, created TEXT NOT NULL);
    CREATE TABLE models (
        id INTEGER PRIMARY KEY, user_id TEXT NOT NULL REFERENCES users(id) ON DELETE CASCADE,
        version INTEGER NOT NULL, kind TEXT NOT NULL, catalog TEXT NOT NULL, qtable TEXT NOT NULL,
        created TEXT NOT NULL, UNIQUE (user_id, catalog, version));
    CREATE TABLE sessions (
        id INTEGER PRIMARY KEY, user_id TEXT NOT NULL REFERENCES users(id) ON DELETE CASCADE,
        mode TEXT NOT NULL, started TEXT NOT NULL, ended TEXT);
    CREATE TABLE interactions (
        id INTEGER PRIMARY KEY, user_id TEXT NOT NULL REFERENCES users(id) ON DELETE CASCADE,
        session_id INTEGER REFERENCES sessions(id) ON DELETE CASCADE, time TEXT NOT NULL,
        emotion_before TEXT NOT NULL, confidence_before REAL NOT NULL, behavior TEXT NOT NULL,
        accepted INTEGER NOT NULL, consent_via TEXT NOT NULL, executed INTEGER NOT NULL, outcome TEXT NOT NULL,
        emotion_after TEXT, reward REAL, model_version INTEGER);
    CREATE INDEX interactions_by_user_time ON interactions (user_id, time);
    CREATE TABLE frames (
        id INTEGER PRIMARY KEY, user_id TEXT NOT NULL REFERENCES users(id) ON DELETE CASCADE,
        time TEXT NOT NULL, jpeg BLOB NOT NULL);
    """,
    2: """
    ALTER TABLE users ADD COLUMN learner TEXT NOT NULL DEFAULT 'paper_q';
    """,
    # Session ids are never reused (AUTOINCREMENT: a ticket or a stale console of a deleted user's session must
    # never reach a later one), and a user has at most one open session. SQLite cannot add AUTOINCREMENT to a
    # table, so the table is rebuilt (with foreign keys off, see NO_FOREIGN_KEYS).
    3: """
    CREATE TABLE sessions_v3 (
        id INTEGER PRIMARY KEY AUTOINCREMENT, user_id TEXT NOT NULL REFERENCES users(id) ON DELETE CASCADE,
        mode TEXT NOT NULL, started TEXT NOT NULL, ended TEXT);
    INSERT INTO sessions_v3 (id, user_id, mode, started, ended) SELECT id, user_id, mode, started, ended FROM sessions;
    DROP TABLE sessions;
    ALTER TABLE sessions_v3 RENAME TO sessions;
    UPDATE sessions SET ended = started WHERE ended IS NULL AND id NOT IN (
        SELECT MAX(id) FROM sessions WHERE ended IS NULL GROUP BY user_id);
    CREATE UNIQUE INDEX one_open_session_per_user ON sessions (user_id) WHERE ended IS NULL;
    """,
    4: LEASE_COLUMNS,
    5: ROBOT_COLUMN,
}
NO_FOREIGN_KEYS = {3}  # SQLite migrations that rebuild a table another one refers to

# PostgreSQL had no earlier versions in the field: its first script makes version 3's tables at once (identity
# columns are never reused, like AUTOINCREMENT). A later version adds its script to both dictionaries.
POSTGRES_MIGRATIONS: dict[int, str] = {
    3: """
    CREATE TABLE users (
        id TEXT PRIMARY KEY, display_name TEXT NOT NULL, consent BOOLEAN NOT NULL DEFAULT TRUE,
        store_frames BOOLEAN NOT NULL DEFAULT FALSE, created TEXT NOT NULL,
        learner TEXT NOT NULL DEFAULT 'paper_q');
    CREATE TABLE models (
        id BIGINT GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
        user_id TEXT NOT NULL REFERENCES users(id) ON DELETE CASCADE,
        version INTEGER NOT NULL, kind TEXT NOT NULL, catalog TEXT NOT NULL, qtable TEXT NOT NULL,
        created TEXT NOT NULL, UNIQUE (user_id, catalog, version));
    CREATE TABLE sessions (
        id BIGINT GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
        user_id TEXT NOT NULL REFERENCES users(id) ON DELETE CASCADE,
        mode TEXT NOT NULL, started TEXT NOT NULL, ended TEXT);
    CREATE UNIQUE INDEX one_open_session_per_user ON sessions (user_id) WHERE ended IS NULL;
    CREATE TABLE interactions (
        id BIGINT GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
        user_id TEXT NOT NULL REFERENCES users(id) ON DELETE CASCADE,
        session_id BIGINT REFERENCES sessions(id) ON DELETE CASCADE, time TEXT NOT NULL,
        emotion_before TEXT NOT NULL, confidence_before DOUBLE PRECISION NOT NULL, behavior TEXT NOT NULL,
        accepted BOOLEAN NOT NULL, consent_via TEXT NOT NULL, executed BOOLEAN NOT NULL, outcome TEXT NOT NULL,
        emotion_after TEXT, reward DOUBLE PRECISION, model_version INTEGER);
    CREATE INDEX interactions_by_user_time ON interactions (user_id, time);
    CREATE TABLE frames (
        id BIGINT GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
        user_id TEXT NOT NULL REFERENCES users(id) ON DELETE CASCADE,
        time TEXT NOT NULL, jpeg BYTEA NOT NULL);
    """,
    4: LEASE_COLUMNS,
    5: ROBOT_COLUMN,
}
MIGRATION_LOCK = 0x68_72_65_64_6D  # "hredm": the advisory lock replicas that start together migrate under


class Transaction(Protocol):
    def execute(self, sql: str, args: Sequence[Any] = ()) -> Cursor: ...


class Cursor(Protocol):
    @property
    def rowcount(self) -> int: ...

    def fetchone(self) -> Any: ...

    def fetchall(self) -> list[Any]: ...


class Backend(Protocol):
    """What the memory needs of a database."""

    name: str
    """How errors name it: the file's name, or the server's address without credentials."""
    path: Path | None
    """The SQLite file (``None`` for an in-memory database or a server)."""
    shared: bool
    """Whether several service processes are expected to use the database at once (a server)."""

    def transaction(self) -> contextlib.AbstractContextManager[Transaction]:
        """A write transaction (nested ones join the outer one); commits at the end, rolls back on an error."""
        ...

    def rows(self, sql: str, args: Sequence[Any] = ()) -> list[Mapping[str, Any]]:
        """A read of committed data, never inside a writer's open transaction."""
        ...

    def lock_user(self, tx: Transaction, user_id: str) -> None:
        """Hold the user's row until the transaction ends (concurrent writers of one user's model queue up)."""
        ...

    @property
    def schema_version(self) -> int: ...

    def close(self, timeout: float = 10.0) -> None: ...


def open_backend(target: str | Path, busy_timeout: float = 5.0) -> Backend:
    """The backend for ``target``: a ``postgresql://`` (or ``postgres://``) URL, else an SQLite file path (or
    ``":memory:"``).

    Raises:
        DataFileError: If the database is not an hredm one, or of a newer schema than this hredm knows.
        StorageError: If it cannot be reached or migrated now.
    """
    if is_postgres_url(target):
        return PostgresBackend(str(target), busy_timeout)
    return SqliteBackend(target, busy_timeout)


def is_postgres_url(target: str | Path) -> bool:
    return isinstance(target, str) and target.startswith(("postgresql://", "postgres://"))


# -- SQLite ----------------------------------------------------------------------------------------------------


def _describe(exc: Exception) -> str:
    text = str(exc).strip()
    if "locked" in text or "busy" in text:
        return f"the database is locked by another process ({text})"
    if "readonly" in text or "read-only" in text:
        return f"the database is read-only ({text})"
    if "full" in text:
        return f"the disk is full ({text})"
    return text


@contextlib.contextmanager
def _sqlite_errors() -> Iterator[None]:
    """sqlite3's errors as hredm's: a constraint as :class:`ConflictError`, anything else as :class:`StorageError`."""
    try:
        yield
    except sqlite3.IntegrityError as exc:
        raise ConflictError(f"the change conflicts with the stored data ({exc})") from exc
    except sqlite3.Error as exc:
        raise StorageError(f"{_describe(exc)}; nothing was written") from exc


class SqliteBackend:
    """One SQLite file (WAL journal, full sync): a writer connection and, for a file, a reader that never waits.

    Args:
        path: The database file (created with its folder if missing); ``":memory:"`` for a throw-away one.
        busy_timeout: Seconds to wait for another process's lock on the file before a :class:`StorageError`.
    """

    def __init__(self, path: str | Path, busy_timeout: float = 5.0) -> None:
        self.path = Path(path) if str(path) != ":memory:" else None
        self.name = self.path.name if self.path is not None else ":memory:"
        self.shared = False
        if self.path is not None:
            if self.path.exists() and not self.path.is_file():
                raise DataFileError(self.path, "the database path is not a file")
            self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock = threading.RLock()
        self.busy_timeout = busy_timeout
        try:
            self._db = sqlite3.connect(str(path), timeout=busy_timeout, check_same_thread=False, isolation_level=None)
            self._db.row_factory = sqlite3.Row
            self._db.execute("PRAGMA foreign_keys = ON")
            if self.path is not None:
                self._db.execute("PRAGMA journal_mode = WAL")
                self._db.execute("PRAGMA synchronous = FULL")
            self._migrate()
            # Reads go through a second connection: in WAL mode they never wait for a writer, this process's or
            # another's, so a locked file stalls writes only.
            self._reader = self._db
            self._read_lock = self._lock
            if self.path is not None:
                self._reader = sqlite3.connect(
                    str(path), timeout=busy_timeout, check_same_thread=False, isolation_level=None
                )
                self._reader.row_factory = sqlite3.Row
                self._read_lock = threading.RLock()
        except sqlite3.OperationalError as exc:
            with contextlib.suppress(Exception):
                self._db.close()
            raise StorageError(f"cannot open the database {self.name}: {_describe(exc)}") from exc
        except sqlite3.DatabaseError as exc:
            with contextlib.suppress(Exception):
                self._db.close()
            raise DataFileError(path, f"not a usable hredm database: {exc}") from exc

    def _migrate(self) -> None:
        version = int(self._db.execute("PRAGMA user_version").fetchone()[0])
        if version > SCHEMA_VERSION:
            raise DataFileError(
                self.path or ":memory:", f"schema version {version} is newer than this hredm's {SCHEMA_VERSION}"
            )
        for target in range(version + 1, SCHEMA_VERSION + 1):
            # One script per version, schema change and version bump in one transaction. A rebuild runs with
            # foreign keys off (a DROP would cascade) and checks them before it commits.
            off = target in NO_FOREIGN_KEYS
            with self._lock:
                if off:
                    self._db.execute("PRAGMA foreign_keys = OFF")
                try:
                    check = "PRAGMA foreign_key_check;" if off else ""
                    self._db.executescript(
                        f"BEGIN; {SQLITE_MIGRATIONS[target]} {check} PRAGMA user_version = {target}; COMMIT;"
                    )
                finally:
                    if off:
                        self._db.execute("PRAGMA foreign_keys = ON")

    def transaction(self) -> _SqliteTransaction:
        return _SqliteTransaction(self._db, self._lock, self.busy_timeout)

    def rows(self, sql: str, args: Sequence[Any] = ()) -> list[Mapping[str, Any]]:
        with self._read_lock, _sqlite_errors():
            return self._reader.execute(sql, tuple(args)).fetchall()

    def lock_user(self, tx: Transaction, user_id: str) -> None:
        """Nothing to do: ``BEGIN IMMEDIATE`` holds the whole file for the transaction."""

    @property
    def schema_version(self) -> int:
        with self._read_lock, _sqlite_errors():
            return int(self._reader.execute("PRAGMA user_version").fetchone()[0])

    def close(self, timeout: float = 10.0) -> None:
        got = self._lock.acquire(timeout=timeout)
        try:
            self._db.close()
            if self._reader is not self._db:
                self._reader.close()
        finally:
            if got:
                self._lock.release()


class _SqliteTransaction:
    """``BEGIN IMMEDIATE`` … ``COMMIT`` (``ROLLBACK`` on an error), holding the backend's lock.

    The lock is released on every path: a ``BEGIN`` that fails (another process holds the file), a body that
    raises, a ``COMMIT`` that fails (disk full, read-only). sqlite3's errors leave as :class:`StorageError` (or
    :class:`ConflictError` for a broken constraint), after the rollback.
    """

    def __init__(self, db: sqlite3.Connection, lock: threading.RLock, timeout: float) -> None:
        self.db, self.lock, self.timeout = db, lock, timeout
        self.owner = False

    def execute(self, sql: str, args: Sequence[Any] = ()) -> Cursor:
        return self.db.execute(sql, tuple(args))

    def __enter__(self) -> _SqliteTransaction:
        # Waiting for this process's lock is bounded like waiting for the file's: when another process holds the
        # file, queued writes fail together after about one timeout instead of one timeout each in turn.
        if not self.lock.acquire(timeout=self.timeout + 1.0):
            raise StorageError("the database is busy (another write is waiting for it); nothing was written")
        try:
            self.owner = not self.db.in_transaction
            if self.owner:
                with _sqlite_errors():
                    self.db.execute("BEGIN IMMEDIATE")
        except BaseException:
            self.owner = False
            self.lock.release()
            raise
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None, _: object) -> None:
        try:
            if not self.owner:
                if isinstance(value, sqlite3.Error):  # an inner block: the outer one rolls back
                    with _sqlite_errors():
                        raise value
                return
            if kind is None:
                try:
                    with _sqlite_errors():
                        self.db.execute("COMMIT")
                except BaseException:
                    self._rollback()
                    raise
                return
            self._rollback()
            if isinstance(value, sqlite3.Error):
                with _sqlite_errors():
                    raise value
        finally:
            self.lock.release()

    def _rollback(self) -> None:
        with contextlib.suppress(sqlite3.Error):
            if self.db.in_transaction:
                self.db.execute("ROLLBACK")


# -- PostgreSQL ------------------------------------------------------------------------------------------------


def _server_name(url: str) -> str:
    """The URL without its user and password (``postgresql://host:port/db``), for messages and logs."""
    from urllib.parse import urlsplit

    try:
        parts = urlsplit(url)
        host = parts.hostname or "localhost"
        port = f":{parts.port}" if parts.port else ""
    except ValueError:
        return "postgresql://?"
    return f"postgresql://{host}{port}{parts.path}"


class PostgresBackend:
    """A PostgreSQL server through psycopg 3: a writer connection (explicit transactions) and an autocommit
    reader, each serialised by its own lock and opened again after the server dropped it.

    Args:
        url: ``postgresql://user:password@host:port/database`` (libpq's URL; ``?host=/socket/dir`` works too).
        busy_timeout: Seconds to connect, and to wait for another transaction's lock (``lock_timeout``), before
            a :class:`StorageError`.

    Raises:
        ConfigError: If psycopg is not installed.
    """

    path: Path | None = None
    shared = True

    def __init__(self, url: str, busy_timeout: float = 5.0) -> None:
        try:
            import psycopg
        except ImportError:
            from hredm.errors import ConfigError

            raise ConfigError("a postgresql:// memory needs psycopg: pip install 'hredm[postgres]'") from None
        self._psycopg = psycopg
        self.url, self.name, self.busy_timeout = url, _server_name(url), busy_timeout
        self._lock = threading.RLock()
        self._read_lock = threading.RLock()
        self._writer: Any = None
        self._reader: Any = None
        self._depth = 0
        with self._errors(f"cannot open the database {self.name}"):
            self._migrate()

    def _connect(self) -> Any:
        from psycopg.rows import dict_row

        timeout = max(1, round(self.busy_timeout))
        return self._psycopg.connect(
            self.url,
            autocommit=True,
            row_factory=dict_row,
            connect_timeout=timeout,
            options=f"-c lock_timeout={int(self.busy_timeout * 1000)}",
        )

    def _connection(self, which: str) -> Any:
        conn = getattr(self, which)
        if conn is None or conn.closed or conn.broken:
            conn = self._connect()
            setattr(self, which, conn)
        return conn

    @contextlib.contextmanager
    def _errors(self, doing: str = "") -> Iterator[None]:
        errors = self._psycopg.errors
        try:
            yield
        except (errors.IntegrityError, errors.SerializationFailure) as exc:
            raise ConflictError(f"the change conflicts with the stored data ({str(exc).strip()})") from exc
        except errors.LockNotAvailable as exc:
            raise StorageError(f"the database is locked by another transaction ({exc}); nothing was written") from exc
        except self._psycopg.Error as exc:
            text = _describe(exc)
            raise StorageError(f"{doing}: {text}" if doing else f"{text}; nothing was written") from exc

    def _migrate(self) -> None:
        with self._lock:
            conn = self._connection("_writer")
            with conn.transaction():
                conn.execute("SELECT pg_advisory_xact_lock(%s)", (MIGRATION_LOCK,))
                conn.execute("CREATE TABLE IF NOT EXISTS hredm_schema (version INTEGER NOT NULL)")
                row = conn.execute("SELECT version FROM hredm_schema").fetchone()
                version = int(row["version"]) if row else 0
                if version == 0 and conn.execute("SELECT to_regclass('users') AS t").fetchone()["t"] is not None:
                    raise DataFileError(self.name, "not an hredm database: it has a users table but no hredm schema")
                if version > SCHEMA_VERSION:
                    raise DataFileError(
                        self.name, f"schema version {version} is newer than this hredm's {SCHEMA_VERSION}"
                    )
                for target in sorted(v for v in POSTGRES_MIGRATIONS if v > version):
                    conn.execute(POSTGRES_MIGRATIONS[target])
                if version < SCHEMA_VERSION:
                    conn.execute("DELETE FROM hredm_schema")
                    conn.execute("INSERT INTO hredm_schema (version) VALUES (%s)", (SCHEMA_VERSION,))

    @contextlib.contextmanager
    def transaction(self) -> Iterator[Transaction]:
        if not self._lock.acquire(timeout=self.busy_timeout + 1.0):
            raise StorageError("the database is busy (another write is waiting for it); nothing was written")
        try:
            if self._depth:  # an inner block joins the outer transaction
                self._depth += 1
                try:
                    yield _PostgresTransaction(self._writer)
                finally:
                    self._depth -= 1
                return
            with self._errors():
                conn = self._connection("_writer")
                self._depth = 1
                try:
                    with conn.transaction():
                        yield _PostgresTransaction(conn)
                finally:
                    self._depth = 0
        finally:
            self._lock.release()

    def rows(self, sql: str, args: Sequence[Any] = ()) -> list[Mapping[str, Any]]:
        with self._read_lock, self._errors():
            return list(self._connection("_reader").execute(_placeholders(sql), tuple(args)).fetchall())

    def lock_user(self, tx: Transaction, user_id: str) -> None:
        tx.execute("SELECT id FROM users WHERE id = ? FOR UPDATE", (user_id,))

    @property
    def schema_version(self) -> int:
        rows = self.rows("SELECT version FROM hredm_schema")
        return int(rows[0]["version"]) if rows else 0

    def close(self, timeout: float = 10.0) -> None:
        got = self._lock.acquire(timeout=timeout)
        try:
            for conn in (self._writer, self._reader):
                if conn is not None:
                    with contextlib.suppress(Exception):
                        conn.close()
        finally:
            if got:
                self._lock.release()


def _placeholders(sql: str) -> str:
    """The shared SQL's ``?`` placeholders as psycopg's ``%s`` (the memory's SQL has no other ``?`` or ``%``)."""
    return sql.replace("%", "%%").replace("?", "%s")


class _PostgresTransaction:
    def __init__(self, conn: Any) -> None:
        self.conn = conn

    def execute(self, sql: str, args: Sequence[Any] = ()) -> Cursor:
        return self.conn.execute(_placeholders(sql), tuple(args))
