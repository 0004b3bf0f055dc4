import dataclasses
import shutil

import pytest

from hredm.catalogs import Behavior, load_catalog
from hredm.errors import DataFileError
from hredm.execution.episode import simulate_behavior
from hredm.execution.house import load_house
from hredm.execution.robot import SimulatedRobot
from hredm.execution.skills import Executor, Fetch, KeepDistance, Navigate, check_catalog, parse_execution
from hredm.execution.speech import EspeakSpeaker, LogSpeaker
from hredm.execution.tasks import TaskResult


@pytest.fixture(scope="module")
def house():
    return load_house()


@pytest.mark.parametrize("catalog_name", ["simulation", "real"])
def test_every_shipped_behavior_runs_to_success_from_home(house, catalog_name):
    catalog = load_catalog(catalog_name)
    skills = check_catalog(catalog, house)
    for behavior in catalog.behaviors:
        robot = SimulatedRobot(house.map, house.place("home").pose)
        outcome = Executor.for_simulated(robot, LogSpeaker(), house).execute(behavior, skills[behavior.id])
        assert outcome.result is TaskResult.SUCCEEDED, (behavior.id, outcome.reason)
        if outcome.place is not None and any(isinstance(s, Navigate) for s in skills[behavior.id]):
            assert robot.pose.distance(house.place(outcome.place).pose) <= robot.config.goal_tolerance


def test_each_simulation_activity_goes_to_its_own_place(house):
    catalog = load_catalog("simulation")
    places = {b: skills[0].place for b, skills in check_catalog(catalog, house).items()}
    assert len(set(places.values())) == 7
    assert places["eating"] == "dining_table" and places["cleaning_personal_hygiene"] == "bathroom"


def test_fetching_water_goes_to_the_kitchen_and_hands_it_over(house):
    catalog = load_catalog("real")
    skills = check_catalog(catalog, house)["drinking_water"]
    assert skills == [Fetch("water", "kitchen", "user_seat")]
    speaker = LogSpeaker()
    episode = simulate_behavior(house, catalog, "drinking_water", speaker, record=False)
    assert episode.outcome.succeeded
    assert speaker.spoken == ["Would you like some water?", "Here is your water."]
    seat = house.place("user_seat").pose
    assert episode.robot.pose.distance(seat) == pytest.approx(0.7, abs=0.12)
    assert min(abs(x - 1.3) + abs(y - 3.2) for x, y in episode.robot.trail) < 0.2  # it passed the kitchen


def test_staying_away_keeps_the_distance(house):
    catalog = load_catalog("real")
    assert KeepDistance("user_seat", 2.5) in check_catalog(catalog, house)["staying_away_temporarily"]
    episode = simulate_behavior(
        house, catalog, "staying_away_temporarily", LogSpeaker(), start="user_seat", record=False
    )
    assert episode.outcome.succeeded
    assert episode.robot.pose.distance(house.place("user_seat").pose) == pytest.approx(2.5, abs=0.12)
    assert episode.outcome.seconds >= 30  # it waited


def test_a_failed_skill_stops_the_sequence_and_says_why(house):
    behavior = Behavior("x", "X", "Shall I?", [{"navigate": "kitchen"}, {"speak": "done"}])
    robot = SimulatedRobot(house.map, house.place("home").pose)
    robot.config = dataclasses.replace(robot.config, timeout_factor=0.0, max_speed=0.01)
    speaker = LogSpeaker()
    outcome = Executor.for_simulated(robot, speaker, house).execute(behavior, parse_execution(behavior))
    assert outcome.result is TaskResult.FAILED
    assert outcome.reason.startswith("navigate to kitchen: timeout")
    assert speaker.spoken == [] and len(outcome.steps) == 1


@pytest.mark.parametrize(
    ("execution", "message"),
    [
        (None, "expected a list of skills"),
        ([{"fly": "moon"}], "unknown skill 'fly'"),
        ([{"navigate": "a", "speak": "b"}], "expected one skill as a one-key mapping"),
        ([{"wait": -3}], "malformed 'wait' skill"),
        ([{"fetch": {"item": "tea"}}], "malformed 'fetch' skill"),
        ([{"speak": ""}], "malformed 'speak' skill"),
    ],
)
def test_malformed_executions_name_the_behavior_and_field(execution, message):
    behavior = Behavior("tea", "Tea", "Tea?", execution)
    with pytest.raises(DataFileError, match=f"behavior 'tea': field 'execution.*{message}"):
        parse_execution(behavior)


def test_a_catalog_naming_a_place_the_house_lacks_is_refused(tmp_path, house):
    path = tmp_path / "mine.yaml"
    path.write_text(
        "name: mine\nbehaviors:\n"
        "  - {id: tea, name: Tea, proposal: 'Tea?', execution: [{navigate: kitchen}]}\n"
        "  - {id: garden, name: Garden, proposal: 'Garden?', execution: [{navigate: garden}]}\n"
    )
    with pytest.raises(DataFileError, match="mine.yaml: behavior 'garden': unknown place 'garden'; the house has home"):
        check_catalog(load_catalog(path), house)


def test_log_speaker_keeps_what_it_said():
    speaker = LogSpeaker()
    speaker.speak("Would you like some water?")
    assert speaker.spoken == ["Would you like some water?"]


@pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng is not installed")
def test_espeak_ng_speaks_into_a_wav_file(tmp_path):
    speaker = EspeakSpeaker(wav_dir=tmp_path)
    speaker.speak("Would you like some water? --help; rm -rf /")
    wav = tmp_path / "speech-1.wav"
    assert wav.read_bytes()[:4] == b"RIFF" and wav.stat().st_size > 10_000  # about a second of speech


def test_a_missing_speech_program_is_logged_not_raised(tmp_path, caplog):
    speaker = EspeakSpeaker(executable=str(tmp_path / "no-espeak"))
    speaker.speak("Hello")
    assert speaker.spoken == ["Hello"]
    assert "espeak-ng failed" in caplog.text
