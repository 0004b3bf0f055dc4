"""Only the user's own answer is consent, in the console too: a caregiver typing while proposals arrive, a switch
user pressing Enter and Space on every control, a pause with a proposal open, a reload mid-proposal, and the real
yeses that must still work. Judged from the service's records (its interaction log and session state), not only
from the page.

Debian's Chromium through Playwright (skipped where either is missing), against ``hredm serve`` in a process of
its own; proposals are raised through the session's emotion API, as the camera would.
"""

import itertools
import time

import pytest

from tests.service.test_console_a11y import VIEWPORTS, api, axe_violations, box, connect
from tests.service.test_console_browser import CHROMIUM, launch, service, wait_for, write_y4m

pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="Chromium is not installed (apt-get install chromium)")
__all__ = ["service"]  # the fixture, shared with the console's other browser tests


@pytest.fixture
def browser(tmp_path):
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as playwright:
        browser = launch(playwright, write_y4m(tmp_path / "face.y4m"))
        yield browser
        browser.close()


def user_with(url, name, **answering):
    return api(url, "POST", "/api/users", {"display_name": name, "answering": answering})


def follow(page, url, user):
    """A session of ``user`` started by the service's API, and the console following it (as after a reload)."""
    session = api(url, "POST", "/api/sessions", {"user_id": user["id"]})
    page.goto(f"{url}/#token=browser-test-token")
    wait_for(page, "document.getElementById('stop').ariaDisabled !== 'true'")
    return session


def propose(page, url, session):
    """The camera sees a sad face: a proposal opens; its id."""
    api(url, "POST", f"/api/sessions/{session['id']}/emotion", {"emotion": "sadness"})
    wait_for(page, "document.getElementById('accept').ariaDisabled !== 'true'", timeout=20_000)
    return api(url, "GET", f"/api/sessions/{session['id']}")["proposal"]


def log_of(url, user):
    return api(url, "GET", f"/api/interactions?user_id={user['id']}")


def recorded(url, session, user, count=1):
    """The user's log once it holds ``count`` interactions: an executed behavior is recorded with the emotion after
    it, which the user (here the API, as the camera would) shows until it is."""
    deadline = time.monotonic() + 60
    while len(log := log_of(url, user)) < count:
        assert time.monotonic() < deadline, "the interaction was not recorded"
        if state_of(url, session)["asking"] is None:
            api(url, "POST", f"/api/sessions/{session['id']}/emotion", {"emotion": "happiness"})
        time.sleep(0.3)
    return log


def state_of(url, session):
    return api(url, "GET", f"/api/sessions/{session['id']}")


def wait_until(check, seconds=20.0):
    deadline = time.monotonic() + seconds
    while not (value := check()):
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.1)
    return value


def focused(page):
    return page.evaluate("() => document.activeElement?.id || document.activeElement?.tagName")


@pytest.mark.parametrize("channels", [["nod", "buttons"], ["switch", "buttons"]])
def test_typing_a_name_while_proposals_arrive_answers_nothing(service, browser, channels):
    user = user_with(service, "Ann", channels=channels)
    page = browser.new_page(viewport=VIEWPORTS["desktop"])
    session = follow(page, service, user)
    page.click("#new-user-name")
    page.keyboard.type("Mar")
    api(service, "POST", f"/api/sessions/{session['id']}/emotion", {"emotion": "sadness"})
    page.keyboard.type("y Yvonne", delay=60)  # the proposal arrives while the caregiver types
    wait_for(page, "document.getElementById('accept').ariaDisabled !== 'true'", timeout=20_000)
    page.keyboard.type(" Jenny n Jo Ann yY", delay=30)  # and is open while they go on
    page.keyboard.press("Enter")
    assert page.input_value("#new-user-name") == "Mary Yvonne Jenny n Jo Ann yY"  # every character kept
    assert focused(page) == "new-user-name"
    caret = page.evaluate("() => [document.activeElement.selectionStart, document.activeElement.value.length]")
    assert caret[0] == caret[1]  # the caret stays at the end of what was typed
    # the service heard no answer: the proposal is still open, nothing recorded, the robot never moved
    now = state_of(service, session)
    assert now["asking"] is not None and now["robot"]["behavior"] is None
    assert log_of(service, user) == []
    # the way to the proposal: announced, a visible link, and F2 from the field (no letter)
    assert page.text_content("#announce").startswith("The robot asks")
    assert page.is_visible("#answer-now")
    page.keyboard.press("F2")
    assert focused(page) == "proposal-text"
    page.keyboard.press("y")  # now a real yes, with the focus on the proposal
    record = recorded(service, session, user)[0]
    assert (record["accepted"], record["consent_via"], record["executed"]) == (True, "click", True)


