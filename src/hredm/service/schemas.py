"""What goes in and out of the service: strict request models (one per command, shared by REST and the WebSocket)
and typed responses, so that the OpenAPI document describes every answer.

Requests are strict: a field of the wrong JSON type is a 422, never coerced. Above all, a consent is a yes only
when ``accept`` is the JSON literal ``true``: ``"true"``, ``"false"``, ``"no"``, ``1`` and ``null`` are refused.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import Path
from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    JsonValue,
    StrictBool,
    StrictInt,
    TypeAdapter,
    field_validator,
)

from hredm.decision.models import LEARNERS
from hredm.emotions import Emotion, emotion_names
from hredm.errors import ConfigError, ConflictError
from hredm.interaction.consent import ANSWER_SECONDS, DEFAULT_CHANNELS, KEY, MAX_EXTENSION, ConsentSettings
from hredm.interaction.gesture_check import SECONDS
from hredm.studies.conditions import condition_names
from hredm.studies.store import STUDY_NAME


def _known_learner(name: str) -> str:
    if name not in LEARNERS:
        raise ValueError(f"unknown learner {name!r}; expected one of {', '.join(LEARNERS)}")
    return name


def _learner_schema(schema: dict[str, Any]) -> None:
    schema["enum"] = list(LEARNERS)


Learner = Annotated[str, AfterValidator(_known_learner), Field(json_schema_extra=_learner_schema)]


def _known_condition(name: str) -> str:
    if name not in condition_names():
        raise ValueError(f"unknown condition {name!r}; expected one of {', '.join(condition_names())}")
    return name


def _condition_schema(schema: dict[str, Any]) -> None:
    schema["enum"] = condition_names()


Condition = Annotated[str, AfterValidator(_known_condition), Field(json_schema_extra=_condition_schema)]
"""A study condition's name (:func:`~hredm.studies.conditions.condition_names`)."""
"""A registered learner's name (:data:`~hredm.decision.models.LEARNERS`)."""
EMOTION_NAMES: list[JsonValue] = list(emotion_names())


def _integral(value: Any) -> Any:
    """JSON Schema's integers include ``3.0``: take a float with no fractional part as the integer it is (a string
    or a boolean stays refused by the strict check after this)."""
    return int(value) if isinstance(value, float) and value.is_integer() else value


JsonInt = Annotated[StrictInt, BeforeValidator(_integral)]


