"""Consent channels of a person at the console: only the user's own channels count, a switch only within the
answer window, an unclear answer asks once more and is never a yes, the answer time is the user's and can be
extended, and every answer is recorded with its channel."""

import threading
import time

import pytest

from hredm.catalogs import load_catalog
from hredm.errors import ConfigError, ConflictError
from hredm.interaction.channels import ASK_AGAIN, ConsoleUser
from hredm.interaction.consent import ConsentSettings
from hredm.interaction.engine import Consent

BEHAVIOR = load_catalog("simulation").behaviors[0]


def asked(user: ConsoleUser, timeout: float = 5.0):
    """Ask in a thread (as the loop does); the result lands in the returned list."""
    result: list[tuple[Consent, str]] = []
    user.offer(BEHAVIOR)
    thread = threading.Thread(target=lambda: result.append(user.ask(BEHAVIOR, timeout)), daemon=True)
    thread.start()
    time.sleep(0.05)
    return result, thread


def test_settings_are_validated_with_clear_messages():
    for bad, message in [
        ({"channels": []}, "at least one consent channel"),
        ({"channels": ["telepathy"]}, "unknown consent channel 'telepathy'"),
        ({"channels": ["voice", "voice"]}, "listed twice"),
        ({"answer_seconds": 1}, "5 to 300 seconds"),
        ({"answer_seconds": "10"}, "a number of seconds"),
        ({"switch_yes": ["Space"], "switch_no": ["Space"]}, "both yes and no"),
        ({"switch_yes": ["rm -rf"]}, "unknown switch key"),
        ({"switch_yes": []}, "at least one key for yes"),
        ({"colour": "red"}, "unknown consent setting 'colour'"),
    ]:
        with pytest.raises(ConfigError, match=message):
            ConsentSettings.from_dict(bad)
    stored = ConsentSettings(channels=("voice", "switch"), answer_seconds=45, switch_no=("Escape",))
    assert ConsentSettings.from_json(stored.to_json()) == stored
    assert ConsentSettings.from_json("{}") == ConsentSettings()  # a user from before: the defaults


def test_only_the_users_own_channels_answer():
    user = ConsoleUser(settings=lambda: ConsentSettings(channels=("voice",)))
    result, thread = asked(user)
    assert not user.answer(True, "click")
    assert "does not answer by click" in user.refusal("click")
    assert not user.answer(True, "nod")
    assert user.answer(False, "voice")
    thread.join(2)
    assert result == [(Consent.DECLINED, "voice")]


def test_a_switch_press_is_yes_only_within_the_answer_window():
    user = ConsoleUser(settings=lambda: ConsentSettings(channels=("switch",), switch_no=("Escape",)))
    assert not user.press("Space", 1)  # nothing is asked: answers nothing
    result, thread = asked(user)
    assert not user.press("Space", user.proposal + 1)  # another proposal's
    assert not user.press("x", user.proposal)  # not a switch key
    assert user.press("Space", user.proposal)
    thread.join(2)
    assert result == [(Consent.ACCEPTED, "switch")]
    result, thread = asked(user)
    assert user.press("Escape", user.proposal)
    thread.join(2)
    assert result == [(Consent.DECLINED, "switch")]
    assert not user.press("Space", user.proposal or 99)  # after the answer: the window is closed


def test_an_unclear_answer_asks_once_more_then_is_a_no_never_a_yes():
    events, spoken = [], []
    user = ConsoleUser(
        settings=lambda: ConsentSettings(channels=("voice",), answer_seconds=5),
        on_event=events.append,
        speak=spoken.append,
    )
    result, thread = asked(user, timeout=5)
    assert user.unclear("voice", "heard 'guess'")
    assert spoken == [ASK_AGAIN]
    assert [e["type"] for e in events] == ["answer_time", "ask_again", "answer_time"]
    assert thread.is_alive()  # still asking
    assert user.unclear("voice", "heard 'maybe'")
    thread.join(2)
    assert result == [(Consent.DECLINED, "unclear")]
    assert not user.unclear("voice")  # nothing asked