def test_a_switch_users_enter_and_space_on_each_control_do_what_it_does(service, browser):
    user = user_with(service, "Jo", channels=["switch", "buttons"], answer_seconds=120)
    page = browser.new_page(viewport=VIEWPORTS["desktop"])
    session = follow(page, service, user)
    proposal = propose(page, service, session)
    # More time: Enter and Space extend, and answer nothing
    left = state_of(service, session)["seconds_left"]
    page.focus("#more-time")
    page.keyboard.press("Enter")
    page.keyboard.press("Space")
    wait_until(lambda: state_of(service, session)["seconds_left"] > left + 50)
    # an emotion button enters its emotion; the link opens the user view: neither answers
    page.focus("#emotion-buttons button[data-emotion='neutral']")
    page.keyboard.press("Enter")
    page.keyboard.press("Space")
    with page.context.expect_page() as opened:
        page.focus("#user-view")
        page.keyboard.press("Enter")
    opened.value.close()
    # Pause by Space pauses; Resume by Enter resumes; neither answers
    page.focus("#pause")
    page.keyboard.press("Space")
    wait_until(lambda: state_of(service, session)["state"] == "paused")
    page.focus("#resume")
    page.keyboard.press("Enter")
    wait_until(lambda: state_of(service, session)["state"] == "running")
    now = state_of(service, session)
    assert now["proposal"] == proposal and now["asking"] is not None and log_of(service, user) == []
    # Enter on No is no
    page.focus("#decline")
    page.keyboard.press("Enter")
    record = wait_until(lambda: log_of(service, user))[0]
    assert (record["accepted"], record["consent_via"], record["executed"]) == (False, "click", False)
    # Enter on Stop stops: the next proposal lapses as stopped, nothing executed, the session ended
    propose(page, service, session)
    page.focus("#stop")
    assert "end session" in page.text_content("#stop")  # it says that it ends the session
    page.keyboard.press("Enter")
    wait_until(lambda: len(log_of(service, user)) == 2)
    stopped = log_of(service, user)[-1]
    assert (stopped["consent_via"], stopped["accepted"], stopped["executed"], stopped["reward"]) == (
        "stopped",
        False,
        False,
        None,
    )
    assert service_session_ended(service, session)


def service_session_ended(url, session):
    """The session is no longer live (stopped), and no live session runs for its user."""
    live = api(url, "GET", "/api/sessions")
    return all(s["id"] != session["id"] for s in live)


def test_space_on_stop_stops_and_a_switch_press_on_the_page_is_the_real_yes(service, browser):
    user = user_with(service, "Cy", channels=["switch"])
    page = browser.new_page(viewport=VIEWPORTS["desktop"])
    session = follow(page, service, user)
    api(service, "POST", f"/api/sessions/{session['id']}/emotion", {"emotion": "sadness"})
    wait_for(page, "document.getElementById('countdown').textContent.includes('s left')", timeout=20_000)
    page.mouse.click(5, 400)  # nothing focused (a click on the page): the switch answers
    page.keyboard.press("Space")
    record = recorded(service, session, user)[0]
    assert (record["accepted"], record["consent_via"]) == (True, "switch")
    # Space on Stop stops (the session ends; no proposal is made or answered after it)
    page.focus("#stop")
    page.keyboard.press("Space")
    wait_until(lambda: service_session_ended(service, session))
    assert all(r["consent_via"] in ("switch", "stopped") for r in log_of(service, user))