def _number(value: Any) -> Any:
    """A JSON number (an integer or a float), never a string or a boolean."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError("expected a number")
    return float(value)


JsonNumber = Annotated[float, BeforeValidator(_number)]
SwitchKey = Annotated[str, Field(min_length=1, max_length=12, pattern=KEY.pattern)]


UserId = Annotated[str, Path(min_length=1, max_length=40)]
ROBOT_NAME = r"^[A-Za-z](?:_?[A-Za-z0-9])*_?$"
"""A named robot: a ROS 2 name token (its namespace, ``hredm/robots/<name>``)."""
RobotName = Annotated[str, Path(max_length=40, pattern=ROBOT_NAME, description="A named robot of the fleet.")]


class Strict(BaseModel):
    """No extra fields, no coercion between JSON types."""

    model_config = ConfigDict(extra="forbid", strict=True)


# -- requests --------------------------------------------------------------------------------------------------


Channel = Literal["nod", "voice", "switch", "buttons"]


def _answer_seconds(value: Any) -> Any:
    if value is None:
        return None
    seconds = _number(value)
    if not ANSWER_SECONDS[0] <= seconds <= ANSWER_SECONDS[1]:
        raise ValueError(f"must be {ANSWER_SECONDS[0]:g} to {ANSWER_SECONDS[1]:g} seconds")
    return seconds


def _answer_seconds_schema(schema: dict[str, Any]) -> None:
    schema.clear()  # pydantic cannot say a range inside a union: written out
    low, high = ANSWER_SECONDS
    schema["anyOf"] = [{"type": "number", "minimum": low, "maximum": high}, {"type": "null"}]


AnswerSeconds = Annotated[float | None, BeforeValidator(_answer_seconds)]
UNIQUE: dict[str, JsonValue] = {"uniqueItems": True}


def _default_channels() -> list[Channel]:
    return [c for c in ("nod", "voice", "switch", "buttons") if c in DEFAULT_CHANNELS]


class Answering(Strict):
    """How the user says yes or no (``interaction/consent.py``): their channels, answer time and switch keys."""

    channels: list[Channel] = Field(
        default_factory=_default_channels, min_length=1, max_length=4, json_schema_extra=UNIQUE
    )
    answer_seconds: AnswerSeconds = Field(None, json_schema_extra=_answer_seconds_schema)
    """Seconds to answer; ``None``: the service's default."""
    switch_yes: list[SwitchKey] = Field(
        default_factory=lambda: ["Space", "Enter"], min_length=1, max_length=4, json_schema_extra=UNIQUE
    )
    switch_no: list[SwitchKey] = Field(default_factory=list, max_length=4, json_schema_extra=UNIQUE)

    @field_validator("channels", "switch_yes", "switch_no")
    @classmethod
    def _unique(cls, items: list[str]) -> list[str]:
        if len(set(items)) != len(items):
            raise ValueError("an item is listed twice")
        return items

    def settings(self) -> ConsentSettings:
        """As the memory keeps them.

        Raises:
            ConflictError: For settings that contradict each other (a key both yes and no), which a schema cannot
                say: a valid request that cannot be carried out.
        """
        return _consistent(self.model_dump())

    def merged(self, current: ConsentSettings) -> ConsentSettings:
        """``current`` with only the settings this request gave changed (the rest stay as they were).

        Raises:
            ConflictError: If the result contradicts itself (a new no key that is one of the stored yes keys).
        """
        return _consistent({**current.to_dict(), **self.model_dump(exclude_unset=True)})


def _consistent(data: dict[str, Any]) -> ConsentSettings:
    try:
        return ConsentSettings.from_dict(data)
    except ConfigError as exc:
        raise ConflictError(str(exc)) from None


class NewUser(Strict):
    display_name: str = Field(min_length=1, max_length=80, pattern=r"^\s*[^\s\x00-\x1f\x7f][^\x00-\x1f\x7f]*$")
    consent: StrictBool = True
    store_frames: StrictBool = False
    learner: Learner = "paper_q"
    answering: Answering | None = None


class UserChange(Strict):
    consent: StrictBool | None = None
    store_frames: StrictBool | None = None
    learner: Learner | None = None
    answering: Answering | None = None


CameraSource = Annotated[
    Literal["browser", "robot"],
    Field(
        description="Where a camera session's frames come from: the console's browser (over the WebSocket), or the "
        "robot's own camera on the bus (the service must run with --robot-camera).",
    ),
]
CameraTopic = Annotated[
    str | None,
    Field(
        max_length=200,
        pattern=r"^[A-Za-z](?:_?[A-Za-z0-9])*_?(?:/[A-Za-z](?:_?[A-Za-z0-9])*_?)*$",
        description="The robot's camera topic in its namespace (camera: robot); default: the service's for that "
        "robot, else camera/image_raw/compressed. A name ending in compressed is a sensor_msgs/CompressedImage, any "
        "other a sensor_msgs/Image.",
    ),
]


class NewSession(Strict):
    user_id: str = Field(min_length=1, max_length=40)
    mode: Literal["simulation", "camera"] = "simulation"
    catalog: str | None = Field(None, min_length=1, max_length=40)
    robot: str | None = Field(
        None,
        max_length=40,
        pattern=ROBOT_NAME,
        description="A named robot of the fleet (GET /api/robots); without it a free one is chosen.",
    )
    camera: CameraSource = "browser"
    camera_topic: CameraTopic = None


# What a study's name may not hold: control characters, and the format characters that make a text read otherwise
# than it is (bidi overrides and isolates, zero-width ones, the soft hyphen, the byte-order mark). The store refuses
# the same (``STUDY_NAME``), so a name the schema allows is never refused.
STUDY_NAME_PATTERN = STUDY_NAME.pattern
MAX_JSON_SEED = 2**53 - 1
"""The largest study seed over the API: a larger integer written as a JSON number (as a fuzzer or a browser may
write it, 9.223372036854776e18) is rounded before it arrives."""


