"""Per-user memory: users, their decision models, sessions and interactions, in an SQLite file (the embedded
default) or on a PostgreSQL server shared by several service processes (``backends.py``).

Schema (SQLite's ``PRAGMA user_version`` or PostgreSQL's ``hredm_schema`` table holds its version; the backends'
migrations bring an older database up to date)::

    users(id, display_name, consent, store_frames, created, learner,    learner: paper_q or bayes (since version 2)
          answering, gesture_check)                                    answering: how they say yes or no, JSON
                                                                         (``consent.py``; since version 7)
                                                                       gesture_check: their last nod check, JSON
                                                                         or NULL (``gesture_check.py``; version 8)
                                                                       voice_check: their last voice check and
                                                                         its adaptation, JSON or NULL
                                                                         (``voice/check.py``; version 9)
    models(id, user_id, version, kind, catalog, qtable, created)        one row per version of a user's model; the
                                                                         document is a Q-table JSON (paper_q) or a
                                                                         learner state (bayes)
    sessions(id, user_id, mode, started, ended, owner, lease_until,    owner and lease: since version 4; robot
             robot, study_condition, completed)                      (a named robot it drives): since version 5;
                                                                     a study's condition: since version 6
    interactions(id, user_id, session_id, time, emotion_before, confidence_before, behavior, accepted,
                 consent_via, executed, outcome, emotion_after, reward, model_version)
    frames(id, user_id, time, jpeg)                                      only for users who asked to keep frames
    voice_takes(id, user_id, label, wav, created)                        a voice check's recordings, only where
                                                                         the caregiver asked to keep them (v. 9)
    robot_goals(id, goal_id, robot, sent)                                goals sent to a robot (its namespace)
                                                                         not seen to end, written before each is
                                                                         sent (version 9)
    robot_settings(robot, camera_topic, updated)                         a named robot's settings over the API:
                                                                         its camera's topic (version 10)
    studies, participants, answers                                       since version 6 (``hredm.studies.store``)

Each interaction and the model version it produced are committed in one transaction (SQLite: WAL journal, full
sync), so a crash or a kill loses at most the interaction in flight and never corrupts the database; on
PostgreSQL the user's row is locked for it, so two replicas writing one user's model queue up. Deleting a user deletes
all of their rows (foreign keys with ``ON DELETE CASCADE``). A user has at most one open session (``ended IS
NULL``), enforced by a unique partial index (since version 3): on a shared server, fleet-wide. A memory with an
``owner`` (a service process) holds its sessions under a lease it renews (:meth:`Memory.renew_sessions`); a new
session of a user ends their open one only if its lease ran out or it is the owner's own (a loop of this process
that died), and is refused otherwise: it is live on another replica. A named robot is driven by at most one open
session (a unique partial index, fleet-wide, since version 5).

Every database error (locked by another process, read-only, disk full, I/O) becomes one :class:`StorageError`
after the transaction that met it was rolled back; the memory's lock is never held past a failed ``BEGIN`` or
``COMMIT``, so one error never wedges the service.
"""

from __future__ import annotations

import contextlib
import logging
import secrets
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

from hredm.catalogs import Catalog
from hredm.decision.models import DecisionModel, encode_model, learner_kind, stored_table
from hredm.decision.qtable import QTable
from hredm.errors import CapacityError, ConfigError, ConflictError, NotFoundError
from hredm.interaction.consent import ConsentSettings
from hredm.interaction.gesture_check import GestureCheck
from hredm.memory.backends import SCHEMA_VERSION as SCHEMA_VERSION
from hredm.memory.backends import Backend, Transaction, open_backend
from hredm.voice.check import VoiceCheck

log = logging.getLogger(__name__)
FRAMES_PER_USER = 500  # stored frames kept per user (the oldest go first)
ROBOT_GOALS_KEPT = 16  # goals kept per robot that hredm has not seen end (the oldest go first)
ROBOT_SETTINGS_KEPT = 1000  # robots with settings of their own at most (as many as a directory tracks)