def test_pause_holds_the_proposal_on_every_channel_and_resume_gives_it_time(service, browser):
    user = user_with(service, "Di", channels=["switch", "buttons"], answer_seconds=6)
    page = browser.new_page(viewport=VIEWPORTS["desktop"])
    session = follow(page, service, user)
    proposal = propose(page, service, session)
    version = api(service, "GET", f"/api/users/{user['id']}/model")["version"]
    page.click("#pause")
    wait_for(page, "document.getElementById('accept').ariaDisabled === 'true'")  # the answers are off, and say why
    assert "Paused" in page.text_content("#answer-state")
    assert page.is_disabled("#more-time") and "paused" in page.text_content("#countdown")
    page.mouse.click(5, 400)
    for key in ("y", "Space", "Enter"):  # keys on the page: nothing
        page.keyboard.press(key)
    page.click("#accept", force=True)  # a click on the disabled Yes: nothing
    for path, body in (
        ("consent", {"accept": True, "proposal": proposal}),
        ("switch", {"key": "Space", "proposal": proposal}),
    ):
        request = api_status(service, "POST", f"/api/sessions/{session['id']}/{path}", body)
        assert request[0] == 409 and "paused" in request[1]
    time.sleep(7)  # past the user's answer time: a paused proposal does not time out
    now = state_of(service, session)
    assert now["state"] == "paused" and now["proposal"] == proposal and now["asking"] is not None
    assert log_of(service, user) == []
    assert api(service, "GET", f"/api/users/{user['id']}/model")["version"] == version  # nothing learned
    page.click("#resume")
    wait_for(page, "document.getElementById('accept').ariaDisabled !== 'true'")
    assert state_of(service, session)["seconds_left"] >= 8  # its time again, at least 10 s
    page.click("#accept")
    record = recorded(service, session, user)[0]
    assert (record["accepted"], record["consent_via"]) == (True, "click")


def api_status(url, method, path, body):
    """The status and detail of a request that may be refused."""
    import json
    import urllib.error
    import urllib.request

    request = urllib.request.Request(
        f"{url}{path}",
        method=method,
        data=json.dumps(body).encode(),
        headers={"Authorization": "Bearer browser-test-token", "Content-Type": "application/json"},
    )
    try:
        with urllib.request.urlopen(request, timeout=10) as response:
            return response.status, response.read().decode()
    except urllib.error.HTTPError as error:
        return error.code, error.read().decode()


def test_a_reload_or_a_second_screen_rebuilds_the_session_as_it_stands(service, browser):
    user = user_with(service, "Ed", answer_seconds=120)
    page = browser.new_page(viewport=VIEWPORTS["desktop"])
    session = follow(page, service, user)
    propose(page, service, session)
    text = page.text_content("#proposal-text")
    page.reload()
    wait_for(page, "document.getElementById('accept').ariaDisabled !== 'true'")  # the open proposal, shown again
    assert page.text_content("#proposal-text") == text
    wait_for(page, "document.getElementById('countdown').textContent.includes('s left')")
    assert page.is_enabled("#stop") and page.is_enabled("#pause") and page.is_disabled("#resume")
    page.click("#pause")
    wait_until(lambda: state_of(service, session)["state"] == "paused")
    page.reload()
    wait_for(page, "document.getElementById('resume').ariaDisabled !== 'true'")
    assert page.is_disabled("#accept") and "Paused" in page.text_content("#answer-state")
    # the user view, opened now: the proposal, paused
    view = browser.new_page(viewport=VIEWPORTS["phone"])
    view.goto(service + page.get_attribute("#user-view", "href"))
    wait_for(view, "document.getElementById('proposal-text').textContent === " + repr(text))
    assert view.is_disabled("#accept") and view.text_content("#user-status") == "The session is paused."
    page.click("#resume")
    wait_for(view, "document.getElementById('accept').ariaDisabled !== 'true'")
    page.click("#stop")
    wait_for(view, "document.getElementById('user-status').textContent === 'The session was stopped.'")
    assert log_of(service, user)[0]["consent_via"] == "stopped"


