"""``hredm demo`` and the installed console script."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from hredm.decision.qtable import QTable
from tests.conftest import snapshot
from tests.helpers import FER_ROOT


def test_demo_writes_its_folder_and_compares_with_fig_9(cli, tmp_path):
    out = tmp_path / "demo"
    result = cli("demo", "--out", out)
    assert result.exit_code == 0, result.output
    assert "paper (Fig. 9)" in result.stdout and "random" in result.stdout and str(out) in result.stdout
    names = {p.name for p in out.iterdir()}
    assert names == {
        "qtable.json",
        "qtable.csv",
        "qtable.png",
        "rewards.csv",
        "rewards.png",
        "demo.json",
        "loop.gif",
        "loop.png",
    }
    summary = json.loads((out / "demo.json").read_text())
    assert summary["greedy"]["mean_reward"] > summary["random"]["mean_reward"]
    # the live loop: every episode reached happiness, declines were not executed, the memory kept everything
    loop = summary["loop"]
    assert loop["episodes"] == loop["episodes_reaching_happiness"] == 20
    assert loop["executed"] == loop["accepted"] and loop["accepted"] + loop["declined"] == loop["interactions"]
    assert "The live loop (Fig. 14)" in result.stdout and f"{loop['interactions']} interactions" in result.stdout
    assert QTable.load(out / "qtable.json").catalog == "simulation"
    # Running it again replaces its own folder.
    assert cli("demo", "--out", out, "--seed", "1").exit_code == 0
    assert QTable.load(out / "qtable.json").seed == 1


@pytest.mark.skipif(not FER_ROOT.is_dir(), reason="the FER2013 copy in ../shared is not here")
def test_demo_with_real_faces_waits_when_the_face_is_uncertain(cli, tmp_path):
    result = cli("demo", "--out", tmp_path / "d", "--episodes", "3", "--faces", FER_ROOT / "val")
    assert result.exit_code == 0, result.output
    loop = json.loads((tmp_path / "d" / "demo.json").read_text())["loop"]
    assert loop["recognised"]["shown"] > 0 and 0 < loop["recognised"]["correct"] <= loop["recognised"]["shown"]
    assert "The recogniser read" in result.stdout


def test_demo_bad_options_are_clear_errors(cli, tmp_path):
    result = cli("demo", "--out", tmp_path / "d", "--episodes", "0")
    assert result.exit_code == 1 and "--episodes must be at least 1" in result.stderr
    result = cli("demo", "--out", tmp_path / "d", "--faces", tmp_path / "none")
    assert result.exit_code == 1 and "not a folder of class subfolders" in result.stderr
    assert not (tmp_path / "d").exists()


def test_demo_refuses_a_foreign_folder(cli, tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("precious")
    before = snapshot(out)
    result = cli("demo", "--out", out)
    assert result.exit_code == 1 and "is no hredm demo folder" in result.stderr
    assert snapshot(out) == before


def test_console_script_runs(tmp_path):
    script = Path(sys.executable).with_name("hredm")
    result = subprocess.run([str(script), "--version"], capture_output=True, text=True, check=False)
    assert result.returncode == 0 and result.stdout.startswith("hredm ")
    bad = subprocess.run(
        [str(script), "policy", "train", "--out", str(tmp_path / "o"), "--episodes", "0"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert bad.returncode == 1 and bad.stderr == "error: episodes must be at least 1, got 0\n"
    module = subprocess.run([sys.executable, "-m", "hredm", "--help"], capture_output=True, text=True, check=False)
    assert module.returncode == 0 and "policy" in module.stdout