class NewStudy(Strict):
    name: str = Field(min_length=1, max_length=80, pattern=STUDY_NAME_PATTERN)
    conditions: list[Condition] = Field(
        min_length=1,
        max_length=6,
        json_schema_extra={"uniqueItems": True},
        description="Decision models to compare (GET /api/studies/conditions), each once.",
    )
    design: Literal["within", "between"] = "within"
    episodes: JsonInt = Field(3, ge=1, le=50, description="Episodes per condition, each until happy.")
    max_proposals: JsonInt = Field(10, ge=1, le=100, description="Proposals at most per episode.")
    catalog: str = Field("simulation", min_length=1, max_length=40)
    questionnaire: str | None = Field(
        None,
        min_length=1,
        max_length=80,
        description="A questionnaire the service knows by name (GET /api/studies/questionnaires); default: hredm's.",
    )
    seed: JsonInt | None = Field(
        None,
        ge=0,
        le=MAX_JSON_SEED,
        description="0 to 2**53 - 1: the whole numbers a JSON number (and the browser) holds exactly.",
        json_schema_extra={"anyOf": [{"type": "integer", "minimum": 0, "maximum": MAX_JSON_SEED}, {"type": "null"}]},
    )

    @field_validator("conditions")
    @classmethod
    def _distinct(cls, conditions: list[str]) -> list[str]:
        if len(set(conditions)) != len(conditions):
            raise ValueError("conditions must be distinct")
        return conditions


def _consented(consent: bool) -> bool:
    if consent is not True:
        raise ValueError("a participant takes part only after consenting; record their consent first")
    return consent


def _true_schema(schema: dict[str, Any]) -> None:
    schema["const"] = True


class NewParticipant(Strict):
    consent: Annotated[StrictBool, AfterValidator(_consented), Field(json_schema_extra=_true_schema)] = Field(
        description="The participant's informed consent: only the JSON literal true enrols."
    )


class StudySession(Strict):
    mode: Literal["simulation", "camera"] = "simulation"
    robot: str | None = Field(None, max_length=40, pattern=ROBOT_NAME)
    camera: CameraSource = "browser"
    camera_topic: CameraTopic = None


class AnswerSheet(Strict):
    label: str = Field(min_length=1, max_length=2, description="The neutral label of the condition answered.")
    answers: dict[str, JsonValue] = Field(max_length=100)


class EmotionCommand(Strict):
    """The user's emotion, entered by hand (simulation mode, or the console's buttons): one of the five or an
    alias (listed in the schema)."""

    type: Literal["emotion"] = "emotion"
    emotion: str = Field(min_length=1, max_length=20, json_schema_extra={"enum": EMOTION_NAMES})

    @field_validator("emotion")
    @classmethod
    def _known(cls, name: str) -> str:
        try:
            Emotion.parse(name)
        except ConfigError as exc:
            raise ValueError(str(exc)) from None  # a 422 that names the five
        return name


class ConsentCommand(Strict):
    """The answer to one proposal, named by the ``id`` of its ``proposal`` event: only the JSON literal ``true``
    accepts, and an answer naming another proposal (an earlier one, or a guess) answers nothing."""

    type: Literal["consent"] = "consent"
    accept: StrictBool
    proposal: JsonInt = Field(ge=1)


class GestureCheckCommand(Strict):
    """Start a nod check in a camera session: the user keeps still, nods five times, shakes five times; each phase's
    length in seconds (defaults 10, 20, 20)."""

    still_seconds: JsonNumber = Field(SECONDS["still"], ge=2, le=120)
    nod_seconds: JsonNumber = Field(SECONDS["nod"], ge=2, le=120)
    shake_seconds: JsonNumber = Field(SECONDS["shake"], ge=2, le=120)


class VoiceCheckCommand(Strict):
    """Run the user's voice check on their pending takes; ``keep_recordings``: also keep the takes' WAV files with
    the user (by default only the verdict and the adaptation are kept)."""

    keep_recordings: StrictBool = False