@dataclass(frozen=True)
class User:
    id: str
    display_name: str
    consent: bool
    store_frames: bool
    created: str
    learner: str = "paper_q"
    answering: ConsentSettings = field(default_factory=ConsentSettings)
    """How the user says yes or no (their consent channels and answer time)."""
    gesture_check: GestureCheck | None = None
    """How hredm read their nods, shakes and stillness in their last nod check (``None``: never checked)."""
    voice_check: VoiceCheck | None = None
    """How hredm heard their voice in their last voice check, with its adaptation (``None``: never checked)."""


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
    consent_via: (
        str  # click, switch, voice, nod, shake, timeout, unclear, stopped, simulated (paused: before 2026-12-23)
    )
    executed: bool
    outcome: (
        str  # succeeded, failed, canceled, declined, unanswered (stopped, unclear), unknown (the robot did not answer)
    )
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
    """The memory. Safe to share between threads (each backend serialises its connections).

    Args:
        target: An SQLite file (created with its folder if missing), ``":memory:"`` for a throw-away one, or a
            ``postgresql://`` URL.
        busy_timeout: Seconds to wait for another process's lock before a :class:`StorageError`.
        owner: The service process this memory serves (any unique string), or ``None`` (one-off tools: a user's
            open session is then always a conflict).
        session_lease: Seconds a session of ``owner`` stays held without a renewal.
        migrate: Create or migrate a PostgreSQL schema (``False``: tools that only read refuse a database that
            is not an up-to-date hredm one instead of writing to it).

    Raises:
        DataFileError: If the file is not an SQLite database, or the database is of a newer schema than this
            hredm knows.
        StorageError: If the database cannot be opened or migrated now (locked, read-only, full, unreachable).
    """

    def __init__(
        self,
        target: str | Path,
        busy_timeout: float = 5.0,
        *,
        owner: str | None = None,
        session_lease: float = 30.0,
        migrate: bool = True,
    ) -> None:
        if not 0.1 <= session_lease <= 86_400:  # also refuses NaN and infinity
            raise ConfigError(f"the session lease must be 0.1 to 86,400 seconds, got {session_lease}")
        self.backend: Backend = open_backend(target, busy_timeout, migrate)
        self.path = self.backend.path
        self.owner, self.session_lease = owner, session_lease

    def _transaction(self) -> contextlib.AbstractContextManager[Transaction]:
        return self.backend.transaction()

    def _rows(self, sql: str, args: tuple[Any, ...] = ()) -> list[Mapping[str, Any]]:
        return self.backend.rows(sql, args)

    @property
    def schema_version(self) -> int:
        return self.backend.schema_version

    def close(self, timeout: float = 10.0) -> None:
        """Close the database; waits at most ``timeout`` for a transaction in flight (it is rolled back if cut)."""
        self.backend.close(timeout)

    # -- users -----------------------------------------------------------------------------------------------

    def create_user(
        self,
        display_name: str,
        *,
        consent: bool = True,
        store_frames: bool = False,
        learner: str = "paper_q",
        answering: ConsentSettings | None = None,
        max_users: int | None = None,
    ) -> User:
        """A new user with a pseudonymous id (``u-`` and 10 hex digits); the display name is theirs to choose.

        Raises:
            CapacityError: If ``max_users`` users are stored already (counted in the same transaction).
        """
        name = display_name.strip()
        if not name or len(name) > 80:
            raise ConfigError(f"display name must have 1 to 80 characters, got {len(name)}")
        if any(ord(c) < 32 or ord(c) == 127 for c in name):
            raise ConfigError("display name must not contain control characters")
        learner_kind(learner)
        answering = answering or ConsentSettings()
        user = User(f"u-{secrets.token_hex(5)}", name, consent, store_frames, now(), learner, answering)
        with self._transaction() as tx:
            if max_users is not None:
                self.backend.lock_name(tx, "users")  # replicas count and insert one at a time
            if max_users is not None and tx.execute("SELECT COUNT(*) AS n FROM users").fetchone()["n"] >= max_users:
                raise CapacityError(f"{max_users} users are stored, the most this service keeps")
            tx.execute(
                "INSERT INTO users (id, display_name, consent, store_frames, created, learner, answering)"
                " VALUES (?, ?, ?, ?, ?, ?, ?)",
                (
                    user.id,
                    user.display_name,
                    user.consent,
                    user.store_frames,
                    user.created,
                    user.learner,
                    user.answering.to_json(),
                ),
            )
        return user

    def user(self, user_id: str) -> User:
        if "\x00" in user_id:  # no id has one (and PostgreSQL cannot even compare it)
            raise NotFoundError(f"no user {user_id[:40]!r}")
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
        answering: ConsentSettings | None = None,
    ) -> User:
        """Change a user's settings; a new learner starts afresh at their next session (their old models stay), a
        new way of answering counts from the next proposal."""
        self.user(user_id)
        if learner is not None:
            learner_kind(learner)
        with self._transaction() as tx:
            if answering is not None:
                tx.execute("UPDATE users SET answering = ? WHERE id = ?", (answering.to_json(), user_id))
            if learner is not None:
                tx.execute("UPDATE users SET learner = ? WHERE id = ?", (learner, user_id))
            if consent is not None:
                tx.execute("UPDATE users SET consent = ? WHERE id = ?", (consent, user_id))
            if store_frames is not None:
                tx.execute("UPDATE users SET store_frames = ? WHERE id = ?", (store_frames, user_id))
                if not store_frames:
                    tx.execute("DELETE FROM frames WHERE user_id = ?", (user_id,))
        return self.user(user_id)

    def save_gesture_check(self, user_id: str, check: GestureCheck) -> User:
        """Keep the result of the user's nod check (it replaces their last one).

        Raises:
            NotFoundError: If there is no such user (deleted while the check ran: nothing is kept).
        """
        with self._transaction() as tx:
            changed = tx.execute("UPDATE users SET gesture_check = ? WHERE id = ?", (check.to_json(), user_id))
            if changed.rowcount == 0:
                raise NotFoundError(f"no user {user_id}")
        return self.user(user_id)

    def save_voice_check(self, user_id: str, check: VoiceCheck, recordings: Sequence[tuple[str, bytes]] = ()) -> User:
        """Keep the result of the user's voice check (it replaces their last one, and any recordings kept with it),
        and ``recordings`` (label, WAV bytes) where the caregiver asked to keep them, in one transaction.

        Raises:
            NotFoundError: If there is no such user (nothing is kept).
        """
        with self._transaction() as tx:
            changed = tx.execute("UPDATE users SET voice_check = ? WHERE id = ?", (check.to_json(), user_id))
            if changed.rowcount == 0:
                raise NotFoundError(f"no user {user_id}")
            tx.execute("DELETE FROM voice_takes WHERE user_id = ?", (user_id,))
            created = now()
            for label, wav in recordings:
                tx.execute(
                    "INSERT INTO voice_takes (user_id, label, wav, created) VALUES (?, ?, ?, ?)",
                    (user_id, label, wav, created),
                )
        return self.user(user_id)

    def voice_takes(self, user_id: str) -> list[tuple[str, bytes]]:
        """The recordings kept from the user's last voice check (label, WAV bytes); empty unless asked to keep."""
        rows = self._rows("SELECT label, wav FROM voice_takes WHERE user_id = ? ORDER BY id", (user_id,))
        return [(r["label"], bytes(r["wav"])) for r in rows]

    def delete_user(self, user_id: str) -> None:
        """Delete the user and everything about them."""
        self.user(user_id)
        with self._transaction() as tx:
            tx.execute("DELETE FROM users WHERE id = ?", (user_id,))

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
        with self._transaction() as tx:
            return self._save_model(tx, user_id, model)

    def _save_model(self, tx: Transaction, user_id: str, model: DecisionModel | QTable) -> int:
        encoded = encode_model(model)
        self.backend.lock_user(tx, user_id)  # a second writer of this user's model waits, then counts on from ours
        row = tx.execute(
            "SELECT COALESCE(MAX(version), 0) AS v FROM models WHERE user_id = ? AND catalog = ?",
            (user_id, encoded.catalog),
        ).fetchone()
        version = int(row["v"]) + 1
        tx.execute(
            "INSERT INTO models (user_id, version, kind, catalog, qtable, created) VALUES (?, ?, ?, ?, ?, ?)",
            (user_id, version, encoded.kind, encoded.catalog, encoded.document, now()),
        )
        return version

    def reset_model(self, user_id: str, catalog: Catalog) -> None:
        """Forget the user's model for ``catalog`` (every version); the next session starts afresh."""
        self.user(user_id)
        with self._transaction() as tx:
            tx.execute("DELETE FROM models WHERE user_id = ? AND catalog = ?", (user_id, catalog.name))

    # -- sessions and interactions ---------------------------------------------------------------------------

    def start_session(
        self, user_id: str, mode: str, robot: str | None = None, study_condition: str | None = None
    ) -> int:
        """Open a session for the user (driving the named ``robot``, if given; running a study participant's
        ``study_condition``, if given); its id.

        Raises:
            NotFoundError: If there is no such user.
            ConflictError: If the user already has an open session (one per user, also in the database; with an
                ``owner``, one whose lease runs and that another process holds), or the robot is driven by one.
        """
        self.user(user_id)
        try:
            with self._transaction() as tx:
                self.backend.lock_user(tx, user_id)  # an interaction of the session taken over commits first
                started = now()
                if self.owner is not None:  # what a gone process or a dead loop of ours left open is ended
                    tx.execute(
                        "UPDATE sessions SET ended = ? WHERE ended IS NULL AND (lease_until IS NULL OR lease_until < ?"
                        " OR owner = ?) AND (user_id = ? OR (robot = ? AND (lease_until IS NULL OR lease_until < ?)))",
                        (started, started, self.owner, user_id, robot, started),
                    )
                if robot is not None:
                    busy = tx.execute("SELECT id FROM sessions WHERE robot = ? AND ended IS NULL", (robot,)).fetchone()
                    if busy is not None:
                        raise RobotBusyError(
                            f"robot {robot} is driven by another session ({busy['id']}); choose another"
                        )
                cursor = tx.execute(
                    "INSERT INTO sessions (user_id, mode, started, owner, lease_until, robot, study_condition)"
                    " VALUES (?, ?, ?, ?, ?, ?, ?) RETURNING id",
                    (
                        user_id,
                        mode,
                        started,
                        self.owner,
                        self._lease_end() if self.owner else None,
                        robot,
                        study_condition,
                    ),
                )
                return int(cursor.fetchone()["id"])
        except RobotBusyError:
            raise
        except ConflictError:
            if robot is not None and robot in self.robot_sessions():  # another start took the robot meanwhile
                raise RobotBusyError(f"robot {robot} is driven by another session; choose another") from None
            where = " (on another service process)" if self.owner is not None else ""
            raise ConflictError(f"user {user_id} already has an open session{where}; stop it first") from None

    def robot_sessions(self) -> dict[str, int]:
        """Named robots driven by an open session: robot → session id (fleet-wide)."""
        rows = self._rows("SELECT robot, id FROM sessions WHERE ended IS NULL AND robot IS NOT NULL")
        return {r["robot"]: int(r["id"]) for r in rows}

    # -- goals sent to robots -------------------------------------------------------------------------------

    def add_robot_goal(self, robot: str, goal_id: str) -> None:
        """Note a goal (hex id) about to be sent to ``robot`` (its namespace), until :meth:`forget_robot_goals`.
        Only the newest :data:`ROBOT_GOALS_KEPT` of a robot are kept: Nav2 runs one goal at a time (a new one
        pre-empts the one before), so an older one cannot be running."""
        with self._transaction() as tx:
            tx.execute("INSERT INTO robot_goals (goal_id, robot, sent) VALUES (?, ?, ?)", (goal_id, robot, now()))
            tx.execute(
                "DELETE FROM robot_goals WHERE robot = ? AND goal_id NOT IN "
                "(SELECT goal_id FROM robot_goals WHERE robot = ? ORDER BY id DESC LIMIT ?)",
                (robot, robot, ROBOT_GOALS_KEPT),
            )

    def robot_goals(self, robot: str) -> list[str]:
        """The goals (hex ids) hredm sent ``robot`` and has not seen end, the newest first."""
        rows = self._rows("SELECT goal_id FROM robot_goals WHERE robot = ? ORDER BY id DESC", (robot,))
        return [r["goal_id"] for r in rows]

    def forget_robot_goals(self, goal_ids: Sequence[str]) -> None:
        """These goals run no more (ended, or their cancel answered)."""
        if goal_ids:
            with self._transaction() as tx:
                marks = ", ".join("?" * len(goal_ids))
                tx.execute(f"DELETE FROM robot_goals WHERE goal_id IN ({marks})", tuple(goal_ids))

    # -- robots' settings ------------------------------------------------------------------------------------

    def robot_camera_topics(self) -> dict[str, str]:
        """The camera topic set for each named robot over the API (robots with none set are not listed)."""
        rows = self._rows("SELECT robot, camera_topic FROM robot_settings WHERE camera_topic IS NOT NULL")
        return {r["robot"]: r["camera_topic"] for r in rows}

    def set_robot_camera_topic(self, robot: str, topic: str | None) -> None:
        """Set (``None``: clear, and forget the robot's settings) the camera topic of the named robot ``robot``, for
        every later session on it.

        Raises:
            CapacityError: If :data:`ROBOT_SETTINGS_KEPT` robots have settings already (a new one is refused).
        """
        with self._transaction() as tx:
            if topic is None:
                tx.execute("DELETE FROM robot_settings WHERE robot = ?", (robot,))
                return
            tx.execute(
                "INSERT INTO robot_settings (robot, camera_topic, updated) VALUES (?, ?, ?) "
                "ON CONFLICT (robot) DO UPDATE SET camera_topic = excluded.camera_topic, updated = excluded.updated",
                (robot, topic, now()),
            )
            count = tx.execute("SELECT COUNT(*) AS n FROM robot_settings").fetchone()
            if int(count["n"]) > ROBOT_SETTINGS_KEPT:  # rolled back: nothing written
                raise CapacityError(
                    f"robot {robot}: {ROBOT_SETTINGS_KEPT} robots have settings already; clear one first"
                )

    def _lease_end(self) -> str:
        return (datetime.now(UTC) + timedelta(seconds=self.session_lease)).isoformat(timespec="milliseconds")

    def renew_sessions(self, session_ids: list[int]) -> set[int]:
        """Extend the lease of the owner's sessions; the ids still held (one missing was ended elsewhere: its
        lease ran out and another process took the user over)."""
        if self.owner is None or not session_ids:
            return set()
        marks = ", ".join("?" * len(session_ids))
        with self._transaction() as tx:
            tx.execute(
                f"UPDATE sessions SET lease_until = ? WHERE ended IS NULL AND owner = ? AND id IN ({marks})",
                (self._lease_end(), self.owner, *session_ids),
            )
        rows = self._rows(
            f"SELECT id FROM sessions WHERE ended IS NULL AND owner = ? AND id IN ({marks})", (self.owner, *session_ids)
        )
        return {int(r["id"]) for r in rows}

    def open_sessions(self) -> list[tuple[int, str]]:
        """``(session id, user id)`` of every session not ended."""
        rows = self._rows("SELECT id, user_id FROM sessions WHERE ended IS NULL")
        return [(int(r["id"]), r["user_id"]) for r in rows]

    def end_open_sessions(self, expired_only: bool = False) -> int:
        """End every open session (those a process that is gone left open), or with ``expired_only`` those whose
        lease ran out (on a database other processes use); how many there were."""
        with self._transaction() as tx:
            ended = now()
            if expired_only:
                cursor = tx.execute(
                    "UPDATE sessions SET ended = ? WHERE ended IS NULL AND (lease_until IS NULL OR lease_until < ?)",
                    (ended, ended),
                )
            else:
                cursor = tx.execute("UPDATE sessions SET ended = ? WHERE ended IS NULL", (ended,))
            return cursor.rowcount

    def end_session(self, session_id: int) -> None:
        with self._transaction() as tx:
            tx.execute("UPDATE sessions SET ended = ? WHERE id = ? AND ended IS NULL", (now(), session_id))

    def record(self, interaction: Interaction, model: DecisionModel | QTable | None = None) -> Interaction:
        """Commit an interaction and, when given, the model version it produced (a decision model, or a Q-table),
        in one transaction."""
        with self._transaction() as tx:
            if model is not None and not self._holds(tx, interaction.user_id, interaction.session_id):
                # The session was taken over (its lease ran out): the interaction happened and is logged, but its
                # model update would fork the user's model beside the one the new session is learning.
                log.warning(
                    "session %s is no longer this process's: its model update is not kept", interaction.session_id
                )
                model = None
            version = self._save_model(tx, interaction.user_id, model) if model is not None else None
            stamped = Interaction(
                **{**interaction.to_dict(), "time": interaction.time or now(), "model_version": version, "id": None}
            )
            values = stamped.to_dict()
            del values["id"]
            cursor = tx.execute(
                f"INSERT INTO interactions ({', '.join(values)}) VALUES ({', '.join('?' * len(values))}) RETURNING id",
                tuple(values.values()),
            )
            new_id = int(cursor.fetchone()["id"])
        return Interaction(**{**stamped.to_dict(), "id": new_id})

    def _holds(self, tx: Transaction, user_id: str, session_id: int | None) -> bool:
        """Whether this memory's owner still holds the session (always, without an owner or a session)."""
        if self.owner is None or session_id is None:
            return True
        self.backend.lock_user(tx, user_id)  # a takeover (start_session) of this user waits for us, or we for it
        row = tx.execute("SELECT ended, owner FROM sessions WHERE id = ?", (session_id,)).fetchone()
        return row is not None and row["ended"] is None and row["owner"] == self.owner

    def may_act(self, session_id: int | None, user_id: str) -> str | None:
        """Why the robot must not act for this session now (``None``: it may): the user is gone or withdrew
        consent (perhaps through another replica), or the session is no longer this process's (ended elsewhere,
        or its lease ran out). Read from the database just before a behavior starts.

        Raises:
            StorageError: If the database cannot say (the caller must not act then either).
        """
        rows = self._rows("SELECT consent FROM users WHERE id = ?", (user_id,))
        if not rows:
            return "the user was deleted"
        if not rows[0]["consent"]:
            return "the user withdrew their consent"
        if session_id is None:
            return None
        held = self._rows("SELECT ended, owner, lease_until FROM sessions WHERE id = ?", (session_id,))
        if not held or held[0]["ended"] is not None:
            return "the session was ended elsewhere"
        if self.owner is not None and (held[0]["owner"] != self.owner or (held[0]["lease_until"] or "") < now()):
            return "the session's lease ran out (another service process may serve the user now)"
        return None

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
        with self._transaction() as tx:
            tx.execute("INSERT INTO frames (user_id, time, jpeg) VALUES (?, ?, ?)", (user_id, now(), jpeg))
            tx.execute(
                "DELETE FROM frames WHERE user_id = ? AND id NOT IN "
                "(SELECT id FROM frames WHERE user_id = ? ORDER BY id DESC LIMIT ?)",
                (user_id, user_id, FRAMES_PER_USER),
            )
        return True

    def count(self, table: str, user_id: str | None = None) -> int:
        if table not in ("users", "models", "sessions", "interactions", "frames", "voice_takes"):
            raise ConfigError(f"unknown table {table!r}")
        if user_id is None:
            return int(self._rows(f"SELECT COUNT(*) AS n FROM {table}")[0]["n"])
        column = "id" if table == "users" else "user_id"
        return int(self._rows(f"SELECT COUNT(*) AS n FROM {table} WHERE {column} = ?", (user_id,))[0]["n"])


class RobotBusyError(ConflictError):
    """The named robot is driven by another open session."""


def _user(row: Mapping[str, Any]) -> User:
    return User(
        row["id"],
        row["display_name"],
        bool(row["consent"]),
        bool(row["store_frames"]),
        row["created"],
        row["learner"],
        ConsentSettings.from_json(row["answering"]),
        GestureCheck.from_json(row["gesture_check"]),
        VoiceCheck.from_json(row["voice_check"]),
    )


def _interaction(row: Mapping[str, Any]) -> Interaction:
    data = dict(row)
    data["accepted"], data["executed"] = bool(data["accepted"]), bool(data["executed"])
    return Interaction(**data)
