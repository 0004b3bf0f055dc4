"""Studies with volunteers in the memory: a study, its participants, the condition each session ran and the
questionnaire answers (the tables of schema version 6, ``memory/backends.py``).

A participant is a user of the memory (``u-`` and 10 hex digits, no name: the display name is their study and
number, ``P03``), enrolled with a recorded consent; their sessions run the conditions of their order one at a
time, each for the study's episodes, and after each condition they answer the questionnaire once. Deleting a
participant deletes the user, and with it every row about them (sessions, interactions, models, answers).
Deleting a study deletes its participants the same way.

The condition names live here and in the report; the participant and the console see only the study's neutral
labels (A, B, …), which :class:`Study` maps.
"""

from __future__ import annotations

import json
import re
import secrets
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from hredm.errors import CapacityError, ConfigError, ConflictError, NotFoundError
from hredm.memory.store import Memory, now
from hredm.studies.conditions import check_conditions
from hredm.studies.design import between_group, blind_labels, within_order
from hredm.studies.questionnaire import Questionnaire, default_questionnaire, parse_questionnaire

DESIGNS = ("within", "between")
STUDY_NAME = re.compile(
    r"^\s*[^\s\x00-\x1f\x7f\u00ad\u061c\u180e\u200b-\u200f\u202a-\u202e\u2060-\u2064\u2066-\u206f\ufeff][^\x00-\x1f\x7f\u00ad\u061c\u180e\u200b-\u200f\u202a-\u202e\u2060-\u2064\u2066-\u206f\ufeff]*$"
)
"""A study's name: something visible first, no control characters, none of the format characters that make a text
read otherwise than it is (bidi overrides and isolates, zero-width ones, the soft hyphen, the byte-order mark)."""


@dataclass(frozen=True)
class Study:
    """A study as stored. ``labels``: condition → neutral label; ``conditions`` are in the order given."""

    id: str
    name: str
    design: str
    conditions: tuple[str, ...]
    labels: dict[str, str]
    episodes: int
    max_proposals: int
    catalog: str
    questionnaire: Questionnaire
    seed: int
    created: str

    def condition_of(self, label: str) -> str:
        for condition, own in self.labels.items():
            if own == label:
                return condition
        raise NotFoundError(f"study {self.id} has no condition labelled {label[:8]!r}")

    def blinded(self) -> dict[str, Any]:
        """What a participant's console may see: no condition name, labels in alphabetical order."""
        return {
            "id": self.id,
            "name": self.name,
            "design": self.design,
            "labels": sorted(self.labels.values()),
            "episodes": self.episodes,
            "max_proposals": self.max_proposals,
            "catalog": self.catalog,
            "questionnaire": self.questionnaire.to_dict(),
            "created": self.created,
        }


def pseudonym(number: int) -> str:
    """How a participant is shown: their number in the order of enrolment (``P01``)."""
    return f"P{number:02d}"


@dataclass(frozen=True)
class Participant:
    user_id: str
    study_id: str
    number: int
    conditions: tuple[str, ...]
    """The conditions in the order this participant meets them (one, in a between-subject study)."""
    consented: str

    @property
    def pseudonym(self) -> str:
        return pseudonym(self.number)


@dataclass(frozen=True)
class Step:
    """Where a participant stands in one condition of their order."""

    position: int  # 1-based
    condition: str
    label: str
    completed: bool  # a session of this condition ran all its episodes
    answered: bool


def check_questionnaire(questionnaire: Questionnaire) -> None:
    """Raises:
    ConfigError: If the questionnaire has no required scale item to compare the conditions by (``satisfaction``,
        or its first scale item: the report's).
    """
    scales = [i for i in questionnaire.items if i.scale is not None]
    primary = next((i for i in scales if i.id == "satisfaction"), scales[0] if scales else None)
    if primary is None or not primary.required:
        raise ConfigError(
            "the questionnaire needs a required scale item to compare the conditions by ('satisfaction', or its "
            "first scale item)"
        )