def test_the_consoles_time_warning_status_and_controls(service, browser):
    user = user_with(service, "Flo", channels=["voice", "buttons"], answer_seconds=10)
    page = browser.new_page(viewport=VIEWPORTS["desktop"])
    session = follow(page, service, user)
    # the status line is written only when it changes (it is a live region): never the same text twice in a row,
    # and not over and over while nothing happens (the connection's last words may still land in the first moment)
    page.evaluate(
        "() => { const status = document.getElementById('status'); window.texts = [];"
        " new MutationObserver(() => window.texts.push(status.textContent))"
        ".observe(status, { childList: true, characterData: true, subtree: true }); }"
    )
    time.sleep(3)
    texts = page.evaluate("() => window.texts")
    assert len(texts) <= 2 and all(a != b for a, b in itertools.pairwise(texts)), texts
    assert page.is_hidden("#camera")  # no black camera box in simulation mode
    for selector in ("#more-time", "#mic", "#pause", "#resume", "#stop", "#accept", "#decline"):
        width, height = box(page, selector)
        assert width >= 44 and height >= 44, (selector, width, height)
    # Yes and No are named so, their keys told apart; a disabled one does not look like one
    assert page.get_by_role("button", name="Yes", exact=True).count() == 1
    assert page.get_by_role("button", name="No", exact=True).count() == 1
    style = "e => getComputedStyle(e).backgroundColor + ' ' + getComputedStyle(e).borderStyle"
    disabled = page.eval_on_selector("#accept", style)
    propose(page, service, session)
    assert page.eval_on_selector("#accept", style) != disabled and "dashed" in disabled
    # a 10 s answer time: the warning comes at half of it, in its own region; the proposal's stays
    wait_for(page, "document.getElementById('announce').textContent.startsWith('The robot asks')")
    proposal_said = page.text_content("#announce")
    wait_for(page, "document.getElementById('announce-status').textContent.includes('seconds left')", 8000)
    assert page.text_content("#announce") == proposal_said
    assert "More time" in page.text_content("#announce-status")
    page.keyboard.press("m")  # with the focus on the page, M is more time
    wait_until(lambda: (state_of(service, session)["seconds_left"] or 0) > 20)
    # plain names: the learner and the behaviors as a caregiver says them
    assert "paper's Q-learning" in page.text_content("#user-select")
    headers = page.eval_on_selector_all("#qtable th[scope=col]", "hs => hs.map(h => h.textContent)")
    assert "Cleaning personal hygiene" in headers
    heights = page.eval_on_selector_all("#qtable th[scope=col]", "hs => hs.map(h => h.getBoundingClientRect().height)")
    line = page.eval_on_selector("#qtable th", "h => parseFloat(getComputedStyle(h).lineHeight) || 16")
    assert max(heights) < 4 * line + 8  # words are not broken one letter a line
    page.emulate_media(forced_colors="active")
    bars = page.eval_on_selector_all(".bar div", "bs => bs.map(b => getComputedStyle(b).backgroundColor)")
    assert bars and all(colour not in ("rgba(0, 0, 0, 0)", "transparent") for colour in bars)


def test_study_actions_keep_the_focus_and_a_participant_fits_a_phone(service, browser):
    found = {}
    for name, viewport in {**VIEWPORTS, "narrow": {"width": 320, "height": 640}}.items():
        page = browser.new_page(viewport=viewport)
        connect(page, service)
        if name == "desktop":
            page.click("#study-new-box summary")
            page.fill("#study-name", "pilot")
            for checkbox in page.query_selector_all("#study-conditions input")[:2]:
                checkbox.check()
            page.focus("#study-create")
            page.keyboard.press("Enter")
            wait_for(page, "document.querySelectorAll('#study-select option').length >= 1")
            wait_for(page, "document.activeElement.id === 'study-select'")
            width, height = box(page, "#study-consent")
            assert width >= 44 and height >= 44
            page.check("#study-consent")
            page.focus("#study-enroll")
            page.keyboard.press("Enter")
            wait_for(page, "document.activeElement.dataset.testid === 'run-P01'")
        wait_for(page, "document.querySelectorAll('#study-participants tbody tr').length >= 1")
        assert page.evaluate("() => document.documentElement.scrollWidth") <= viewport["width"] + 1, name
        found[name] = axe_violations(page)
        if name == "desktop":
            page.once("dialog", lambda dialog: dialog.accept())
            page.focus("[data-testid='delete-P01']")
            page.keyboard.press("Enter")
            wait_for(page, "document.activeElement.id === 'study-message'")
            assert "deleted" in page.text_content("#study-message")
            # a participant again, for the other viewports
            page.check("#study-consent")
            page.click("#study-enroll")
            wait_for(page, "document.querySelectorAll('#study-participants tbody tr').length >= 1")
        page.close()
    assert {view: v for view, v in found.items() if v} == {}


