"""The loop with scripted users: accept, decline, timeout, no face, pause, stop."""

import threading
import time

import numpy as np
import pytest

from hredm.catalogs import load_catalog
from hredm.decision.qtable import QTable
from hredm.decision.users import get_user
from hredm.emotions import Emotion
from hredm.errors import ConflictError
from hredm.execution.house import load_house
from hredm.execution.skills import ExecutionOutcome, TaskResult
from hredm.execution.speech import LogSpeaker
from hredm.interaction.channels import ConsoleUser, SimulatedUser
from hredm.interaction.consent import ConsentSettings
from hredm.interaction.engine import Consent, InteractionEngine, LoopConfig, Reading
from hredm.interaction.robots import HouseRobot
from hredm.memory.store import Memory

CATALOG = load_catalog("simulation")
HOUSE = load_house()


class ScriptedUser:
    """Readings and answers from lists; ``executed`` remembers what the robot did."""

    def __init__(self, readings, answers):
        self.readings, self.answers, self.done, self.asked = list(readings), list(answers), [], []

    def observe(self, timeout):
        return self.readings.pop(0) if self.readings else Reading(None, 0.0, "no face")

    def ask(self, behavior, timeout):
        self.asked.append(behavior.id)
        return self.answers.pop(0)

    def executed(self, behavior):
        self.done.append(behavior.id)


class SpyRobot(HouseRobot):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.calls = []

    def execute(self, behavior, stop):
        self.calls.append(behavior.id)
        return super().execute(behavior, stop)


@pytest.fixture
def memory(tmp_path):
    store = Memory(tmp_path / "m.db")
    yield store
    store.close()


def engine_for(memory, channel, robot=None, table=None, **config):
    user = memory.create_user("Ann")
    if table is not None:
        memory.save_model(user.id, table)
    events = []
    engine = InteractionEngine(
        memory,
        user.id,
        CATALOG,
        channel,
        robot or SpyRobot(HOUSE, CATALOG, LogSpeaker()),
        LogSpeaker(),
        config=LoopConfig(**config),
        rng=np.random.default_rng(0),
        on_event=events.append,
    )
    return engine, events


def preferring(behavior, emotion=Emotion.ANGER):
    values = np.zeros((5, len(CATALOG)))
    values[emotion, CATALOG.index(behavior)] = 1.0
    return QTable.from_array(CATALOG, values)


def sure(emotion):
    return Reading(emotion, 0.95)


def test_an_accepted_proposal_is_executed_rewarded_and_learned(memory):
    user = ScriptedUser([sure(Emotion.ANGER), sure(Emotion.HAPPINESS)], [(Consent.ACCEPTED, "click")])
    engine, events = engine_for(memory, user, table=preferring("cleaning_personal_hygiene"))
    q_before = engine.model.agent.q.copy()
    record = engine.step()
    assert record.accepted and record.executed and record.outcome == "succeeded"
    assert record.behavior == "cleaning_personal_hygiene" and engine.robot.calls == ["cleaning_personal_hygiene"]
    assert record.emotion_after == "happiness" and record.reward == 1.0
    a = CATALOG.index("cleaning_personal_hygiene")
    assert engine.model.agent.q[Emotion.ANGER, a] == pytest.approx(q_before[0, a] + 0.1 * (1.0 - q_before[0, a]))
    stored = memory.interactions(engine.user_id)
    assert [i.id for i in stored] == [record.id] and memory.model(engine.user_id, CATALOG)[1] == 2
    kinds = [e["type"] for e in events]
    assert kinds.index("proposal") < kinds.index("consent") < kinds.index("outcome") < kinds.index("interaction")
    assert engine.robot.robot.pose.distance(HOUSE.place("bathroom").pose) < 0.15  # it drove there


def test_a_declined_proposal_is_never_executed_and_not_proposed_again_at_once(memory):
    readings = [sure(Emotion.ANGER)] * 3
    answers = [(Consent.DECLINED, "shake"), (Consent.DECLINED, "click"), (Consent.TIMEOUT, "timeout")]
    user = ScriptedUser(readings, answers)
    engine, _ = engine_for(memory, user, table=preferring("cleaning_personal_hygiene"))
    records = [engine.step() for _ in range(3)]
    assert engine.robot.calls == [] and user.done == []
    assert [r.outcome for r in records] == ["declined"] * 3
    assert [r.consent_via for r in records] == ["shake", "click", "timeout"]
    assert all(not r.accepted and not r.executed for r in records)
    # a declined behavior is not proposed again at once in the same state
    assert user.asked[0] != user.asked[1] and user.asked[1] != user.asked[2]
    assert records[0].reward == -1.0  # the anger stayed: eq. (5)
    assert engine.model.agent.q[Emotion.ANGER, CATALOG.index("cleaning_personal_hygiene")] < 1.0


