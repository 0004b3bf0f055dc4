"""The memory on a real PostgreSQL server (a temporary cluster on loopback): what only a shared server has.

Replicas are several :class:`Memory` objects on one database, as several service processes would be.
"""

import threading
import time

import numpy as np
import pytest

from hredm.catalogs import load_catalog
from hredm.decision.qtable import QTable
from hredm.errors import ConflictError, DataFileError, StorageError
from hredm.memory.backends import SCHEMA_VERSION, is_postgres_url
from hredm.memory.store import Interaction, Memory

psycopg = pytest.importorskip("psycopg")
CATALOG = load_catalog("simulation")


@pytest.fixture
def url(postgres_cluster):
    return postgres_cluster.new_database()


def interaction(user_id, session_id=None):
    return Interaction(user_id, session_id, "anger", 0.9, "eating", True, "click", True, "succeeded", "happiness", 1.0)


def test_a_new_database_gets_the_schema_once_even_when_replicas_start_together(url):
    replicas = []
    errors = []

    def start():
        try:
            replicas.append(Memory(url))
        except Exception as exc:  # collected and asserted below
            errors.append(exc)

    threads = [threading.Thread(target=start) for _ in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert errors == [] and len(replicas) == 4
    assert all(r.schema_version == SCHEMA_VERSION for r in replicas)
    with psycopg.connect(url) as conn:
        assert conn.execute("SELECT COUNT(*) FROM hredm_schema").fetchone()[0] == 1
    for replica in replicas:
        replica.close()


def test_a_user_has_one_open_session_across_replicas(url):
    one, two = Memory(url), Memory(url)
    try:
        ann = one.create_user("Ann")
        assert two.user(ann.id).display_name == "Ann"  # the other replica sees the user at once
        session = one.start_session(ann.id, "simulation")
        with pytest.raises(ConflictError, match="already has an open session"):
            two.start_session(ann.id, "simulation")
        one.end_session(session)
        assert two.start_session(ann.id, "simulation") > session  # ids are never reused
    finally:
        one.close()
        two.close()


def test_two_replicas_writing_one_users_model_lose_no_version(url):
    replicas = [Memory(url) for _ in range(3)]
    try:
        ann = replicas[0].create_user("Ann")
        failures = []

        def write(memory, value):
            try:
                for _ in range(10):
                    memory.record(interaction(ann.id), QTable.from_array(CATALOG, np.full((5, 7), value)))
            except Exception as exc:  # collected and asserted below
                failures.append(exc)

        threads = [threading.Thread(target=write, args=(m, i)) for i, m in enumerate(replicas)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        assert failures == []
        recorded = replicas[1].interactions(ann.id)
        assert len(recorded) == 30 and sorted(i.model_version for i in recorded) == list(range(1, 31))
        assert replicas[2].model(ann.id, CATALOG)[1] == 30
    finally:
        for replica in replicas:
            replica.close()


def test_an_interaction_that_fails_takes_its_model_version_with_it(url):
    memory = Memory(url)
    try:
        ann = memory.create_user("Ann")
        bad = Interaction(**{**interaction(ann.id).to_dict(), "session_id": 999})
        with pytest.raises(ConflictError, match="conflicts with the stored data"):
            memory.record(bad, QTable.from_array(CATALOG, np.ones((5, 7))))
        assert memory.count("interactions") == 0 and memory.count("models") == 0
        assert memory.record(interaction(ann.id)).id is not None  # the connection is usable after the rollback
    finally:
        memory.close()


def test_a_dropped_connection_is_one_clear_error_then_the_memory_goes_on(url):
    memory = Memory(url)
    try:
        ann = memory.create_user("Ann")
        with psycopg.connect(url, autocommit=True) as admin:  # the server ends every other session's connection
            admin.execute("SELECT pg_terminate_backend(pid) FROM pg_stat_activity WHERE pid <> pg_backend_pid()")
        with pytest.raises(StorageError):
            memory.create_user("Bob")
        assert memory.count("users") == 1  # a fresh reader; Bob was not half-written
        assert memory.create_user("Bob").display_name == "Bob"  # a fresh writer
        assert [u.display_name for u in memory.users()] == ["Ann", "Bob"]
        assert memory.user(ann.id).display_name == "Ann"
    finally:
        memory.close()


def test_a_server_that_is_not_there_is_a_clear_error_without_the_password(postgres_cluster):
    from hredm.memory.pgcluster import free_port

    with pytest.raises(StorageError, match="cannot open the database postgresql://127.0.0.1:") as error:
        Memory(f"postgresql://hredm:secret-pw@127.0.0.1:{free_port()}/hredm", busy_timeout=1)
    assert "secret-pw" not in str(error.value)


def test_a_newer_or_foreign_database_is_refused_and_left_alone(postgres_cluster):
    newer = postgres_cluster.new_database()
    Memory(newer).close()
    with psycopg.connect(newer, autocommit=True) as conn:
        conn.execute("UPDATE hredm_schema SET version = %s", (SCHEMA_VERSION + 1,))
    with pytest.raises(DataFileError, match=f"schema version {SCHEMA_VERSION + 1} is newer"):
        Memory(newer)
    foreign = postgres_cluster.new_database()
    with psycopg.connect(foreign, autocommit=True) as conn:
        conn.execute("CREATE TABLE users (name TEXT)")
        conn.execute("INSERT INTO users VALUES ('theirs')")
    with pytest.raises(DataFileError, match="not an hredm database"):
        Memory(foreign)
    with psycopg.connect(foreign) as conn:
        assert conn.execute("SELECT name FROM users").fetchall() == [("theirs",)]
        assert conn.execute("SELECT to_regclass('hredm_schema')").fetchone()[0] is None  # rolled back


def test_postgres_urls_are_told_from_files():
    assert is_postgres_url("postgresql://h/db") and is_postgres_url("postgres://h/db")
    assert not is_postgres_url("postgresql.db") and not is_postgres_url("hredm.db")


# -- what the hostile review found ------------------------------------------------------------------------------


def test_max_users_holds_across_replicas_creating_at_once(url):
    replicas = [Memory(url) for _ in range(6)]
    try:
        for name in "abcd":
            replicas[0].create_user(name)
        barrier, outcomes = threading.Barrier(6), []

        def create(memory):
            barrier.wait()
            try:
                memory.create_user("x", max_users=5)
                outcomes.append("created")
            except Exception as exc:  # collected and asserted below
                outcomes.append(type(exc).__name__)

        threads = [threading.Thread(target=create, args=(m,)) for m in replicas]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        assert replicas[0].count("users") == 5 and sorted(outcomes) == ["CapacityError"] * 5 + ["created"]
    finally:
        for replica in replicas:
            replica.close()


def test_no_password_reaches_a_message_whatever_the_url_looks_like():
    from hredm.errors import ConfigError

    for url in (
        "postgresql://hredm:S3cretPW@[::1/db",
        "postgresql://hredm:S3cretPW@[::1]x/db",
        "postgresql://hredm:S3cret%zzPW@127.0.0.1:1/db",
        " POSTGRESQL://hredm:S3cretPW@127.0.0.1:1/db",
    ):
        with pytest.raises(StorageError) as error:
            Memory(url, busy_timeout=1)
        assert "S3cret" not in str(error.value), url
    with pytest.raises(ConfigError, match="not a postgressql:// URL") as error:
        Memory("postgressql://hredm:S3cretPW@db.example/fleet")
    assert "S3cret" not in str(error.value)


def test_a_connection_the_server_dropped_while_idle_costs_no_request(url, monkeypatch):
    from hredm.memory.backends import PostgresBackend

    monkeypatch.setattr(PostgresBackend, "IDLE_CHECK", 0.2)
    with psycopg.connect(url, autocommit=True) as admin:
        admin.execute(f"ALTER DATABASE {url.rsplit('/', 1)[1]} SET idle_session_timeout = '600ms'")
    memory = Memory(url)
    try:
        ann = memory.create_user("Ann")
        time.sleep(1.0)  # the server closes both idle connections
        assert memory.user(ann.id).display_name == "Ann"  # a read: reconnected, not a 503
        assert memory.create_user("Bob").display_name == "Bob"  # a write too
    finally:
        memory.close()
    with pytest.raises(StorageError, match="is closed"):
        memory.users()


def test_a_tool_that_only_reads_writes_nothing_into_a_database(postgres_cluster, url, cli, tmp_path):
    foreign = postgres_cluster.new_database()
    with psycopg.connect(foreign, autocommit=True) as conn:
        conn.execute("CREATE TABLE orders (id INT)")
    for target in (foreign, url):  # someone else's database, and an empty one
        result = cli("policy", "prior", "--db", target, "--out", tmp_path / "prior.json")
        assert result.exit_code == 1 and "no hredm schema" in result.stderr
    with psycopg.connect(foreign) as conn:
        assert [r[0] for r in conn.execute("SELECT tablename FROM pg_tables WHERE schemaname = 'public'")] == ["orders"]
    with pytest.raises(DataFileError, match=r"it has tables of its own \(orders\)"):
        Memory(foreign)  # a service does not move in beside them either


def test_a_role_with_data_rights_only_uses_an_up_to_date_database(url):
    Memory(url).close()  # the owner creates the schema
    with psycopg.connect(url, autocommit=True) as admin:
        admin.execute("CREATE ROLE app LOGIN")
        admin.execute("REVOKE CREATE ON SCHEMA public FROM PUBLIC")
        admin.execute("GRANT SELECT, INSERT, UPDATE, DELETE ON ALL TABLES IN SCHEMA public TO app")
    memory = Memory(url.replace("//hredm@", "//app@"))
    try:
        assert memory.create_user("Ann").display_name == "Ann"
    finally:
        memory.close()


def test_a_nul_is_a_clear_error_not_a_503(url):
    from hredm.errors import ConfigError, NotFoundError

    memory = Memory(url)
    try:
        with pytest.raises(ConfigError, match="control characters"):
            memory.create_user("Ann\x00")
        with pytest.raises(NotFoundError):
            memory.user("u-\x00")
        with pytest.raises(ConfigError, match="a value cannot be stored"):
            memory.interactions(since="\x00")
    finally:
        memory.close()
