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
import re
import sqlite3
import threading
import time
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

from hredm.errors import ConflictError, DataFileError, StorageError

SCHEMA_VERSION = 10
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
# Studies with volunteers (``hredm.studies``): a study, its participants (each one a user, so deleting the user
# deletes the participant with all their data), their questionnaire answers per condition, and the study
# condition a session ran and when it completed its episodes. ``{auto}`` differs per dialect.
STUDY_TABLES = """
    CREATE TABLE studies (
        id TEXT PRIMARY KEY, name TEXT NOT NULL, design TEXT NOT NULL, conditions TEXT NOT NULL,
        labels TEXT NOT NULL, episodes INTEGER NOT NULL, max_proposals INTEGER NOT NULL, catalog TEXT NOT NULL,
        questionnaire TEXT NOT NULL, seed BIGINT NOT NULL, created TEXT NOT NULL);
    CREATE TABLE participants (
        user_id TEXT PRIMARY KEY REFERENCES users(id) ON DELETE CASCADE,
        study_id TEXT NOT NULL REFERENCES studies(id) ON DELETE CASCADE,
        number INTEGER NOT NULL, conditions TEXT NOT NULL, consented TEXT NOT NULL, UNIQUE (study_id, number));
    CREATE TABLE answers (
        id {auto}, user_id TEXT NOT NULL REFERENCES participants(user_id) ON DELETE CASCADE,
        study_condition TEXT NOT NULL, answers TEXT NOT NULL, created TEXT NOT NULL,
        UNIQUE (user_id, study_condition));
    ALTER TABLE sessions ADD COLUMN study_condition TEXT;
    ALTER TABLE sessions ADD COLUMN completed TEXT;
    """
# How each user says yes or no (``interaction/consent.py``), as JSON; '{}' is the defaults.
CONSENT_COLUMN = """
    ALTER TABLE users ADD COLUMN answering TEXT NOT NULL DEFAULT '{}';
    """
# How the detector read each user's nods, shakes and stillness in their last nod check (``gesture_check.py``), as
# JSON; NULL for a user who has had none.
GESTURE_CHECK_COLUMN = """
    ALTER TABLE users ADD COLUMN gesture_check TEXT;
    """
# How hredm heard each user's voice in their last voice check, and their adaptation (``voice/check.py``), as JSON;
# NULL for a user who has had none. The check's recordings, only where the caregiver asked to keep them.
VOICE_CHECK_TABLES = """
    ALTER TABLE users ADD COLUMN voice_check TEXT;
    CREATE TABLE voice_takes (
        id {auto}, user_id TEXT NOT NULL REFERENCES users(id) ON DELETE CASCADE,
        label TEXT NOT NULL, wav {blob} NOT NULL, created TEXT NOT NULL);
    CREATE INDEX voice_takes_by_user ON voice_takes (user_id);
    """
# The goals hredm sent a robot and has not seen end (``robot``: its namespace, the name of a fleet's robot): each is
# written before it is sent, so that a session taking the robot over cancels what hredm itself left running, and
# not other clients' goals. No user's data: a goal outlives the session, and the user, that sent it.
ROBOT_GOAL_TABLE = """
    CREATE TABLE robot_goals (id {auto}, goal_id TEXT NOT NULL UNIQUE, robot TEXT NOT NULL, sent TEXT NOT NULL);
    CREATE INDEX robot_goals_by_robot ON robot_goals (robot);
    """