class VoiceTakesOut(BaseModel):
    """A user's pending voice-check takes (held in the service's memory until the check runs)."""

    user_id: str
    takes: dict[str, int] = Field(description="Takes per label: yes, no, other.")
    total: int
    max_takes: int = Field(description="The most takes one check holds.")
    min_takes: int = Field(description="The fewest yes takes, and no takes, a check needs.")
    ready: bool = Field(description="Enough yes and no takes to run the check.")


class VoiceCheckOut(BaseModel):
    """What a voice check heard (``voice/check.py``), as kept with the user."""

    takes: dict[str, int] = Field(description="Takes per label.")
    heard: dict[str, dict[str, int]] = Field(
        description="Per label, at the population's setting: takes heard as yes, no, unclear and ignored."
    )
    yes_threshold: float | None = Field(description="The user's adapted yes threshold (null: the population's).")
    adapted: dict[str, dict[str, int]] | None = Field(
        description="Per label, leave-one-out at the adapted threshold (null without an adaptation)."
    )
    reasons: list[str] = Field(description="Why voice should not be the user's only channel (empty: it can be).")
    only_channel: bool = Field(description="Every yes heard and no false yes, leave-one-out included.")
    kept_recordings: bool
    checked: str


class GestureCheckOut(BaseModel):
    phases: list[dict[str, Any]] = Field(description="The check's phases in order: phase, seconds, instruction.")


class SwitchCommand(Strict):
    """A switch press (the user's ``switch`` channel): their yes key is yes, their no key no, and only within the
    answer window of the proposal it names; a press outside it answers nothing."""

    type: Literal["switch"] = "switch"
    key: SwitchKey
    proposal: JsonInt = Field(ge=1)


class ExtendCommand(Strict):
    """More time to answer the proposal named (the user or a caregiver asked for it)."""

    type: Literal["extend"] = "extend"
    seconds: JsonNumber = Field(30.0, gt=0, le=MAX_EXTENSION)
    proposal: JsonInt = Field(ge=1)


class ControlCommand(Strict):
    type: Literal["control"] = "control"
    action: Literal["pause", "resume", "stop"]


AnyCommand = EmotionCommand | ConsentCommand | SwitchCommand | ExtendCommand | ControlCommand
Command = Annotated[AnyCommand, Field(discriminator="type")]
COMMANDS: TypeAdapter[AnyCommand] = TypeAdapter(Command)
COMMAND_TYPES = ("emotion", "consent", "switch", "extend", "control")


# -- responses -------------------------------------------------------------------------------------------------


class ErrorOut(BaseModel):
    detail: str | list[dict[str, Any]]


class Health(BaseModel):
    status: Literal["ok"]
    version: str
    schema_version: int


class UserOut(BaseModel):
    id: str
    display_name: str
    consent: bool
    store_frames: bool
    created: str
    learner: str
    answering: AnsweringOut
    gesture_check: dict[str, Any] | None = Field(
        None, description="How hredm read their nods, shakes and stillness in their last nod check (none yet: null)."
    )
    voice_check: dict[str, Any] | None = Field(
        None,
        description="How hredm heard their voice in their last voice check, with its adaptation (none yet: null).",
    )

    @classmethod
    def of(cls, user: Any) -> UserOut:
        """A memory's :class:`~hredm.memory.store.User` as the API shows it."""
        nods = user.gesture_check.to_dict() if user.gesture_check is not None else None
        voice = user.voice_check.to_dict() if user.voice_check is not None else None
        answering = AnsweringOut(**user.answering.to_dict())
        return cls(**{**vars(user), "answering": answering, "gesture_check": nods, "voice_check": voice})


class AnsweringOut(BaseModel):
    channels: list[str]
    answer_seconds: float | None
    switch_yes: list[str]
    switch_no: list[str]


class BehaviorOut(BaseModel):
    id: str
    name: str
    proposal: str
    execution: list[dict[str, Any]]


class CatalogOut(BaseModel):
    name: str
    description: str
    source: str
    behaviors: list[BehaviorOut]