class StudyStore:
    """Studies in ``memory`` (either backend)."""

    def __init__(self, memory: Memory) -> None:
        self.memory = memory
        self.backend = memory.backend

    # -- studies -------------------------------------------------------------------------------------------

    def create(
        self,
        name: str,
        conditions: list[str],
        *,
        design: str = "within",
        episodes: int = 3,
        max_proposals: int = 10,
        catalog: str = "simulation",
        questionnaire: Questionnaire | None = None,
        seed: int | None = None,
    ) -> Study:
        """A new study; its seed (drawn when not given) fixes the labels, the orders and the groups.

        Raises:
            ConfigError: For an empty or over-long name, an unknown design or condition, or episodes and proposals
                out of range.
        """
        name = name.strip()
        if not 1 <= len(name) <= 80 or not STUDY_NAME.fullmatch(name):
            raise ConfigError(
                "a study's name must have 1 to 80 characters and no control or format characters (bidi, zero-width)"
            )
        if design not in DESIGNS:
            raise ConfigError(f"unknown design {design[:20]!r}; expected within or between")
        check_conditions(list(conditions))
        if not 1 <= episodes <= 50 or not 1 <= max_proposals <= 100:
            raise ConfigError(f"episodes must be 1 to 50 and proposals 1 to 100, got {episodes} and {max_proposals}")
        seed = secrets.randbelow(2**31) if seed is None else seed
        if not 0 <= seed < 2**63:
            raise ConfigError(f"the seed must be 0 to 2**63 - 1, got {seed}")
        questionnaire = questionnaire or default_questionnaire()
        check_questionnaire(questionnaire)
        study = Study(
            f"s-{secrets.token_hex(4)}",
            name,
            design,
            tuple(conditions),
            blind_labels(list(conditions), seed),
            episodes,
            max_proposals,
            catalog,
            questionnaire,
            seed,
            now(),
        )
        with self.backend.transaction() as tx:
            tx.execute(
                "INSERT INTO studies (id, name, design, conditions, labels, episodes, max_proposals, catalog,"
                " questionnaire, seed, created) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    study.id,
                    study.name,
                    study.design,
                    json.dumps(list(study.conditions)),
                    json.dumps(study.labels),
                    study.episodes,
                    study.max_proposals,
                    study.catalog,
                    json.dumps(questionnaire.to_dict()),
                    study.seed,
                    study.created,
                ),
            )
        return study

    def study(self, study_id: str) -> Study:
        rows = self.backend.rows("SELECT * FROM studies WHERE id = ?", (_clean(study_id),))
        if not rows:
            raise NotFoundError(f"no study {study_id[:40]!r}")
        return _study(rows[0])

    def studies(self) -> list[Study]:
        return [_study(r) for r in self.backend.rows("SELECT * FROM studies ORDER BY created, id")]

    def delete(self, study_id: str) -> None:
        """Delete the study with its participants and all their data."""
        self.study(study_id)
        with self.backend.transaction() as tx:
            tx.execute(
                "DELETE FROM users WHERE id IN (SELECT user_id FROM participants WHERE study_id = ?)", (study_id,)
            )
            tx.execute("DELETE FROM studies WHERE id = ?", (study_id,))

    # -- participants --------------------------------------------------------------------------------------

    def enroll(self, study_id: str, *, consent: bool, max_users: int | None = None) -> Participant:
        """A new participant with the next number, their order (within: the next row of the balanced Latin square)
        or group (between: balanced in blocks), and their consent recorded now.

        Raises:
            ConfigError: Without consent (nobody takes part without it; nothing is stored).
            CapacityError: If ``max_users`` users are stored already (a participant is a user).
        """
        if consent is not True:
            raise ConfigError("a participant takes part only after consenting; record their consent first")
        study = self.study(study_id)
        user_id = f"u-{secrets.token_hex(5)}"
        with self.backend.transaction() as tx:
            if max_users is not None:  # counted and inserted one at a time, as Memory.create_user does
                self.backend.lock_name(tx, "users")
                if tx.execute("SELECT COUNT(*) AS n FROM users").fetchone()["n"] >= max_users:
                    raise CapacityError(f"{max_users} users are stored, the most this service keeps")
            self.backend.lock_name(tx, f"study {study.id}")  # numbers are given one at a time, across replicas
            row = tx.execute("SELECT COALESCE(MAX(number), 0) AS n FROM participants WHERE study_id = ?", (study.id,))
            number = int(row.fetchone()["n"]) + 1
            if study.design == "within":
                order = within_order(number - 1, list(study.conditions), study.seed)
            else:
                order = [between_group(number - 1, list(study.conditions), study.seed)]
            consented = now()
            tx.execute(
                "INSERT INTO users (id, display_name, consent, store_frames, created, learner)"
                " VALUES (?, ?, ?, ?, ?, ?)",
                (user_id, f"{study.id} {pseudonym(number)}", True, False, consented, "paper_q"),
            )
            tx.execute(
                "INSERT INTO participants (user_id, study_id, number, conditions, consented) VALUES (?, ?, ?, ?, ?)",
                (user_id, study.id, number, json.dumps(order), consented),
            )
        return Participant(user_id, study.id, number, tuple(order), consented)

    def participant(self, user_id: str) -> Participant:
        rows = self.backend.rows("SELECT * FROM participants WHERE user_id = ?", (_clean(user_id),))
        if not rows:
            raise NotFoundError(f"no participant {user_id[:40]!r}")
        return _participant(rows[0])

    def is_participant(self, user_id: str) -> bool:
        return bool(self.backend.rows("SELECT 1 AS p FROM participants WHERE user_id = ?", (_clean(user_id),)))

    def participant_ids(self) -> set[str]:
        """The users who are participants of any study."""
        return {r["user_id"] for r in self.backend.rows("SELECT user_id FROM participants")}

    def participants(self, study_id: str) -> list[Participant]:
        self.study(study_id)
        rows = self.backend.rows("SELECT * FROM participants WHERE study_id = ? ORDER BY number", (study_id,))
        return [_participant(r) for r in rows]

    def delete_participant(self, user_id: str) -> None:
        """Delete the participant and everything about them (the user, their sessions, interactions, answers)."""
        self.participant(user_id)
        self.memory.delete_user(user_id)

    # -- progress and answers ------------------------------------------------------------------------------

    def steps(self, user_id: str) -> list[Step]:
        """The participant's conditions in their order, each completed or not and answered or not."""
        participant = self.participant(user_id)
        study = self.study(participant.study_id)
        completed = {
            r["study_condition"]
            for r in self.backend.rows(
                "SELECT study_condition FROM sessions WHERE user_id = ? AND completed IS NOT NULL", (user_id,)
            )
        }
        answered = {
            r["study_condition"]
            for r in self.backend.rows("SELECT study_condition FROM answers WHERE user_id = ?", (user_id,))
        }
        return [
            Step(i + 1, c, study.labels[c], c in completed, c in answered) for i, c in enumerate(participant.conditions)
        ]

    def current(self, user_id: str) -> Step | None:
        """The first condition of the participant's order not yet answered (``None``: they are done)."""
        return next((s for s in self.steps(user_id) if not s.answered), None)

    def complete_session(self, session_id: int) -> None:
        """Mark a session as having run all its condition's episodes."""
        with self.backend.transaction() as tx:
            tx.execute("UPDATE sessions SET completed = ? WHERE id = ? AND completed IS NULL", (now(), session_id))

    def answer(self, user_id: str, label: str, answers: Mapping[str, Any]) -> dict[str, int | str]:
        """Store the participant's answers for the condition labelled ``label``: it must be their current one, its
        session must have run all its episodes, and it is answered once.

        Raises:
            ConfigError: If an answer is wrong for the questionnaire (nothing is stored).
            ConflictError: If ``label`` is not the condition to answer now.
        """
        participant = self.participant(user_id)
        study = self.study(participant.study_id)
        step = self.current(user_id)
        if step is None:
            raise ConflictError(f"participant {participant.pseudonym} answered every condition already")
        if label != step.label:
            raise ConflictError(f"the condition to answer now is {step.label}, not {label[:8]!r}")
        if not step.completed:
            raise ConflictError(f"condition {step.label} has not run all its {study.episodes} episodes yet")
        clean = study.questionnaire.validate(dict(answers))
        try:
            with self.backend.transaction() as tx:
                tx.execute(
                    "INSERT INTO answers (user_id, study_condition, answers, created) VALUES (?, ?, ?, ?)",
                    (user_id, step.condition, json.dumps(clean), now()),
                )
        except ConflictError:  # answered a moment ago (another tab, another replica), or the participant deleted
            if not self.is_participant(user_id):
                raise NotFoundError(f"no participant {user_id[:40]!r}") from None
            raise ConflictError(f"condition {step.label} was answered already") from None
        return clean

    def answers(self, study_id: str) -> list[dict[str, Any]]:
        """Every answer sheet of the study: participant, number, condition, position, answers, time."""
        rows = self.backend.rows(
            "SELECT a.user_id, p.number, p.conditions, a.study_condition, a.answers, a.created FROM answers a"
            " JOIN participants p ON p.user_id = a.user_id WHERE p.study_id = ? ORDER BY p.number, a.id",
            (_clean(study_id),),
        )
        return [
            {
                "participant": pseudonym(int(r["number"])),
                "user_id": r["user_id"],
                "condition": r["study_condition"],
                "position": json.loads(r["conditions"]).index(r["study_condition"]) + 1,
                "answers": json.loads(r["answers"]),
                "time": r["created"],
            }
            for r in rows
        ]

    def session_logs(self, study_id: str) -> list[dict[str, Any]]:
        """Per session of the study's participants: participant, condition, whether it completed, and its
        interactions in order (behavior, accepted, emotion before and after)."""
        sessions = self.backend.rows(
            "SELECT s.id, s.user_id, s.study_condition, s.completed, p.number FROM sessions s"
            " JOIN participants p ON p.user_id = s.user_id WHERE p.study_id = ? AND s.study_condition IS NOT NULL"
            " ORDER BY p.number, s.id",
            (_clean(study_id),),
        )
        out = []
        for s in sessions:
            rows = self.backend.rows(
                "SELECT emotion_before, behavior, accepted, consent_via, emotion_after FROM interactions"
                " WHERE session_id = ?"
                " ORDER BY time, id",
                (s["id"],),
            )
            out.append(
                {
                    "participant": pseudonym(int(s["number"])),
                    "session": int(s["id"]),
                    "condition": s["study_condition"],
                    "completed": s["completed"] is not None,
                    "interactions": [
                        {**dict(r), "accepted": bool(r["accepted"])}
                        for r in rows  # 0/1 in SQLite
                    ],
                }
            )
        return out


def _clean(text: str) -> str:
    if "\x00" in text:  # no id has one (and PostgreSQL cannot even compare it)
        raise NotFoundError(f"no such id {text[:40]!r}")
    return text


def _study(row: Mapping[str, Any]) -> Study:
    return Study(
        row["id"],
        row["name"],
        row["design"],
        tuple(json.loads(row["conditions"])),
        json.loads(row["labels"]),
        int(row["episodes"]),
        int(row["max_proposals"]),
        row["catalog"],
        parse_questionnaire(json.loads(row["questionnaire"]), f"questionnaire of study {row['id']}"),
        int(row["seed"]),
        row["created"],
    )


def _participant(row: Mapping[str, Any]) -> Participant:
    return Participant(
        row["user_id"], row["study_id"], int(row["number"]), tuple(json.loads(row["conditions"])), row["consented"]
    )
