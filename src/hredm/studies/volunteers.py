"""Simulated volunteers through the service's own API: the path real participants take, driven by a program.

:func:`hredm.service.local.local_service` runs the service in this process on a loopback port (its memory in a
given file); :func:`run_volunteers` creates a study over REST, enrols each volunteer with their consent, runs each
of their conditions as a study session over its WebSocket (the volunteer enters emotions, answers proposals and
reacts to the robot's behaviors as a :class:`~hredm.decision.users.UserModel` says, the way
:class:`~hredm.interaction.channels.SimulatedUser` does in the engine), and posts their questionnaire after each
condition. The volunteer sees what a participant's console sees: labels, never a condition's name.

Their answers are a model, not people: the satisfaction item is :func:`hredm.interaction.study.rate` of the
proposals per episode until happy (the paper's dissatisfied volunteer complained of how long it took), and each
Godspeed item is that rating plus seeded noise (SD 0.7), rounded into 1-5. The report's figures then say how the
decision models compare under that assumption.
"""

from __future__ import annotations

import json
import urllib.error
import urllib.request
from typing import Any

import numpy as np

from hredm.catalogs import load_catalog
from hredm.emotions import EMOTIONS, GOAL, Emotion
from hredm.errors import ConfigError, HredmError
from hredm.interaction.study import rate, volunteer_model
from hredm.studies.questionnaire import parse_questionnaire


class Client:
    """The service's REST API and session sockets, as a console uses them (stdlib HTTP, ``websockets``)."""

    def __init__(self, base: str, token: str) -> None:
        self.base, self.token = base.rstrip("/"), token

    def call(self, method: str, path: str, body: Any = None) -> Any:
        data = None if body is None else json.dumps(body).encode()
        request = urllib.request.Request(f"{self.base}{path}", data=data, method=method)
        request.add_header("Authorization", f"Bearer {self.token}")
        request.add_header("Content-Type", "application/json")
        try:
            with urllib.request.urlopen(request, timeout=30) as response:
                text = response.read().decode()
        except urllib.error.HTTPError as exc:
            detail = exc.read().decode()[:300]
            raise HredmError(f"{method} {path}: {exc.code} {detail}") from None
        return json.loads(text) if text else None

    def socket(self, session_id: int) -> Any:
        from websockets.sync.client import connect

        ticket = self.call("POST", f"/api/sessions/{session_id}/ticket")["ticket"]
        return connect(f"ws{self.base[4:]}/api/sessions/{session_id}/ws?ticket={ticket}", open_timeout=10)


def run_volunteers(
    client: Client,
    conditions: list[str],
    volunteers: int = 10,
    episodes: int = 5,
    max_proposals: int = 20,
    seed: int = 0,
    design: str = "within",
    questionnaire: str | None = None,
) -> str:
    """A study of ``conditions`` with simulated volunteers through the API (the questionnaire the service knows by
    that name, or its default); the study's id. Scale items get the rating model's answers, free-text ones none."""
    if volunteers < 1:
        raise ConfigError(f"a study needs at least one volunteer, got {volunteers}")
    study = client.call(
        "POST",
        "/api/studies",
        {
            "name": f"simulated volunteers (seed {seed})",
            "conditions": conditions,
            "design": design,
            "episodes": episodes,
            "max_proposals": max_proposals,
            "seed": seed,
            **({"questionnaire": questionnaire} if questionnaire is not None else {}),
        },
    )
    catalog = load_catalog(study["catalog"])
    sheet = parse_questionnaire(study["questionnaire"])
    scales = [i.id for i in sheet.items if i.scale is not None]
    if not scales:
        raise ConfigError("the questionnaire has no scale item for the simulated volunteers to rate")
    primary = "satisfaction" if "satisfaction" in scales else scales[0]  # as the report reads it
    for v in range(volunteers):
        person = volunteer_model(catalog, seed * 1000 + v)
        rng = np.random.default_rng([seed, v, 2])
        participant = client.call("POST", f"/api/studies/{study['id']}/participants", {"consent": True})
        base = f"/api/studies/{study['id']}/participants/{participant['user_id']}"
        for step in participant["steps"]:
            session = client.call("POST", f"{base}/session", {"mode": "simulation"})
            counts = _run_condition(client, session["id"], person, catalog, rng, max_proposals)
            score = rate(float(np.mean(counts)))
            answers: dict[str, Any] = {}
            for item in sheet.items:
                if item.scale is None:
                    if item.required:
                        answers[item.id] = "(a simulated volunteer)"
                    continue
                low, high = item.scale
                noisy = score if item.id == primary else score + rng.normal(0, 0.7)
                answers[item.id] = int(np.clip(round(low + (noisy - 1) * (high - low) / 4), low, high))
            client.call("POST", f"{base}/answers", {"label": step["label"], "answers": answers})
    return str(study["id"])


def _run_condition(
    client: Client, session_id: int, person: Any, catalog: Any, rng: np.random.Generator, max_proposals: int
) -> list[int]:
    """:func:`_drive`, with the socket's own failures (a timeout, a closed connection) as hredm's."""
    from websockets.exceptions import WebSocketException

    try:
        return _drive(client, session_id, person, catalog, rng, max_proposals)
    except (TimeoutError, OSError, WebSocketException) as exc:
        raise HredmError(f"session {session_id}: the service's socket failed ({type(exc).__name__}: {exc})") from exc


def _drive(
    client: Client, session_id: int, person: Any, catalog: Any, rng: np.random.Generator, max_proposals: int
) -> list[int]:
    """One study session: the volunteer's proposals per episode until the session says the condition is done."""
    transitions, acceptance = person.transition_matrix(catalog), person.acceptance(catalog)
    moods = [e for e in EMOTIONS if e is not GOAL]
    emotion = moods[int(rng.integers(len(moods)))]
    counts, proposals = [], 0
    with client.socket(session_id) as ws:

        def send(message: dict[str, Any]) -> None:
            ws.send(json.dumps(message))

        send({"type": "emotion", "emotion": emotion.label})
        while True:
            event = json.loads(ws.recv(timeout=60))
            kind = event["type"]
            if kind == "proposal":
                p = acceptance[emotion, catalog.index(event["behavior"])]
                send({"type": "consent", "accept": bool(rng.random() < p), "proposal": event["id"]})
            elif kind == "outcome":
                if event.get("result") == "succeeded":
                    p = transitions[emotion, catalog.index(event["behavior"])]
                    emotion = Emotion(int(rng.choice(len(EMOTIONS), p=p)))
                send({"type": "emotion", "emotion": emotion.label})
            elif kind == "interaction":
                proposals += 1
                if event["emotion_after"] == GOAL.label or proposals >= max_proposals:
                    counts.append(proposals)
                    proposals = 0
                    if emotion is GOAL:  # a new episode starts from another mood
                        emotion = moods[int(rng.integers(len(moods)))]
                send({"type": "emotion", "emotion": emotion.label})
            elif kind == "condition_done":
                return counts
            elif kind == "error" or (kind == "state" and event.get("state") in ("failed", "ended")):
                raise HredmError(f"session {session_id} ended early: {event}")
