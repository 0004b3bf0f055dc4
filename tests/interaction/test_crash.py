"""A kill -9 of a process streaming interactions loses nothing it committed and leaves a sound file."""

import signal
import sqlite3
import subprocess
import sys
from pathlib import Path

from hredm.catalogs import load_catalog
from hredm.memory.store import Memory


def test_kill_9_during_a_stream_loses_nothing_committed(tmp_path):
    db = tmp_path / "memory.db"
    script = Path(__file__).with_name("stream.py")
    process = subprocess.Popen([sys.executable, str(script), str(db)], stdout=subprocess.PIPE, text=True)
    committed = []
    for line in process.stdout:
        committed.append(tuple(int(v) if v != "None" else None for v in line.split()[1:]))
        if len(committed) >= 60:
            break
    process.send_signal(signal.SIGKILL)
    process.wait(10)
    raw = sqlite3.connect(db)
    assert raw.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    raw.close()
    memory = Memory(db)
    stored = {i.id: i for i in memory.interactions(limit=100_000)}
    for interaction_id, model_version in committed:
        assert interaction_id in stored and stored[interaction_id].model_version == model_version
    # every stored interaction is whole, and each learned one has its model version
    user = memory.users()[0]
    _, latest = memory.model(user.id, load_catalog("simulation"))
    for record in stored.values():
        assert record.behavior and record.outcome in ("succeeded", "declined")
        assert record.model_version is not None and record.model_version <= latest
    assert len(stored) >= len(committed)
