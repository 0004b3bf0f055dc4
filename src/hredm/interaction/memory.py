"""Per-user memory in one SQLite file: users, their decision models, sessions and interactions.

Schema (``PRAGMA user_version`` holds its version; :data:`MIGRATIONS` brings an older file up to date)::

    users(id, display_name, consent, store_frames, created, learner)     learner: paper_q or bayes (since version 2)
    models(id, user_id, version, kind, catalog, qtable, created)        one row per version of a user's model; the
                                                                         document is a Q-table JSON (paper_q) or a
                                                                         learner state (bayes)
    sessions(id, user_id, mode, started, ended)
    interactions(id, user_id, session_id, time, emotion_before, confidence_before, behavior, accepted,
                 consent_via, executed, outcome, emotion_after, reward, model_version)
    frames(id, user_id, time, jpeg)                                      only for users who asked to keep frames

Each interaction and the model version it produced are committed in one transaction (WAL journal, full sync),
so a crash or a kill loses at most the interaction in flight and never corrupts the file. Deleting a user deletes
all of their rows (foreign keys with ``ON DELETE CASCADE``). A user has at most one open session (``ended IS
NULL``), enforced by a unique partial index (since version 3).

Every database error (locked by another process, read-only, disk full, I/O) becomes one :class:`StorageError`
after the transaction that met it was rolled back; the memory's lock is never held past a failed ``BEGIN`` or
``COMMIT``, so one error never wedges the service.
"""

from __future__ import annotations

import contextlib
import secrets
import sqlite3
import threading
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from hredm.catalogs import Catalog
from hredm.decision.models import DecisionModel, encode_model, learner_kind, stored_table
from hredm.decision.qtable import QTable
from hredm.errors import CapacityError, ConfigError, ConflictError, DataFileError, NotFoundError, StorageError

SCHEMA_VERSION = 3
FRAMES_PER_USER = 500  # stored frames kept per user (the oldest go first)
MIGRATIONS: dict[int, str] = {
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
}
NO_FOREIGN_KEYS = {3}  # migrations that rebuild a table another one refers to


@dataclass(frozen=True)
class User:
    id: str
    display_name: str
    consent: bool
    store_frames: bool
    created: str
    learner: str = "paper_q"


@dataclass(frozen=True)
class StoredModel:
    """A version of a user's decision model as stored: its kind and JSON document."""

    kind: str
    document: str
    version: int


@dataclass(frozen=True)
class Interaction:
    """One proposal and what came of it."""

    user_id: str
    session_id: int | None
    emotion_before: str
    confidence_before: float
    behavior: str
    accepted: bool
    consent_via: str  # click, nod, shake, timeout, paused, stopped, simulated
    executed: bool
    outcome: str  # succeeded, failed, canceled, declined, unknown (the robot did not answer: not executed)
    emotion_after: str | None
    reward: float | None
    time: str = ""
    model_version: int | None = None
    id: int | None = None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def now() -> str:
    return datetime.now(UTC).isoformat(timespec="milliseconds")


