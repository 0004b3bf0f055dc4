"""``/api/studies``: studies with volunteers, blinded. The console sees each condition by its neutral label only;
which decision model is behind a label is in the report (``hredm study report``), never in an answer here."""

from __future__ import annotations

from fastapi import APIRouter, Response

from hredm.errors import NotFoundError
from hredm.service.deps import Services, ServicesDep
from hredm.service.schemas import (
    AnswerSheet,
    NewParticipant,
    NewStudy,
    ParticipantOut,
    SessionOut,
    StepOut,
    StudyOut,
    StudySession,
    UserId,
    error_responses,
)
from hredm.studies.conditions import condition_names
from hredm.studies.store import Participant, Study

router = APIRouter(tags=["studies"], responses=error_responses(404))


def _participant(services: Services, participant: Participant) -> ParticipantOut:
    steps = services.sessions.studies.steps(participant.user_id)
    current = next((s.label for s in steps if not s.answered), None)
    running = next((sid for sid, uid in services.memory.open_sessions() if uid == participant.user_id), None)
    return ParticipantOut(
        user_id=participant.user_id,
        pseudonym=participant.pseudonym,
        number=participant.number,
        consented=participant.consented,
        steps=[StepOut(position=s.position, label=s.label, completed=s.completed, answered=s.answered) for s in steps],
        current=current,
        running_session=running,
    )


def _study(services: Services, study: Study, with_participants: bool = True) -> StudyOut:
    participants = services.sessions.studies.participants(study.id) if with_participants else []
    return StudyOut(**study.blinded(), participants=[_participant(services, p) for p in participants])


def _own(services: Services, study_id: str, user_id: str) -> Participant:
    participant = services.sessions.studies.participant(user_id)
    if participant.study_id != study_id:
        raise NotFoundError(f"no participant {user_id[:40]!r} in study {study_id[:40]!r}")
    return participant


@router.get("/studies/conditions")
def list_conditions() -> list[str]:
    """The decision models a study can compare."""
    return condition_names()


@router.get("/studies/questionnaires")
def list_questionnaires(services: ServicesDep) -> list[str]:
    """The questionnaires a study can use, by name (the shipped one first; more with ``hredm serve
    --questionnaire FILE``)."""
    return list(services.questionnaires)


@router.get("/studies")
def list_studies(services: ServicesDep) -> list[StudyOut]:
    return [_study(services, s, with_participants=False) for s in services.sessions.studies.studies()]


@router.post("/studies", status_code=201, responses=error_responses(422))
def create_study(body: NewStudy, services: ServicesDep) -> StudyOut:
    services.catalog(body.catalog)  # a shipped catalog
    questionnaire = services.questionnaire(body.questionnaire)
    study = services.sessions.studies.create(
        body.name,
        body.conditions,
        design=body.design,
        episodes=body.episodes,
        max_proposals=body.max_proposals,
        catalog=body.catalog,
        questionnaire=questionnaire,
        seed=body.seed,
    )
    return _study(services, study)


@router.get("/studies/{study_id}")
def get_study(study_id: UserId, services: ServicesDep) -> StudyOut:
    return _study(services, services.sessions.studies.study(study_id))


@router.delete("/studies/{study_id}", status_code=204, response_class=Response)
def delete_study(study_id: UserId, services: ServicesDep) -> Response:
    """The study, its participants and all their data."""
    participants = [p.user_id for p in services.sessions.studies.participants(study_id)]
    services.sessions.delete_study(study_id)
    for user_id in participants:  # and the takes of their voice checks under way
        services.voice_takes.discard(user_id)
    return Response(status_code=204)


@router.post("/studies/{study_id}/participants", status_code=201, responses=error_responses(422))
def enroll(study_id: UserId, body: NewParticipant, services: ServicesDep) -> ParticipantOut:
    participant = services.sessions.studies.enroll(
        study_id, consent=body.consent, max_users=services.settings.max_users
    )
    return _participant(services, participant)


@router.get("/studies/{study_id}/participants/{user_id}")
def get_participant(study_id: UserId, user_id: UserId, services: ServicesDep) -> ParticipantOut:
    return _participant(services, _own(services, study_id, user_id))


@router.delete("/studies/{study_id}/participants/{user_id}", status_code=204, response_class=Response)
def delete_participant(study_id: UserId, user_id: UserId, services: ServicesDep) -> Response:
    """The participant and all their data (sessions, interactions, answers); their live session stops first."""
    _own(services, study_id, user_id)
    services.sessions.delete_user(user_id)
    services.voice_takes.discard(user_id)
    return Response(status_code=204)


@router.post("/studies/{study_id}/participants/{user_id}/session", status_code=201, responses=error_responses(409))
def start_condition(study_id: UserId, user_id: UserId, body: StudySession, services: ServicesDep) -> SessionOut:
    """A session of the participant's current condition; it ends itself after the study's episodes."""
    _own(services, study_id, user_id)
    session = services.sessions.start_condition(user_id, body.mode, body.robot, body.camera, body.camera_topic)
    return SessionOut(**session.state())


@router.post("/studies/{study_id}/participants/{user_id}/answers", status_code=201, responses=error_responses(409, 422))
def answer(study_id: UserId, user_id: UserId, body: AnswerSheet, services: ServicesDep) -> ParticipantOut:
    """The questionnaire after the condition ``label``: its current one, once its episodes ran."""
    participant = _own(services, study_id, user_id)
    services.sessions.studies.answer(user_id, body.label, body.answers)
    return _participant(services, participant)