def test_no_face_or_low_confidence_waits_and_never_acts(memory):
    user = ScriptedUser([Reading(None, 0.0, "no face"), Reading(None, 0.3, "low confidence")], [])
    engine, events = engine_for(memory, user)
    assert engine.step() is None and engine.step() is None
    assert engine.robot.calls == [] and user.asked == [] and memory.count("interactions") == 0
    assert [e["reason"] for e in events if e["type"] == "waiting"] == ["no face", "low confidence"]


def test_a_happy_user_gets_no_proposal(memory):
    user = ScriptedUser([sure(Emotion.HAPPINESS)] * 3, [])
    engine, events = engine_for(memory, user)
    assert [engine.step() for _ in range(3)] == [None] * 3 and user.asked == []
    assert [e["type"] for e in events].count("goal") == 1  # said once while the user stays happy


def step_until_asked(engine, channel, emotion):
    """One step of ``engine`` in a thread, shown ``emotion``, until it asks; its results list and the thread."""
    results = []
    worker = threading.Thread(target=lambda: results.append(engine.step()))
    worker.start()
    channel.set_emotion(emotion)
    while channel.asking is None:
        time.sleep(0.01)
    return results, worker


def test_pause_holds_the_loop_until_resumed(memory):
    channel = ConsoleUser()
    engine, _ = engine_for(memory, channel, consent_timeout=5, observe_timeout=5)
    engine.pause()
    results = []
    worker = threading.Thread(target=lambda: results.append(engine.step()))
    worker.start()
    channel.set_emotion(Emotion.SADNESS)
    time.sleep(0.3)
    assert channel.asking is None and results == []  # paused: nothing proposed
    engine.resume()
    deadline = time.monotonic() + 5
    while channel.asking is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert channel.asking is not None
    channel.answer(False, "click")
    worker.join(5)
    assert results[0].outcome == "declined" and engine.robot.calls == []


def test_stop_cancels_the_robot_mid_task(memory):
    channel = ConsoleUser()
    robot = SpyRobot(HOUSE, CATALOG, LogSpeaker(), speedup=5.0)  # slow enough to be stopped on the way
    engine, _ = engine_for(
        memory,
        channel,
        robot=robot,
        table=preferring("rehabilitation", Emotion.SADNESS),
        consent_timeout=5,
        observe_timeout=5,
    )
    results, worker = step_until_asked(engine, channel, Emotion.SADNESS)
    channel.answer(True, "nod")
    time.sleep(0.4)
    engine.stop()
    channel.close()
    worker.join(5)
    assert results[0].outcome == "canceled" and results[0].consent_via == "nod"
    assert robot.robot.pose.distance(HOUSE.place("rehabilitation_area").pose) > 1.0
    assert engine.step() is None  # stopped: nothing more


def test_a_user_without_consent_is_not_served(memory):
    user = memory.create_user("Ann", consent=False)
    with pytest.raises(ConflictError, match="has not consented to be served"):
        InteractionEngine(
            memory, user.id, CATALOG, ScriptedUser([], []), SpyRobot(HOUSE, CATALOG, LogSpeaker()), LogSpeaker()
        )


def test_the_model_is_remembered_across_sessions(memory):
    user = ScriptedUser([sure(Emotion.ANGER), sure(Emotion.HAPPINESS)], [(Consent.ACCEPTED, "click")])
    engine, _ = engine_for(memory, user)
    engine.step()
    engine.close()
    again = InteractionEngine(memory, engine.user_id, CATALOG, user, engine.robot, LogSpeaker())
    assert np.array_equal(again.model.agent.q, engine.model.agent.q)


def test_a_simulated_user_learns_to_be_served(memory):
    rng = np.random.default_rng(1)
    user = SimulatedUser(get_user("paper-sim"), CATALOG, rng)
    engine, _ = engine_for(memory, user)
    episodes = [engine.run(40) for _ in range(30)]
    assert all(e[-1].emotion_after == "happiness" for e in episodes)
    late = [len(e) for e in episodes[-10:]]
    early = [len(e) for e in episodes[:10]]
    assert np.mean(late) < np.mean(early)
    assert memory.count("interactions") == sum(len(e) for e in episodes)