# Settings of a named robot (a fleet's, by name), set over the API and kept for every replica: the topic of its
# camera (``camera_topic``; NULL: the service's own default for it). No user's data.
ROBOT_SETTINGS_TABLE = """
    CREATE TABLE robot_settings (robot TEXT PRIMARY KEY, camera_topic TEXT, updated TEXT NOT NULL);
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
    6: STUDY_TABLES.format(auto="INTEGER PRIMARY KEY AUTOINCREMENT"),
    7: CONSENT_COLUMN,
    8: GESTURE_CHECK_COLUMN,
    9: VOICE_CHECK_TABLES.format(auto="INTEGER PRIMARY KEY AUTOINCREMENT", blob="BLOB")
    + ROBOT_GOAL_TABLE.format(auto="INTEGER PRIMARY KEY AUTOINCREMENT"),
    10: ROBOT_SETTINGS_TABLE,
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
    6: STUDY_TABLES.format(auto="BIGINT GENERATED ALWAYS AS IDENTITY PRIMARY KEY"),
    7: CONSENT_COLUMN,
    8: GESTURE_CHECK_COLUMN,
    9: VOICE_CHECK_TABLES.format(auto="BIGINT GENERATED ALWAYS AS IDENTITY PRIMARY KEY", blob="BYTEA")
    + ROBOT_GOAL_TABLE.format(auto="BIGINT GENERATED ALWAYS AS IDENTITY PRIMARY KEY"),
    10: ROBOT_SETTINGS_TABLE,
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

    def lock_name(self, tx: Transaction, name: str) -> None:
        """Hold a named lock until the transaction ends (a count and the insert it allows, across replicas)."""
        ...

    @property
    def schema_version(self) -> int: ...

    def close(self, timeout: float = 10.0) -> None: ...


def open_backend(target: str | Path, busy_timeout: float = 5.0, migrate: bool = True) -> Backend:
    """The backend for ``target``: a ``postgresql://`` (or ``postgres://``) URL, else an SQLite file path (or
    ``":memory:"``).

    ``migrate=False`` (tools that only read) refuses a database whose schema is missing or older instead of creating
    or migrating it; an SQLite file is then opened read-only.

    Raises:
        ConfigError: If the target looks like a URL of another kind.
        DataFileError: If the database is not an hredm one, or of a newer schema than this hredm knows.
        StorageError: If it cannot be reached or migrated now.
    """
    if is_postgres_url(target):
        return PostgresBackend(str(target), busy_timeout, migrate)
    if "://" in str(target):  # a mistyped URL must not become a local file named after its password
        from hredm.errors import ConfigError

        scheme = str(target).strip().split("://", 1)[0][:20]
        raise ConfigError(f"a memory is an SQLite file path or a postgresql:// URL, not a {scheme}:// URL")
    return SqliteBackend(target, busy_timeout, migrate=migrate)


def is_postgres_url(target: str | Path) -> bool:
    return isinstance(target, str) and target.strip().lower().startswith(("postgresql://", "postgres://"))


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
        migrate: Create or migrate the schema; ``False`` opens an existing, up-to-date file read-only (tools that
            only read must not turn any file they are pointed at into an hredm database).
    """

    def __init__(self, path: str | Path, busy_timeout: float = 5.0, migrate: bool = True) -> None:
        self.path = Path(path) if str(path) != ":memory:" else None
        self.name = self.path.name if self.path is not None else ":memory:"
        self.shared = False
        if self.path is not None:
            if self.path.exists() and not self.path.is_file():
                raise DataFileError(self.path, "the database path is not a file")
            if not migrate and not self.path.is_file():
                raise DataFileError(self.path, "no such database file")
            self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock = threading.RLock()
        self.busy_timeout = busy_timeout
        # Read-only: a URI with mode=ro (the file's bytes are never changed, its journal mode neither).
        target = str(path) if migrate or self.path is None else f"{self.path.resolve().as_uri()}?mode=ro"
        try:
            self._db = sqlite3.connect(
                target, timeout=busy_timeout, check_same_thread=False, isolation_level=None, uri=not migrate
            )
            self._db.row_factory = sqlite3.Row
            self._db.execute("PRAGMA foreign_keys = ON")
            if self.path is not None and migrate:
                self._db.execute("PRAGMA journal_mode = WAL")
                self._db.execute("PRAGMA synchronous = FULL")
            if migrate:
                self._migrate()
            else:
                self._check_version()
            # Reads go through a second connection: in WAL mode they never wait for a writer, this process's or
            # another's, so a locked file stalls writes only.
            self._reader = self._db
            self._read_lock = self._lock
            if self.path is not None:
                self._reader = sqlite3.connect(
                    target, timeout=busy_timeout, check_same_thread=False, isolation_level=None, uri=not migrate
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

    def _check_version(self) -> None:
        version = int(self._db.execute("PRAGMA user_version").fetchone()[0])
        if version > SCHEMA_VERSION:
            raise DataFileError(self.name, f"schema version {version} is newer than this hredm's {SCHEMA_VERSION}")
        if version < SCHEMA_VERSION:
            what = "not an hredm database" if version == 0 else f"schema version {version}, older than {SCHEMA_VERSION}"
            raise DataFileError(self.name, f"{what}: start hredm serve on it once to create or migrate it")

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

    def lock_name(self, tx: Transaction, name: str) -> None:
        """Nothing to do, as :meth:`lock_user`."""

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
        parts = urlsplit(url.strip())
        host = parts.hostname or "localhost"
        port = f":{parts.port}" if parts.port else ""
    except ValueError:
        return "postgresql://(a malformed URL)"
    return f"postgresql://{host}{port}{parts.path}"


def _scrub(text: str, url: str) -> str:
    """``text`` (a driver's message) with the URL's credentials removed, whatever the URL's shape."""
    from urllib.parse import unquote, urlsplit

    secrets = {url, url.strip()}
    try:
        parts = urlsplit(url.strip())
        secrets |= {v for v in (parts.password, parts.username, parts.netloc) if v}
        secrets |= {unquote(v) for v in (parts.password, parts.username) if v}
    except ValueError:
        pass
    userinfo = re.match(r"^\s*[A-Za-z]+://([^/?#]*)@", url)
    if userinfo:
        secrets.add(userinfo.group(1))
        secrets |= set(userinfo.group(1).split(":"))
    for secret in sorted((s for s in secrets if len(s) >= 3), key=len, reverse=True):
        text = text.replace(secret, "***")
    return re.sub(r"(://)[^@\s/]*@", r"\1***@", text)


class PostgresBackend:
    """A PostgreSQL server through psycopg 3: a writer connection (explicit transactions) and an autocommit
    reader, each serialised by its own lock and opened again after the server dropped it.

    Every wait is bounded, so a server that hangs or a network that stalls gives a :class:`StorageError`, never a
    wedged service: connecting (``connect_timeout``), another transaction's lock (``lock_timeout``), a statement
    (``statement_timeout``), unacknowledged data and a silent peer (TCP user timeout and keepalives), and this
    process's own locks. A connection idle for a while is checked before use, so a server that dropped it (an idle
    timeout, a restart) costs no failed request.

    Args:
        url: ``postgresql://user:password@host:port/database`` (libpq's URL; ``?host=/socket/dir`` works too).
        busy_timeout: Seconds to wait for another transaction's lock before a :class:`StorageError`.
        migrate: Create or migrate the schema (a service); ``False`` opens an up-to-date hredm database only
            (tools that read, such as ``hredm policy prior``).

    Raises:
        ConfigError: If psycopg is not installed.
        DataFileError: If the database is not an hredm one (it has tables of its own), is of a newer schema, or
            (with ``migrate=False``) has no or an older hredm schema.
        StorageError: If the server cannot be reached, or refuses.
    """

    path: Path | None = None
    shared = True
    IDLE_CHECK = 5.0  # seconds of quiet after which a connection is checked before use
    STATEMENT_TIMEOUT = 30.0  # seconds a statement may run (the memory's run in milliseconds)

    def __init__(self, url: str, busy_timeout: float = 5.0, migrate: bool = True) -> None:
        try:
            import psycopg
        except ImportError:
            from hredm.errors import ConfigError

            raise ConfigError("a postgresql:// memory needs psycopg: pip install 'hredm[postgres]'") from None
        self._psycopg = psycopg
        self.url, self.name, self.busy_timeout = url.strip(), _server_name(url), busy_timeout
        self._lock = threading.RLock()
        self._read_lock = threading.RLock()
        self._writer: Any = None
        self._reader: Any = None
        self._used = {"_writer": 0.0, "_reader": 0.0}
        self._depth = 0
        self._closed = False
        try:
            with self._errors(f"cannot open the database {self.name}"):
                self._open_schema(migrate)
        except BaseException:
            self.close()
            raise

    def _connect(self) -> Any:
        from psycopg.rows import dict_row

        wait = max(1.0, self.busy_timeout)
        options = (
            f"-c lock_timeout={max(1, int(self.busy_timeout * 1000))}"  # 0 would mean: wait for ever
            f" -c statement_timeout={int(self.STATEMENT_TIMEOUT * 1000)}"
            " -c idle_in_transaction_session_timeout=60000"
        )
        return self._psycopg.connect(
            self.url,
            autocommit=True,
            row_factory=dict_row,
            connect_timeout=max(1, round(wait)),
            options=options,
            keepalives=1,
            keepalives_idle=5,
            keepalives_interval=2,
            keepalives_count=2,
            tcp_user_timeout=int((wait + 5) * 1000),
        )

    def _connection(self, which: str) -> Any:
        if self._closed:
            raise StorageError(f"the memory on {self.name} is closed")
        conn = getattr(self, which)
        if (
            conn is not None
            and not (conn.closed or conn.broken)
            and time.monotonic() - self._used[which] > self.IDLE_CHECK
        ):
            try:
                conn.execute("SELECT 1")
            except self._psycopg.Error:
                with contextlib.suppress(Exception):
                    conn.close()
        if conn is None or conn.closed or conn.broken:
            conn = self._connect()
            setattr(self, which, conn)
        self._used[which] = time.monotonic()
        return conn

    @contextlib.contextmanager
    def _errors(self, doing: str = "") -> Iterator[None]:
        from hredm.errors import ConfigError

        errors = self._psycopg.errors

        def said(exc: Exception) -> str:  # the driver's first line, without credentials or the SQL it quotes
            return _scrub(_describe(exc).splitlines()[0] if str(exc).strip() else type(exc).__name__, self.url)

        try:
            yield
        except (errors.IntegrityError, errors.SerializationFailure) as exc:
            raise ConflictError(f"the change conflicts with the stored data ({said(exc)})") from exc
        except errors.LockNotAvailable as exc:
            raise StorageError(
                f"the database is locked by another transaction ({said(exc)}); nothing was written"
            ) from exc
        except errors.DataError as exc:  # a value PostgreSQL cannot hold (a NUL in a text, say)
            raise ConfigError(f"a value cannot be stored: {said(exc)}") from exc
        except self._psycopg.Error as exc:
            raise StorageError(f"{doing}: {said(exc)}" if doing else f"{said(exc)}; nothing was written") from exc

    def _open_schema(self, migrate: bool) -> None:
        with self._lock:
            conn = self._connection("_writer")
            version = self._version(conn)
            if version == SCHEMA_VERSION:
                return  # up to date: no lock, no DDL (a role with data rights only can use it)
            if version > SCHEMA_VERSION:
                raise DataFileError(self.name, f"schema version {version} is newer than this hredm's {SCHEMA_VERSION}")
            if not migrate:
                what = "no hredm schema" if version == 0 else f"schema version {version}, older than {SCHEMA_VERSION}"
                raise DataFileError(self.name, f"{what}: start hredm serve on it once to create or migrate it")
            with conn.transaction():
                conn.execute("SELECT pg_advisory_xact_lock(%s)", (MIGRATION_LOCK,))
                version = self._version(conn)  # another replica may have migrated while we waited
                if version == 0:
                    tables = [
                        r["tablename"]
                        for r in conn.execute("SELECT tablename FROM pg_tables WHERE schemaname = current_schema()")
                    ]
                    if tables:
                        raise DataFileError(
                            self.name,
                            f"not an hredm database: it has tables of its own ({', '.join(sorted(tables)[:5])}); "
                            "give hredm a database of its own",
                        )
                    conn.execute("CREATE TABLE hredm_schema (version INTEGER NOT NULL)")
                    conn.execute("INSERT INTO hredm_schema (version) VALUES (0)")
                for target in sorted(v for v in POSTGRES_MIGRATIONS if v > version):
                    conn.execute(POSTGRES_MIGRATIONS[target])
                conn.execute("UPDATE hredm_schema SET version = %s", (SCHEMA_VERSION,))

    @staticmethod
    def _version(conn: Any) -> int:
        # A scan of the catalog (not to_regclass, whose cache can still say "no such table" after another replica
        # created it while we waited for the migration lock).
        found = conn.execute(
            "SELECT 1 AS t FROM pg_tables WHERE schemaname = current_schema() AND tablename = 'hredm_schema'"
        ).fetchone()
        if found is None:
            return 0
        row = conn.execute("SELECT MAX(version) AS v FROM hredm_schema").fetchone()
        return int(row["v"] or 0)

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
        if not self._read_lock.acquire(timeout=self.busy_timeout + 1.0):
            raise StorageError("the database is busy (other reads are waiting for it)")
        try:
            with self._errors():
                return list(self._connection("_reader").execute(_placeholders(sql), tuple(args)).fetchall())
        finally:
            self._read_lock.release()

    def lock_user(self, tx: Transaction, user_id: str) -> None:
        tx.execute("SELECT id FROM users WHERE id = ? FOR UPDATE", (user_id,))

    def lock_name(self, tx: Transaction, name: str) -> None:
        tx.execute("SELECT pg_advisory_xact_lock(hashtext(?))", (f"hredm.{name}",))

    @property
    def schema_version(self) -> int:
        rows = self.rows("SELECT MAX(version) AS version FROM hredm_schema")
        return int(rows[0]["version"] or 0) if rows else 0

    def close(self, timeout: float = 10.0) -> None:
        got = self._lock.acquire(timeout=timeout)
        try:
            self._closed = True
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