def test_the_users_answer_time_is_honoured_and_can_be_extended():
    user = ConsoleUser(settings=lambda: ConsentSettings(answer_seconds=5), default_seconds=60)
    started = time.monotonic()
    result, thread = asked(user, timeout=60)
    thread.join(8)
    assert result == [(Consent.TIMEOUT, "timeout")]
    assert 4.8 < time.monotonic() - started < 6.5  # the user's 5 s, not the loop's 60
    result, thread = asked(user, timeout=60)
    left = user.extend(3, user.proposal)
    assert 7 < left <= 8.1
    with pytest.raises(ConflictError, match="not the one being asked"):
        user.extend(3, (user.proposal or 0) + 1)
    with pytest.raises(ConfigError, match="extension must be"):
        user.extend(-1)
    with pytest.raises(ConflictError, match="the most is 600"):
        user.extend(599)
    assert user.answer(True, "click")
    thread.join(2)
    assert result == [(Consent.ACCEPTED, "click")]
    with pytest.raises(ConflictError):
        user.extend(5)  # nothing asked


def test_without_settings_of_their_own_the_loops_timeout_counts():
    user = ConsoleUser(settings=lambda: ConsentSettings(), default_seconds=60)
    result, thread = asked(user, timeout=0.3)
    thread.join(2)
    assert result == [(Consent.TIMEOUT, "timeout")]


def test_found_by_the_hostile_review():
    # a second answer answers nothing (and says so), an answer after the answer time is refused
    user = ConsoleUser(settings=lambda: ConsentSettings(channels=("voice", "buttons"), answer_seconds=5))
    result, thread = asked(user)
    assert user.answer(True, "voice", user.proposal)
    assert not user.answer(False, "click", user.proposal)
    thread.join(2)
    assert result == [(Consent.ACCEPTED, "voice")]
    # a channel taken away while a proposal is asked stops counting at once
    result, thread = asked(user)
    user.restrict(ConsentSettings(channels=("buttons",)))
    assert not user.answer(True, "voice", user.proposal) and not user.counts("voice")
    assert "does not answer by voice" in user.refusal("voice", user.proposal)
    assert user.answer(False, "click", user.proposal)
    thread.join(2)
    assert result == [(Consent.DECLINED, "click")]
    # more time before the loop asks adds to the full answer time
    user = ConsoleUser(settings=lambda: ConsentSettings(answer_seconds=60))
    user.offer(BEHAVIOR)
    assert user.extend(30, user.proposal) == 90
    with pytest.raises(ConfigError):
        user.extend(float("nan"))


def test_an_answer_after_the_answer_time_is_refused():
    user = ConsoleUser(settings=lambda: ConsentSettings(answer_seconds=5))
    user.offer(BEHAVIOR)
    with user._cond:  # the loop's clock ran out while the answer was on its way
        user._deadline = time.monotonic() - 0.1
    assert user.refusal("click", user.proposal) == "the answer time is over"
    assert not user.answer(True, "click", user.proposal)


def test_found_by_the_second_review():
    # more time after the answer time is over does not bring the proposal back
    user = ConsoleUser(settings=lambda: ConsentSettings(answer_seconds=5))
    user.offer(BEHAVIOR)
    with user._cond:
        user._deadline = time.monotonic() - 0.1
    with pytest.raises(ConflictError, match="the answer time is over"):
        user.extend(30, user.proposal)
    # switch keys changed while a proposal is open: the switch stops counting for it (Space was yes, is no now)
    user = ConsoleUser(settings=lambda: ConsentSettings(channels=("switch",), switch_yes=("Space",)))
    result, thread = asked(user, timeout=0.5)
    user.restrict(ConsentSettings(channels=("switch",), switch_yes=("Enter",), switch_no=("Space",)))
    assert not user.press("Space", user.proposal) and not user.press("Enter", user.proposal)
    thread.join(2)
    assert result == [(Consent.TIMEOUT, "timeout")]
    # a channel removed while the next proposal's settings were being read is not brought back by them
    stored = {"now": ConsentSettings(channels=("voice", "buttons"))}
    reading = threading.Event()

    def slow_read():
        old = stored["now"]
        reading.set()
        time.sleep(0.3)  # the caregiver's change lands meanwhile
        return old

    user = ConsoleUser(settings=slow_read)
    offering = threading.Thread(target=user.offer, args=(BEHAVIOR,))
    offering.start()
    reading.wait(2)
    stored["now"] = ConsentSettings(channels=("buttons",))
    user.restrict(stored["now"])
    offering.join(2)
    assert not user.answer(True, "voice", user.proposal) and user.settings.channels == ("buttons",)