def test_the_nod_check_from_the_console(service, browser):
    user = user_with(service, "Gil")
    page = browser.new_page(viewport=VIEWPORTS["desktop"])
    connect(page, service)
    assert "Nod check: not done yet." in page.text_content("#user-channels")
    page.select_option("#mode", "camera")
    page.click("#start")
    wait_for(page, "!document.getElementById('nod-check').disabled", timeout=20_000)
    session = api(service, "GET", f"/api/sessions?user_id={user['id']}")[0]
    page.evaluate(
        "() => { document.getElementById('nod-check').dataset.seconds ="
        " JSON.stringify({ still_seconds: 2, nod_seconds: 2, shake_seconds: 2 }); }"
    )
    page.click("#nod-check")
    wait_for(page, "document.getElementById('nod-check-say').textContent.includes('keep still')", 10_000)
    assert state_of(service, session)["state"] == "paused"  # no proposal while it runs
    page.reload()  # a reload mid-check shows it running
    wait_for(page, "document.getElementById('nod-check-say').textContent.includes('is running')", 10_000)
    assert page.is_disabled("#nod-check")
    wait_for(page, "document.getElementById('nod-check-result').textContent.startsWith('Nod check')", 20_000)
    kept = api(service, "GET", f"/api/users/{user['id']}")["gesture_check"]
    assert kept is not None and kept["reliable"] is False  # the fake camera's face never nods
    # shown beside the user's channels (the console asks for the user again once the result comes: not at once)
    wait_for(page, "document.getElementById('user-channels').textContent.includes('not reliable')", 10_000)
    assert log_of(service, user) == []  # it answered nothing
    page.click("#stop")


# -- found by the second hostile review ------------------------------------------------------------------------


def test_a_console_that_follows_another_session_shows_its_proposal_and_a_yes_answers_what_was_shown(service, browser):
    anna, bert = user_with(service, "Anna"), user_with(service, "Bert")
    sessions = {u["id"]: api(service, "POST", "/api/sessions", {"user_id": u["id"]}) for u in (anna, bert)}
    api(service, "POST", f"/api/sessions/{sessions[anna['id']]['id']}/emotion", {"emotion": "sadness"})
    api(service, "POST", f"/api/sessions/{sessions[bert['id']]['id']}/emotion", {"emotion": "anger"})
    page = browser.new_page(viewport=VIEWPORTS["desktop"])
    page.goto(f"{service}/#token=browser-test-token")
    wait_for(page, "document.getElementById('accept').ariaDisabled !== 'true'", timeout=20_000)
    page.select_option("#user-select", bert["id"])
    page.click("#start")  # Bert's session, afresh
    wait_for(page, "document.getElementById('status').textContent.includes('running')")
    page.click("#connect")  # the console follows the first user's (Anna's) session again
    wait_for(page, "document.getElementById('accept').ariaDisabled !== 'true'", timeout=20_000)
    followed = api(service, "GET", f"/api/sessions?user_id={anna['id']}")[0]
    assert page.text_content("#proposal-text") == followed["proposal_text"]
    page.click("#accept")
    record = recorded(service, followed, anna)[0]
    assert record["behavior"] == followed["asking"] and record["accepted"] is True
    assert [r["consent_via"] for r in log_of(service, bert)] == ["stopped"]  # its first session, restarted


