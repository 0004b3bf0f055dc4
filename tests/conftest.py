"""Shared fixtures."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner, Result

from hredm.cli.main import app
from hredm.recognition.data import FaceDataset
from tests.helpers import pattern_images, tiny_config


@pytest.fixture
def cli():
    """Run ``hredm ARGS...`` in-process and return click's result (exit_code, stdout, stderr)."""
    runner = CliRunner()

    def invoke(*args: str | Path) -> Result:
        return runner.invoke(app, [str(a) for a in args])

    return invoke


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` with its bytes, to show that nothing changed."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="session")
def pattern_dataset() -> FaceDataset:
    images, labels = pattern_images(96)
    return FaceDataset(images, labels, [f"gen{i}" for i in range(len(labels))])


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory, pattern_dataset) -> Path:
    """A two-epoch run of the small network on generated images (a run folder with best.pt and last.pt)."""
    from hredm.recognition.train import train

    out = tmp_path_factory.mktemp("tiny-run")
    train(
        tiny_config(epochs=2, batch_size=16),
        pattern_dataset,
        pattern_dataset,
        out,
        force=True,
        data_description="generated bands",
    )
    return out


@pytest.fixture(scope="session")
def tiny_onnx(tmp_path_factory, tiny_run) -> Path:
    """The tiny run exported to ONNX."""
    from hredm.recognition.export import export_onnx

    return export_onnx(tiny_run / "best.pt", tmp_path_factory.mktemp("onnx") / "tiny.onnx")


@pytest.fixture(scope="session")
def postgres_cluster():
    """A real PostgreSQL server in a temporary folder on a loopback port, for the whole run (skips, with the
    reason, where it cannot run: no server binaries, or psycopg missing)."""
    from hredm.memory.pgcluster import TemporaryCluster, unavailable_reason

    reason = unavailable_reason()
    try:
        import psycopg  # noqa: F401
    except ImportError:
        reason = reason or "psycopg is not installed"
    if reason is not None:
        pytest.skip(f"no PostgreSQL here: {reason}")
    with TemporaryCluster() as cluster:
        yield cluster


@pytest.fixture(params=["sqlite", "postgresql"])
def memory_target(request, tmp_path):
    """Where a test's memory lives: a new SQLite file, or a new database on the temporary PostgreSQL server."""
    if request.param == "sqlite":
        return tmp_path / "memory.db"
    return request.getfixturevalue("postgres_cluster").new_database()


@pytest.fixture(scope="session")
def pki(tmp_path_factory):
    """A CA and a router certificate it signed (for localhost and 127.0.0.1), and a users file."""
    import shutil
    import subprocess

    if shutil.which("openssl") is None:
        pytest.skip("openssl is needed to make a test CA")
    folder = tmp_path_factory.mktemp("pki")

    def openssl(*args):
        subprocess.run(["openssl", *args], cwd=folder, check=True, capture_output=True)

    key = ["-newkey", "rsa:2048", "-nodes"]
    openssl("req", "-x509", *key, "-keyout", "ca.key", "-out", "ca.pem", "-days", "1", "-subj", "/CN=hredm test CA")
    openssl("req", *key, "-keyout", "key.pem", "-out", "router.csr", "-subj", "/CN=localhost")
    (folder / "ext.cnf").write_text("subjectAltName=DNS:localhost,IP:127.0.0.1\nbasicConstraints=CA:FALSE\n")
    signed = ["-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial", "-days", "1", "-extfile", "ext.cnf"]
    openssl("x509", "-req", "-in", "router.csr", "-out", "cert.pem", *signed)
    (folder / "users.txt").write_text("robot1:robot-secret\nservice:service-secret\n")
    return folder