class Memory:
    """The SQLite memory. Safe to share between threads (one connection, serialised by a lock).

    Args:
        path: The database file (created with its folder if missing); ``":memory:"`` for a throw-away one.
        busy_timeout: Seconds to wait for another process's lock on the file before a :class:`StorageError`.

    Raises:
        DataFileError: If the file is not an SQLite database, or one of a newer schema than this hredm knows.
        StorageError: If the file cannot be opened or migrated now (locked, read-only, full).
    """

    def __init__(self, path: str | Path, busy_timeout: float = 5.0) -> None:
        self.path = Path(path) if str(path) != ":memory:" else None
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
            raise StorageError(f"cannot open the database {self._name}: {_describe(exc)}") from exc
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
                        f"BEGIN; {MIGRATIONS[target]} {check} PRAGMA user_version = {target}; COMMIT;"
                    )
                finally:
                    if off:
                        self._db.execute("PRAGMA foreign_keys = ON")

    @property
    def _name(self) -> str:
        return self.path.name if self.path is not None else ":memory:"

    def _transaction(self) -> _Transaction:
        return _Transaction(self._db, self._lock, self.busy_timeout)

    def _rows(self, sql: str, args: tuple[Any, ...] = ()) -> list[sqlite3.Row]:
        """A read of committed data (the reader connection, never inside a writer's open transaction); errors as
        StorageError."""
        with self._read_lock, _storage_errors():
            return self._reader.execute(sql, args).fetchall()

    @property
    def schema_version(self) -> int:
        return int(self._rows("PRAGMA user_version")[0][0])

    def close(self, timeout: float = 10.0) -> None:
        """Close the file; waits at most ``timeout`` for a transaction in flight (it is rolled back if cut)."""
        got = self._lock.acquire(timeout=timeout)
        try:
            self._db.close()
            if self._reader is not self._db:
                self._reader.close()
        finally:
            if got:
                self._lock.release()

    # -- users -----------------------------------------------------------------------------------------------

    def create_user(
        self,
        display_name: str,
        *,
        consent: bool = True,
        store_frames: bool = False,
        learner: str = "paper_q",
        max_users: int | None = None,
    ) -> User:
        """A new user with a pseudonymous id (``u-`` and 10 hex digits); the display name is theirs to choose.

        Raises:
            CapacityError: If ``max_users`` users are stored already (counted in the same transaction).
        """
        name = display_name.strip()
        if not name or len(name) > 80:
            raise ConfigError(f"display name must have 1 to 80 characters, got {len(name)}")
        learner_kind(learner)
        user = User(f"u-{secrets.token_hex(5)}", name, consent, store_frames, now(), learner)
        with self._transaction():
            if max_users is not None and self._db.execute("SELECT COUNT(*) FROM users").fetchone()[0] >= max_users:
                raise CapacityError(f"{max_users} users are stored, the most this service keeps")
            self._db.execute(
                "INSERT INTO users (id, display_name, consent, store_frames, created, learner)"
                " VALUES (?, ?, ?, ?, ?, ?)",
                (user.id, user.display_name, user.consent, user.store_frames, user.created, user.learner),
            )
        return user

    def user(self, user_id: str) -> User:
        rows = self._rows("SELECT * FROM users WHERE id = ?", (user_id,))
        if not rows:
            raise NotFoundError(f"no user {user_id[:40]!r}")
        return _user(rows[0])

    def users(self) -> list[User]:
        return [_user(r) for r in self._rows("SELECT * FROM users ORDER BY created, id")]

    def update_user(
        self,
        user_id: str,
        *,
        consent: bool | None = None,
        store_frames: bool | None = None,
        learner: str | None = None,
    ) -> User:
        """Change a user's settings; a new learner starts afresh at their next session (their old models stay)."""
        self.user(user_id)
        if learner is not None:
            learner_kind(learner)
        with self._transaction():
            if learner is not None:
                self._db.execute("UPDATE users SET learner = ? WHERE id = ?", (learner, user_id))
            if consent is not None:
                self._db.execute("UPDATE users SET consent = ? WHERE id = ?", (consent, user_id))
            if store_frames is not None:
                self._db.execute("UPDATE users SET store_frames = ? WHERE id = ?", (store_frames, user_id))
                if not store_frames:
                    self._db.execute("DELETE FROM frames WHERE user_id = ?", (user_id,))
        return self.user(user_id)

    def delete_user(self, user_id: str) -> None:
        """Delete the user and everything about them."""
        self.user(user_id)
        with self._transaction():
            self._db.execute("DELETE FROM users WHERE id = ?", (user_id,))

    # -- decision models -------------------------------------------------------------------------------------

    def stored_model(self, user_id: str, catalog: Catalog) -> StoredModel | None:
        """The latest stored version of the user's model for ``catalog``, or ``None`` if they have none yet."""
        rows = self._rows(
            "SELECT kind, qtable, version FROM models WHERE user_id = ? AND catalog = ? ORDER BY version DESC LIMIT 1",
            (user_id, catalog.name),
        )
        return None if not rows else StoredModel(rows[0]["kind"], rows[0]["qtable"], int(rows[0]["version"]))

    def model(self, user_id: str, catalog: Catalog) -> tuple[QTable, int] | None:
        """The user's latest model for ``catalog`` as a Q-table (the learner's value view) and its version."""
        stored = self.stored_model(user_id, catalog)
        if stored is None:
            return None
        return stored_table(stored.document, catalog, f"{self.path or ':memory:'} (model of {user_id})"), stored.version

    def save_model(self, user_id: str, model: DecisionModel | QTable) -> int:
        """Store a new version of the user's model (a decision model, or a Q-table); its version number."""
        with self._transaction():
            return self._save_model(user_id, model)

    def _save_model(self, user_id: str, model: DecisionModel | QTable) -> int:
        encoded = encode_model(model)
        row = self._db.execute(
            "SELECT COALESCE(MAX(version), 0) FROM models WHERE user_id = ? AND catalog = ?", (user_id, encoded.catalog)
        ).fetchone()
        version = int(row[0]) + 1
        self._db.execute(
            "INSERT INTO models (user_id, version, kind, catalog, qtable, created) VALUES (?, ?, ?, ?, ?, ?)",
            (user_id, version, encoded.kind, encoded.catalog, encoded.document, now()),
        )
        return version

    def reset_model(self, user_id: str, catalog: Catalog) -> None:
        """Forget the user's model for ``catalog`` (every version); the next session starts afresh."""
        self.user(user_id)
        with self._transaction():
            self._db.execute("DELETE FROM models WHERE user_id = ? AND catalog = ?", (user_id, catalog.name))

    # -- sessions and interactions ---------------------------------------------------------------------------

    def start_session(self, user_id: str, mode: str) -> int:
        """Open a session for the user; its id.

        Raises:
            NotFoundError: If there is no such user.
            ConflictError: If the user already has an open session (one per user, also in the database).
        """
        self.user(user_id)
        try:
            with self._transaction():
                cursor = self._db.execute(
                    "INSERT INTO sessions (user_id, mode, started) VALUES (?, ?, ?)", (user_id, mode, now())
                )
                return int(cursor.lastrowid or 0)
        except ConflictError:
            raise ConflictError(f"user {user_id} already has an open session; stop it first") from None

    def open_sessions(self) -> list[tuple[int, str]]:
        """``(session id, user id)`` of every session not ended."""
        rows = self._rows("SELECT id, user_id FROM sessions WHERE ended IS NULL")
        return [(int(r["id"]), r["user_id"]) for r in rows]

    def end_user_sessions(self, user_id: str) -> None:
        """End the user's open session, if any."""
        with self._transaction():
            self._db.execute("UPDATE sessions SET ended = ? WHERE user_id = ? AND ended IS NULL", (now(), user_id))

    def end_open_sessions(self) -> int:
        """End every open session (those a process that is gone left open); how many there were."""
        with self._transaction():
            cursor = self._db.execute("UPDATE sessions SET ended = ? WHERE ended IS NULL", (now(),))
            return cursor.rowcount

    def end_session(self, session_id: int) -> None:
        with self._transaction():
            self._db.execute("UPDATE sessions SET ended = ? WHERE id = ? AND ended IS NULL", (now(), session_id))

    def record(self, interaction: Interaction, model: DecisionModel | QTable | None = None) -> Interaction:
        """Commit an interaction and, when given, the model version it produced (a decision model, or a Q-table),
        in one transaction."""
        with self._transaction():
            version = self._save_model(interaction.user_id, model) if model is not None else None
            stamped = Interaction(
                **{**interaction.to_dict(), "time": interaction.time or now(), "model_version": version, "id": None}
            )
            values = stamped.to_dict()
            del values["id"]
            cursor = self._db.execute(
                f"INSERT INTO interactions ({', '.join(values)}) VALUES ({', '.join('?' * len(values))})",
                tuple(values.values()),
            )
        return Interaction(**{**stamped.to_dict(), "id": cursor.lastrowid})

    def interactions(
        self, user_id: str | None = None, since: str | None = None, until: str | None = None, limit: int = 1000
    ) -> list[Interaction]:
        """Interactions in time order, filtered by user and by ISO time (``since`` ≤ time < ``until``)."""
        clauses, args = [], []
        for clause, value in (("user_id = ?", user_id), ("time >= ?", since), ("time < ?", until)):
            if value is not None:
                clauses.append(clause)
                args.append(value)
        where = f"WHERE {' AND '.join(clauses)}" if clauses else ""
        rows = self._rows(f"SELECT * FROM interactions {where} ORDER BY time, id LIMIT ?", (*args, limit))
        return [_interaction(r) for r in rows]

    def store_frame(self, user_id: str, jpeg: bytes) -> bool:
        """Keep a face frame, only if the user enabled it for themselves; whether it was kept."""
        if not self.user(user_id).store_frames:
            return False
        with self._transaction():
            self._db.execute("INSERT INTO frames (user_id, time, jpeg) VALUES (?, ?, ?)", (user_id, now(), jpeg))
            self._db.execute(
                "DELETE FROM frames WHERE user_id = ? AND id NOT IN "
                "(SELECT id FROM frames WHERE user_id = ? ORDER BY id DESC LIMIT ?)",
                (user_id, user_id, FRAMES_PER_USER),
            )
        return True

    def count(self, table: str, user_id: str | None = None) -> int:
        if table not in ("users", "models", "sessions", "interactions", "frames"):
            raise ConfigError(f"unknown table {table!r}")
        if user_id is None:
            return int(self._rows(f"SELECT COUNT(*) FROM {table}")[0][0])
        column = "id" if table == "users" else "user_id"
        return int(self._rows(f"SELECT COUNT(*) FROM {table} WHERE {column} = ?", (user_id,))[0][0])