@pytest.mark.parametrize("view", ["console", "user"])
def test_enter_on_no_stays_no_at_the_next_proposal_and_after_a_pause(service, browser, view):
    user = user_with(service, "Hal", channels=["switch", "buttons"], answer_seconds=60)
    page = browser.new_page(viewport=VIEWPORTS["desktop"])
    session = follow(page, service, user)
    if view == "user":
        page = browser.new_page(viewport=VIEWPORTS["phone"])
        page.goto(f"{service}/static/user.html#session={session['id']}&token=browser-test-token")
        wait_for(page, "document.getElementById('user-status').textContent === 'Connected.'")
    proposal = propose(page, service, session)
    page.focus("#decline")
    page.keyboard.press("Enter")
    wait_until(lambda: log_of(service, user))
    proposal = propose(page, service, session)
    assert focused(page) == "decline"  # the focus stayed on No (off meanwhile, not disabled)
    api(service, "POST", f"/api/sessions/{session['id']}/control", {"action": "pause"})
    wait_for(page, "document.getElementById('decline').ariaDisabled === 'true'")
    page.keyboard.press("Enter")  # on No while paused: nothing
    api(service, "POST", f"/api/sessions/{session['id']}/control", {"action": "resume"})
    wait_for(page, "document.getElementById('decline').ariaDisabled !== 'true'")
    assert state_of(service, session)["proposal"] == proposal and len(log_of(service, user)) == 1
    page.keyboard.press("Enter")
    log = wait_until(lambda: len(log_of(service, user)) == 2 and log_of(service, user))
    assert [(r["accepted"], r["consent_via"]) for r in log] == [(False, "click"), (False, "click")]


def test_a_focus_that_fell_to_the_page_is_no_switch(service, browser):
    user = user_with(service, "Ida", channels=["switch", "buttons"], answer_seconds=60)
    page = browser.new_page(viewport=VIEWPORTS["desktop"])
    session = follow(page, service, user)
    proposal = propose(page, service, session)
    page.focus("#answer-now")
    api(service, "POST", f"/api/sessions/{session['id']}/consent", {"accept": False, "proposal": proposal})
    wait_for(page, "document.getElementById('answer-now').hidden")
    propose(page, service, session)
    assert focused(page) == "BODY"  # the link it was on was hidden: the focus fell to the page
    page.keyboard.press("Enter")
    page.keyboard.press("Space")
    time.sleep(0.5)
    assert state_of(service, session)["asking"] is not None and len(log_of(service, user)) == 1
    page.mouse.click(5, 400)  # a click on the page puts it there on purpose: now the switch answers
    page.keyboard.press("Space")
    record = recorded(service, session, user, count=2)[-1]
    assert (record["accepted"], record["consent_via"]) == (True, "switch")


def test_stop_is_confirmed_by_the_service_even_when_the_socket_is_silently_dead(service, browser):
    user = user_with(service, "Jay", answer_seconds=60)
    page = browser.new_page(viewport=VIEWPORTS["desktop"])
    session = follow(page, service, user)
    propose(page, service, session)
    page.evaluate("() => { WebSocket.prototype.send = () => {}; }")  # a half-open link: sends go nowhere
    page.click("#stop")
    wait_until(lambda: service_session_ended(service, session))
    wait_for(page, "document.getElementById('status').textContent.startsWith('stopped')")
    assert log_of(service, user)[-1]["consent_via"] == "stopped"


def test_a_two_switch_users_no_key_on_a_yes_left_focused_is_no_yes_and_stop_twice_starts_nothing(service, browser):
    """Found by the third review: the caregiver's click left the focus on Yes, and the user's no key (Space)
    clicked it; a second Enter after Stop started a new session."""
    user = user_with(service, "Kim", channels=["switch", "buttons"], switch_yes=["Enter"], switch_no=["Space"])
    page = browser.new_page(viewport=VIEWPORTS["desktop"])
    session = follow(page, service, user)
    propose(page, service, session)
    page.click("#accept")  # the caregiver relays a yes
    recorded(service, session, user)
    proposal = propose(page, service, session)
    assert focused(page) == "accept"
    page.keyboard.press("Space")  # the user's no, the focus on Yes: nothing
    time.sleep(0.5)
    now = state_of(service, session)
    assert now["proposal"] == proposal and now["asking"] is not None and len(log_of(service, user)) == 1
    assert "your no" in page.text_content("#announce-status")
    page.focus("#stop")
    page.keyboard.press("Enter")
    page.keyboard.press("Enter")
    wait_until(lambda: service_session_ended(service, session))
    time.sleep(1.0)
    assert api(service, "GET", "/api/sessions") == []  # the second Enter started no session
    assert log_of(service, user)[-1]["consent_via"] == "stopped"