def test_anger_after_is_recorded_as_anger(memory):
    # Emotion.ANGER is 0: a truthiness test once recorded it as "no emotion seen".
    user = ScriptedUser([sure(Emotion.SADNESS), sure(Emotion.ANGER)], [(Consent.ACCEPTED, "click")])
    engine, events = engine_for(memory, user)
    record = engine.step()
    assert record.emotion_after == "anger" and record.reward == -1.0
    assert [e["emotion"] for e in events if e["type"] == "observation"] == ["sadness", "anger"]


def test_a_bayes_user_is_served_and_remembered(memory):
    user = memory.create_user("Bo", learner="bayes")
    channel = ScriptedUser([sure(Emotion.ANGER), sure(Emotion.HAPPINESS)], [(Consent.ACCEPTED, "nod")])
    engine = InteractionEngine(
        memory,
        user.id,
        CATALOG,
        channel,
        SpyRobot(HOUSE, CATALOG, LogSpeaker()),
        LogSpeaker(),
        rng=np.random.default_rng(0),
    )
    record = engine.step()
    assert engine.model.kind == "bayes" and record.model_version == 1
    stored = memory.stored_model(user.id, CATALOG)
    assert stored.kind == "bayes"
    engine.close()  # one open session per user: the next one starts after this one ended
    again = InteractionEngine(memory, user.id, CATALOG, channel, engine.robot, LogSpeaker())
    assert np.allclose(again.model.learner.beliefs(), engine.model.learner.beliefs())
    assert int(np.argmax(again.model.learner.beliefs(Emotion.ANGER))) == CATALOG.index(record.behavior)


def test_an_answer_right_after_the_proposal_is_shown_is_not_lost():
    channel = ConsoleUser()
    behavior = CATALOG.behaviors[0]
    channel.offer(behavior)  # the proposal event goes out now; a fast click may beat ask()
    assert channel.answer(True, "click")
    assert channel.ask(behavior, timeout=1.0) == (Consent.ACCEPTED, "click")
    assert not channel.answer(True, "click")  # nothing is being asked any more


class FailingRobot:
    def execute(self, behavior, stop):
        return ExecutionOutcome(behavior.id, None, TaskResult.FAILED, "the arm is blocked")


def test_after_a_failed_behavior_a_reading_from_before_it_is_not_taken_for_the_reaction(memory):
    channel = ConsoleUser()
    robot = FailingRobot()
    engine, _ = engine_for(memory, channel, robot=robot, consent_timeout=5, observe_timeout=5, after_timeout=0.3)
    results, worker = step_until_asked(engine, channel, Emotion.SADNESS)
    channel.set_emotion(Emotion.HAPPINESS)  # a camera reading while the proposal is open, before the robot acts
    channel.answer(True, "click", channel.proposal)
    worker.join(5)
    assert results[0].outcome == "failed" and results[0].emotion_after is None  # not the stale "happiness"


def test_an_entered_emotion_is_not_undone_by_the_next_camera_frame():
    # The console's browser test: a confident camera reading happiness every frame replaced the caregiver's
    # "sadness" before the loop saw it, so the robot never proposed.
    channel = ConsoleUser()
    channel.push_reading(Reading(Emotion.HAPPINESS, 0.95))
    channel.set_emotion(Emotion.SADNESS)
    channel.push_reading(Reading(Emotion.HAPPINESS, 0.95))  # the next frame
    assert channel.observe(0.1) == Reading(Emotion.SADNESS, 1.0, "entered")
    channel.push_reading(Reading(Emotion.HAPPINESS, 0.95))  # once seen, the camera speaks again
    assert channel.observe(0.1).emotion is Emotion.HAPPINESS
    channel.set_emotion(Emotion.SADNESS)
    channel.set_emotion(Emotion.ANGER)  # a second click replaces the first
    assert channel.observe(0.1).emotion is Emotion.ANGER


def events_for(channel):
    """A console user whose events are kept (ask again, answer time, dropped answers)."""
    events = []
    channel._on_event = events.append
    return events