def _describe(exc: sqlite3.Error) -> str:
    text = str(exc)
    if "locked" in text or "busy" in text:
        return f"the database is locked by another process ({text})"
    if "readonly" in text or "read-only" in text:
        return f"the database is read-only ({text})"
    if "full" in text:
        return f"the disk is full ({text})"
    return text


@contextlib.contextmanager
def _storage_errors() -> Iterator[None]:
    """sqlite3's errors as hredm's: a constraint as :class:`ConflictError`, anything else as :class:`StorageError`."""
    try:
        yield
    except sqlite3.IntegrityError as exc:
        raise ConflictError(f"the change conflicts with the stored data ({exc})") from exc
    except sqlite3.Error as exc:
        raise StorageError(f"{_describe(exc)}; nothing was written") from exc


class _Transaction:
    """``BEGIN IMMEDIATE`` … ``COMMIT`` (``ROLLBACK`` on an error), holding the memory's lock.

    The lock is released on every path: a ``BEGIN`` that fails (another process holds the file), a body that
    raises, a ``COMMIT`` that fails (disk full, read-only). sqlite3's errors leave as :class:`StorageError` (or
    :class:`ConflictError` for a broken constraint), after the rollback.
    """

    def __init__(self, db: sqlite3.Connection, lock: threading.RLock, timeout: float) -> None:
        self.db, self.lock, self.timeout = db, lock, timeout
        self.owner = False

    def __enter__(self) -> None:
        # Waiting for this process's lock is bounded like waiting for the file's: when another process holds the
        # file, queued writes fail together after about one timeout instead of one timeout each in turn.
        if not self.lock.acquire(timeout=self.timeout + 1.0):
            raise StorageError("the database is busy (another write is waiting for it); nothing was written")
        try:
            self.owner = not self.db.in_transaction
            if self.owner:
                with _storage_errors():
                    self.db.execute("BEGIN IMMEDIATE")
        except BaseException:
            self.owner = False
            self.lock.release()
            raise

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None, _: object) -> None:
        try:
            if not self.owner:
                if isinstance(value, sqlite3.Error):  # an inner block: the outer one rolls back
                    with _storage_errors():
                        raise value
                return
            if kind is None:
                try:
                    with _storage_errors():
                        self.db.execute("COMMIT")
                except BaseException:
                    self._rollback()
                    raise
                return
            self._rollback()
            if isinstance(value, sqlite3.Error):
                with _storage_errors():
                    raise value
        finally:
            self.lock.release()

    def _rollback(self) -> None:
        with contextlib.suppress(sqlite3.Error):
            if self.db.in_transaction:
                self.db.execute("ROLLBACK")


def _user(row: sqlite3.Row) -> User:
    return User(
        row["id"], row["display_name"], bool(row["consent"]), bool(row["store_frames"]), row["created"], row["learner"]
    )


def _interaction(row: sqlite3.Row) -> Interaction:
    data = dict(row)
    data["accepted"], data["executed"] = bool(data["accepted"]), bool(data["executed"])
    return Interaction(**data)