class ModelOut(BaseModel):
    user_id: str
    catalog: str
    learner: str
    version: int
    emotions: list[str]
    behaviors: list[str]
    values: list[list[float]]


class InteractionOut(BaseModel):
    id: int | None
    user_id: str
    session_id: int | None
    time: str
    emotion_before: str
    confidence_before: float
    behavior: str
    accepted: bool
    consent_via: str
    executed: bool
    outcome: str
    emotion_after: str | None
    reward: float | None
    model_version: int | None


class PoseOut(BaseModel):
    x: float
    y: float
    yaw: float


class HouseOut(BaseModel):
    width: float
    height: float
    origin: list[float]
    places: dict[str, dict[str, float]]


class SessionOut(BaseModel):
    id: int
    user_id: str
    catalog: str
    mode: str
    state: Literal["running", "paused", "stopping", "stopped", "failed"] = Field(
        description="stopping: stopped, and the robot has not answered the cancel of its goal yet (still retried)."
    )
    asking: str | None
    proposal: int | None = None
    proposal_text: str | None = Field(None, description="The open proposal as the user hears it.")
    robot: dict[str, Any]
    robot_name: str | None = None
    failure: str | None = None
    study: dict[str, Any] | None = Field(None, description="A study session: its neutral label and progress.")
    answering: AnsweringOut | None = Field(None, description="How the session's user says yes or no.")
    seconds_left: float | None = Field(
        None, description="While a proposal is asked: seconds until silence is a no (while paused: what it has left)."
    )
    note: str | None = Field(None, description="Of a pause: why the open proposal was not paused (answered first).")
    checking: bool = Field(False, description="A nod check is under way (no proposal is made meanwhile).")
    camera: dict[str, Any] | None = Field(
        None,
        description="A camera session's frames: source browser or robot; for the robot's camera its topic, state "
        "(waiting, live, silent, bad), frames received, processed, dropped while perception lagged, and bad frames "
        "by reason.",
    )


class StepOut(BaseModel):
    position: int
    label: str
    completed: bool
    answered: bool


class ParticipantOut(BaseModel):
    """A participant as the console sees them: their conditions by neutral label only."""

    user_id: str
    pseudonym: str
    number: int
    consented: str
    steps: list[StepOut]
    current: str | None = Field(description="The label of the condition to run or answer next; null when done.")
    running_session: int | None = Field(
        None, description="The participant's session that is open now (stop it to run the condition again)."
    )


class StudyOut(BaseModel):
    """A study as the console sees it: labels, never which condition is which (that is in the report only)."""

    id: str
    name: str
    design: str
    labels: list[str]
    episodes: int
    max_proposals: int
    catalog: str
    questionnaire: dict[str, Any]
    created: str
    participants: list[ParticipantOut] = []


class RobotOut(BaseModel):
    name: str
    online: bool
    session_id: int | None = None
    camera_topic: str = Field(
        description="The topic a camera session on it takes (camera: robot) unless it asks for another: the one set "
        "for it (PUT /api/robots/{name}/camera), else the service's (--robot-camera-topic), else "
        "camera/image_raw/compressed."
    )
    camera_topic_set: bool = Field(description="Whether camera_topic was set for this robot over the API.")


class RobotCamera(Strict):
    """A named robot's camera: the topic its camera sessions take by default (``null``: the service's again)."""

    topic: CameraTopic


class TicketOut(BaseModel):
    """A single-use ticket that opens the session's WebSocket (``?ticket=``) within ``expires_in`` seconds."""

    ticket: str
    expires_in: float


def error_responses(*codes: int) -> dict[int | str, dict[str, Any]]:
    """OpenAPI entries for error answers, all with :class:`ErrorOut` bodies."""
    text = {
        400: "A body that cannot be parsed (not UTF-8 JSON)",
        401: "Missing or wrong bearer token",
        404: "No such user, session, catalog or model",
        409: "Conflicts with the current state",
        413: "Request body too large",
        415: "A body of another media type than the one documented",
        422: "Invalid request",
        429: "Too many failed authentications",
        503: "Storage or robot unavailable, or the service is at capacity",
    }
    return {code: {"model": ErrorOut, "description": text[code]} for code in codes}