def test_a_paused_proposal_takes_no_answer_and_its_clock_stands_still(memory):
    channel = ConsoleUser(default_seconds=1.0)
    dropped = events_for(channel)
    engine, _ = engine_for(memory, channel, consent_timeout=1.0, observe_timeout=5, after_timeout=0.2)
    before = engine.table().values.copy()
    results, worker = step_until_asked(engine, channel, Emotion.SADNESS)
    proposal = channel.proposal
    assert engine.pause() is None
    assert not channel.answer(True, "click", proposal)  # a click, a key, a switch press: nothing
    assert channel.refusal("click", proposal) == "the session is paused: answers count again when it resumes"
    assert not channel.answer(True, "nod")  # a nod is heard and dropped, and the console is told
    assert [e["via"] for e in dropped if e["type"] == "dropped"] == ["nod"]
    assert not channel.unclear("voice")
    with pytest.raises(ConflictError, match="paused"):
        channel.extend(30, proposal)
    time.sleep(1.5)  # past the answer time: a paused proposal does not time out
    assert results == [] and channel.asking is not None and memory.count("interactions") == 0
    assert np.array_equal(engine.table().values, before)  # nothing learned while paused
    engine.resume()
    assert channel.seconds_left() >= 9.5  # its remaining time again, at least 10 s
    assert channel.answer(True, "click", proposal)  # and a real yes after the pause counts
    worker.join(10)
    assert results[0].accepted and results[0].consent_via == "click" and engine.robot.calls


def test_an_answer_before_the_pause_wins_and_the_pause_says_so(memory):
    channel = ConsoleUser()
    engine, events = engine_for(memory, channel, consent_timeout=5, observe_timeout=5)
    results, worker = step_until_asked(engine, channel, Emotion.SADNESS)
    with channel._cond:  # the answer and the pause racing: the answer taken first
        assert channel.answer(False, "click", channel.proposal)
        note = engine.pause()
    assert note == "the proposal was answered before the pause: its answer stands"
    worker.join(5)
    assert results[0].consent_via == "click" and results[0].outcome == "declined"
    assert [e.get("note") for e in events if e["type"] == "state"] == [note]


def test_a_proposal_stopped_while_paused_is_recorded_as_stopped_and_not_learned(memory):
    channel = ConsoleUser()
    engine, _ = engine_for(memory, channel, consent_timeout=5, observe_timeout=5)
    before = engine.table().values.copy()
    results, worker = step_until_asked(engine, channel, Emotion.SADNESS)
    engine.pause()
    engine.stop()
    channel.close()
    worker.join(5)
    record = results[0]
    assert (record.consent_via, record.accepted, record.reward, record.model_version) == ("stopped", False, None, None)
    assert record.outcome == "unanswered" and engine.robot.calls == []
    assert np.array_equal(engine.table().values, before)


def test_a_proposal_ending_on_unclear_answers_is_recorded_as_unclear_and_not_learned(memory):
    channel = ConsoleUser(settings=lambda: ConsentSettings(channels=("voice", "buttons")))
    engine, _ = engine_for(memory, channel, consent_timeout=5, observe_timeout=5)
    before = engine.table().values.copy()
    results, worker = step_until_asked(engine, channel, Emotion.SADNESS)
    assert channel.unclear("voice", "guess") and channel.unclear("voice", "maybe")
    worker.join(5)
    record = results[0]
    assert (record.consent_via, record.accepted, record.reward, record.outcome) == (
        "unclear",
        False,
        None,
        "unanswered",
    )
    assert np.array_equal(engine.table().values, before) and engine.robot.calls == []


def test_a_second_pause_keeps_the_clock_as_it_stood_and_a_stopped_engine_stays_stopped(memory):
    channel = ConsoleUser()
    engine, events = engine_for(memory, channel, consent_timeout=30, observe_timeout=5)
    _results, worker = step_until_asked(engine, channel, Emotion.SADNESS)
    time.sleep(0.1)
    engine.pause()
    held = channel.seconds_left()
    time.sleep(0.6)
    engine.pause()  # found by the second review: each pause took the time paused from the clock
    assert channel.seconds_left() == held
    engine.stop()
    channel.close()
    worker.join(5)
    engine.resume()  # after a stop: nothing, and no state event says it runs
    assert engine.stopped.is_set() and [e["state"] for e in events if e["type"] == "state"][-1] == "stopped"


def test_a_pause_while_the_robot_carries_out_an_accepted_behavior_says_so(memory):
    channel = ConsoleUser()
    robot = SpyRobot(HOUSE, CATALOG, LogSpeaker(), speedup=5.0)
    engine, _ = engine_for(memory, channel, robot=robot, consent_timeout=5, observe_timeout=5, after_timeout=0.2)
    _results, worker = step_until_asked(engine, channel, Emotion.SADNESS)
    assert channel.answer(True, "click", channel.proposal)
    while not robot.calls:
        time.sleep(0.01)
    assert engine.pause() == "the robot carries out a behavior the user accepted before the pause: Stop stops it"
    engine.stop()
    channel.close()
    worker.join(10)
