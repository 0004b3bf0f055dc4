import sqlite3
from dataclasses import replace

import numpy as np
import pytest

from hredm.catalogs import load_catalog
from hredm.decision.qtable import QTable
from hredm.errors import ConfigError, ConflictError, DataFileError
from hredm.interaction.consent import ConsentSettings
from hredm.memory.store import SCHEMA_VERSION, Interaction, Memory, NotFoundError


@pytest.fixture
def memory(memory_target):
    """The same tests on both backends: an SQLite file and a real PostgreSQL server."""
    store = Memory(memory_target)
    yield store
    store.close()


def interaction(user_id, session_id=None, behavior="eating", time=""):
    return Interaction(
        user_id, session_id, "anger", 0.9, behavior, True, "click", True, "succeeded", "happiness", 1.0, time=time
    )


def test_a_new_file_gets_the_current_schema(tmp_path):
    memory = Memory(tmp_path / "memory.db")
    assert memory.schema_version == SCHEMA_VERSION
    raw = sqlite3.connect(tmp_path / "memory.db")
    tables = {r[0] for r in raw.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    assert {"users", "models", "sessions", "interactions", "frames"} <= tables
    assert raw.execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def test_users_are_pseudonymous_and_their_data_goes_with_them(memory):
    catalog = load_catalog("simulation")
    ann, bob = memory.create_user("Ann"), memory.create_user("Bob")
    assert ann.id.startswith("u-") and "Ann" not in ann.id and ann.id != bob.id
    session = memory.start_session(ann.id, "simulation")
    memory.record(interaction(ann.id, session), QTable.from_array(catalog, np.ones((5, 7))))
    memory.update_user(ann.id, store_frames=True)
    assert memory.store_frame(ann.id, b"\xff\xd8jpeg")
    memory.record(interaction(bob.id))
    memory.delete_user(ann.id)
    for table in ("users", "models", "sessions", "interactions", "frames"):
        assert memory.count(table, ann.id) == 0, table
    assert memory.count("interactions", bob.id) == 1
    with pytest.raises(NotFoundError, match="no user"):
        memory.user(ann.id)


def test_frames_are_not_stored_unless_the_user_asks(memory):
    user = memory.create_user("Ann")
    assert not memory.store_frame(user.id, b"jpeg") and memory.count("frames") == 0
    memory.update_user(user.id, store_frames=True)
    assert memory.store_frame(user.id, b"jpeg") and memory.count("frames") == 1
    memory.update_user(user.id, store_frames=False)  # switching it off deletes what was kept
    assert memory.count("frames") == 0


def test_models_are_versioned_and_reset(memory):
    catalog = load_catalog("simulation")
    user = memory.create_user("Ann")
    assert memory.model(user.id, catalog) is None
    for value in (1.0, 2.0):
        memory.save_model(user.id, QTable.from_array(catalog, np.full((5, 7), value)))
    table, version = memory.model(user.id, catalog)
    assert version == 2 and table.values[0, 0] == 2.0
    memory.reset_model(user.id, catalog)
    assert memory.model(user.id, catalog) is None


def test_an_interaction_and_its_model_version_commit_together(memory):
    catalog = load_catalog("simulation")
    user = memory.create_user("Ann")
    stored = memory.record(interaction(user.id), QTable.from_array(catalog, np.zeros((5, 7))))
    assert stored.id == 1 and stored.model_version == 1
    # An interaction that cannot be stored (its session does not exist) takes its model version with it.
    bad = Interaction(**{**interaction(user.id).to_dict(), "session_id": 999})
    with pytest.raises(ConflictError, match="conflicts with the stored data"):
        memory.record(bad, QTable.from_array(catalog, np.ones((5, 7))))
    assert memory.count("interactions") == 1 and memory.count("models") == 1


def test_interactions_filter_by_user_and_time(memory):
    ann, bob = memory.create_user("Ann"), memory.create_user("Bob")
    for i, user in enumerate([ann, bob, ann, ann]):
        memory.record(interaction(user.id, time=f"2026-01-0{i + 1}T10:00:00+00:00"))
    assert len(memory.interactions(ann.id)) == 3
    window = memory.interactions(ann.id, since="2026-01-02", until="2026-01-04")
    assert [i.time[:10] for i in window] == ["2026-01-03"]
    assert len(memory.interactions(limit=2)) == 2


def test_a_file_that_is_not_a_database_is_refused_and_left_alone(tmp_path):
    path = tmp_path / "notes.db"
    path.write_bytes(b"my notes, not a database" * 100)
    before = path.read_bytes()
    with pytest.raises(DataFileError, match="not a usable hredm database"):
        Memory(path)
    assert path.read_bytes() == before


def test_a_newer_schema_is_refused(tmp_path):
    path = tmp_path / "future.db"
    raw = sqlite3.connect(path)
    raw.execute(f"PRAGMA user_version = {SCHEMA_VERSION + 1}")
    raw.close()
    with pytest.raises(DataFileError, match=f"schema version {SCHEMA_VERSION + 1} is newer"):
        Memory(path)


def test_bad_names_and_tables(memory):
    with pytest.raises(ConfigError, match="display name must have 1 to 80 characters"):
        memory.create_user("   ")
    with pytest.raises(ConfigError, match="unknown table"):
        memory.count("users; DROP TABLE users")


def test_a_version_1_file_is_migrated_and_keeps_its_data(tmp_path):
    from hredm.memory.backends import SQLITE_MIGRATIONS as MIGRATIONS

    path = tmp_path / "old.db"
    raw = sqlite3.connect(path)
    raw.executescript(f"BEGIN; {MIGRATIONS[1]} PRAGMA user_version = 1; COMMIT;")
    raw.execute("INSERT INTO users VALUES ('u-0000000001', 'Ann', 1, 0, '2026-01-01T00:00:00+00:00')")
    raw.commit()
    raw.close()
    memory = Memory(path)
    assert memory.schema_version == SCHEMA_VERSION == 10
    user = memory.user("u-0000000001")
    assert user.display_name == "Ann" and user.learner == "paper_q"
    assert user.answering == ConsentSettings()  # a user from before answering settings existed: the defaults
    assert memory.update_user(user.id, learner="bayes").learner == "bayes"
    with pytest.raises(ConfigError, match="unknown learner 'magic'"):
        memory.create_user("Bo", learner="magic")


def test_a_version_2_file_gets_never_reused_session_ids_and_one_open_session_per_user(tmp_path):
    from hredm.memory.backends import SQLITE_MIGRATIONS as MIGRATIONS

    path = tmp_path / "v2.db"
    raw = sqlite3.connect(path)
    raw.executescript(f"BEGIN; {MIGRATIONS[1]} {MIGRATIONS[2]} PRAGMA user_version = 2; COMMIT;")
    raw.execute("INSERT INTO users VALUES ('u-0000000001', 'Ann', 1, 0, '2026-01-01T00:00:00+00:00', 'paper_q')")
    for started in ("2026-01-01T10:00", "2026-01-02T10:00"):  # two left open by a process that died
        raw.execute(
            "INSERT INTO sessions (user_id, mode, started) VALUES ('u-0000000001', 'simulation', ?)", (started,)
        )
    raw.execute(
        "INSERT INTO interactions (user_id, session_id, time, emotion_before, confidence_before, behavior, accepted,"
        " consent_via, executed, outcome) VALUES ('u-0000000001', 2, '2026-01-02T10:01', 'anger', 1, 'b', 1,"
        " 'click', 1, 'succeeded')"
    )
    raw.commit()
    raw.close()
    memory = Memory(path)
    assert memory.schema_version == SCHEMA_VERSION
    assert memory.open_sessions() == [(2, "u-0000000001")]  # the older one was ended
    assert memory.count("interactions") == 1  # rebuilding the table cascaded nothing
    memory.end_open_sessions()
    new = memory.start_session("u-0000000001", "simulation")
    memory.end_session(new)
    memory.delete_user("u-0000000001")
    bo = memory.create_user("Bo")
    assert memory.start_session(bo.id, "simulation") > new  # ids of deleted sessions are never given again


def test_a_session_is_held_under_a_lease_that_only_its_owner_renews(memory_target):
    import time

    one = Memory(memory_target, owner="replica-1", session_lease=0.5)
    two = Memory(memory_target, owner="replica-2", session_lease=0.5)
    try:
        ann = one.create_user("Ann")
        held = one.start_session(ann.id, "simulation")
        with pytest.raises(ConflictError, match="already has an open session \\(on another service process\\)"):
            two.start_session(ann.id, "simulation")
        time.sleep(0.3)
        assert one.renew_sessions([held]) == {held} and two.renew_sessions([held]) == set()
        time.sleep(0.3)  # renewed by its owner: still held after the first lease would have run out
        with pytest.raises(ConflictError):
            two.start_session(ann.id, "simulation")
        assert two.end_open_sessions(expired_only=True) == 0
        time.sleep(0.6)  # its owner is gone: the lease runs out, the next replica takes the user over
        taken = two.start_session(ann.id, "simulation")
        assert two.open_sessions() == [(taken, ann.id)]
        assert one.renew_sessions([held]) == set()  # the first replica learns it lost the session
    finally:
        one.close()
        two.close()


def test_an_owner_ends_its_own_dead_sessions_and_a_tool_without_one_never_ends_any(memory_target):
    service = Memory(memory_target, owner="replica-1", session_lease=60)
    tool = Memory(memory_target)
    try:
        ann = service.create_user("Ann")
        dead = service.start_session(ann.id, "simulation")  # its loop died without recording the end
        with pytest.raises(ConflictError, match="already has an open session; stop it first"):
            tool.start_session(ann.id, "simulation")
        again = service.start_session(ann.id, "simulation")  # ours, and not live here: ended, then started anew
        assert again != dead and service.open_sessions() == [(again, ann.id)]
        with pytest.raises(ConfigError, match="the session lease must be 0.1 to 86,400 seconds"):
            Memory(memory_target, owner="x", session_lease=0)
    finally:
        service.close()
        tool.close()


def test_a_named_robot_is_driven_by_one_open_session(memory_target):
    one = Memory(memory_target, owner="replica-1", session_lease=60)
    two = Memory(memory_target, owner="replica-2", session_lease=60)
    try:
        ann, bob = one.create_user("Ann"), one.create_user("Bob")
        held = one.start_session(ann.id, "simulation", robot="r1")
        with pytest.raises(ConflictError, match=r"robot r1 is driven by another session \(\d+\); choose another"):
            two.start_session(bob.id, "simulation", robot="r1")
        assert two.open_sessions() == [(held, ann.id)]  # the refused start left nothing behind
        other = two.start_session(bob.id, "simulation", robot="r2")
        assert two.robot_sessions() == {"r1": held, "r2": other}
        one.end_session(held)
        assert two.start_session(ann.id, "simulation", robot="r1") and set(one.robot_sessions()) == {"r1", "r2"}
    finally:
        one.close()
        two.close()


def test_the_robot_may_not_act_once_consent_or_the_session_is_gone(memory_target):
    import time

    one = Memory(memory_target, owner="replica-1", session_lease=0.4)
    two = Memory(memory_target, owner="replica-2", session_lease=0.4)
    try:
        ann = one.create_user("Ann")
        held = one.start_session(ann.id, "simulation")
        assert one.may_act(held, ann.id) is None
        two.update_user(ann.id, consent=False)  # withdrawn through another replica
        assert one.may_act(held, ann.id) == "the user withdrew their consent"
        two.update_user(ann.id, consent=True)
        time.sleep(0.5)  # not renewed: the lease ran out, another replica may take her over
        assert "lease ran out" in one.may_act(held, ann.id)
        taken = two.start_session(ann.id, "simulation")
        assert one.may_act(held, ann.id) == "the session was ended elsewhere"
        # What the first session still records is logged, but its model does not fork the user's model.
        late = one.record(
            Interaction(ann.id, held, "anger", 0.9, "eating", True, "click", True, "succeeded", "happiness", 1.0),
            QTable.from_array(load_catalog("simulation"), np.ones((5, 7))),
        )
        assert late.id is not None and late.model_version is None and one.count("models") == 0
        assert two.may_act(taken, ann.id) is None
        two.delete_user(ann.id)
        assert two.may_act(taken, ann.id) == "the user was deleted"
    finally:
        one.close()
        two.close()


def test_a_voice_check_is_kept_with_the_user_its_recordings_only_if_asked_and_both_go_with_them(memory):
    from hredm.voice.check import VoiceCheck

    counts = {"yes": 5, "no": 0, "unclear": 0, "ignored": 0}
    check = VoiceCheck({"yes": 5, "no": 5, "other": 0}, {"yes": counts}, 0.62, None, "2026-12-23T10:00:00+00:00")
    ann = memory.create_user("Ann")
    assert ann.voice_check is None
    assert memory.save_voice_check(ann.id, check).voice_check == check
    assert memory.voice_takes(ann.id) == []  # not asked: no recording kept
    kept = replace(check, kept_recordings=True)
    memory.save_voice_check(ann.id, kept, [("yes", b"RIFF1"), ("no", b"RIFF2")])
    assert memory.user(ann.id).voice_check == kept and memory.user(ann.id).voice_check.yes_threshold == 0.62
    assert memory.voice_takes(ann.id) == [("yes", b"RIFF1"), ("no", b"RIFF2")]
    memory.save_voice_check(ann.id, check)  # a new check without keeping: the old recordings go
    assert memory.voice_takes(ann.id) == []
    memory.save_voice_check(ann.id, kept, [("yes", b"RIFF3")])
    memory.delete_user(ann.id)
    assert memory.count("voice_takes") == 0
    with pytest.raises(NotFoundError, match="no user"):
        memory.save_voice_check(ann.id, check, [("yes", b"RIFF4")])
    assert memory.count("voice_takes") == 0


def test_goals_sent_to_a_robot_are_kept_until_they_end_and_only_the_newest(memory):
    from hredm.memory.store import ROBOT_GOALS_KEPT

    memory.add_robot_goal("robot1", "aa" * 16)
    memory.add_robot_goal("", "bb" * 16)  # the robot without a namespace is a robot of its own
    assert memory.robot_goals("robot1") == ["aa" * 16] and memory.robot_goals("") == ["bb" * 16]
    memory.forget_robot_goals(["aa" * 16, "cc" * 16])  # a goal not there is no error
    memory.forget_robot_goals([])
    assert memory.robot_goals("robot1") == [] and memory.robot_goals("") == ["bb" * 16]
    for number in range(ROBOT_GOALS_KEPT + 4):
        memory.add_robot_goal("robot1", f"{number:032x}")
    kept = memory.robot_goals("robot1")
    assert len(kept) == ROBOT_GOALS_KEPT and f"{ROBOT_GOALS_KEPT + 3:032x}" in kept and f"{0:032x}" not in kept
    with pytest.raises(ConflictError):
        memory.add_robot_goal("robot1", kept[0])  # a goal id names one goal


def test_a_robots_camera_topic_is_set_replaced_and_cleared(memory):
    assert memory.robot_camera_topics() == {}
    memory.set_robot_camera_topic("r1", "head/image_raw/compressed")
    memory.set_robot_camera_topic("r2", "eyes/image_raw")
    memory.set_robot_camera_topic("r1", "front/image_raw/compressed")  # replaced, not a second row
    assert memory.robot_camera_topics() == {"r1": "front/image_raw/compressed", "r2": "eyes/image_raw"}
    memory.set_robot_camera_topic("r2", None)
    memory.set_robot_camera_topic("r3", None)  # clearing what was never set is no error
    assert memory.robot_camera_topics() == {"r1": "front/image_raw/compressed"}


def test_robots_with_settings_are_capped_and_a_cleared_one_makes_room(memory, monkeypatch):
    from hredm.errors import CapacityError
    from hredm.memory import store

    monkeypatch.setattr(store, "ROBOT_SETTINGS_KEPT", 2)
    memory.set_robot_camera_topic("r1", "a/image_raw")
    memory.set_robot_camera_topic("r2", "b/image_raw")
    with pytest.raises(CapacityError, match="2 robots have settings already"):
        memory.set_robot_camera_topic("r3", "c/image_raw")
    memory.set_robot_camera_topic("r2", "b2/image_raw")  # one already there may change
    assert memory.robot_camera_topics() == {"r1": "a/image_raw", "r2": "b2/image_raw"}  # nothing of r3 written
    memory.set_robot_camera_topic("r1", None)  # cleared: forgotten, so there is room again
    memory.set_robot_camera_topic("r3", "c/image_raw")
    assert memory.robot_camera_topics() == {"r2": "b2/image_raw", "r3": "c/image_raw"}


def test_a_version_9_file_gets_robot_settings_and_keeps_its_data(tmp_path):
    from hredm.memory.backends import SQLITE_MIGRATIONS as MIGRATIONS

    path = tmp_path / "v9.db"
    raw = sqlite3.connect(path)
    scripts = " ".join(MIGRATIONS[v] for v in range(1, 10))
    raw.executescript(f"PRAGMA foreign_keys = OFF; BEGIN; {scripts} PRAGMA user_version = 9; COMMIT;")
    raw.execute("INSERT INTO users (id, display_name, created) VALUES ('u-0000000001', 'Ann', '2026-01-01T00:00')")
    raw.execute("INSERT INTO robot_goals (goal_id, robot, sent) VALUES ('ab', 'r1', '2026-01-01T00:00')")
    raw.commit()
    raw.close()
    memory = Memory(path)
    try:
        assert memory.schema_version == SCHEMA_VERSION == 10
        assert memory.user("u-0000000001").display_name == "Ann" and memory.robot_goals("r1") == ["ab"]
        memory.set_robot_camera_topic("r1", "head/image_raw")
        assert memory.robot_camera_topics() == {"r1": "head/image_raw"}
    finally:
        memory.close()
