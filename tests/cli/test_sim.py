import json

from PIL import Image

from tests.conftest import snapshot


def test_sim_run_trains_decides_drives_and_writes_the_episode(cli, tmp_path):
    out = tmp_path / "episode"
    result = cli("sim", "run", "--behaviors", "simulation", "--emotion", "anger", "--out", out)
    assert result.exit_code == 0, result.output
    assert "anger: cleaning_personal_hygiene at bathroom: succeeded" in result.stdout
    report = json.loads((out / "result.json").read_text())
    assert report["behavior"] == "cleaning_personal_hygiene" and report["place"] == "bathroom"
    assert report["reached"] is True and report["path_length"] > 5 and report["simulated_seconds"] > 5
    assert report["said"][0] == "Would you like me to help you freshen up in the bathroom?"
    with Image.open(out / "episode.gif") as gif:
        assert gif.n_frames > 10
    assert sorted(p.name for p in out.iterdir()) == ["episode.gif", "final.png", "result.json"]


def test_sim_run_can_keep_every_frame(cli, tmp_path):
    result = cli("sim", "run", "--emotion", "happiness", "--out", tmp_path / "e", "--frames")
    assert result.exit_code == 0, result.output
    frames = sorted((tmp_path / "e" / "frames").glob("frame-*.png"))
    with Image.open(tmp_path / "e" / "episode.gif") as gif:
        assert len(frames) == gif.n_frames > 5


def test_sim_run_uses_a_given_qtable(cli, tmp_path):
    assert cli("policy", "train", "--behaviors", "real", "--user", "paper-real", "--out", tmp_path / "q").exit_code == 0
    result = cli(
        "sim",
        "run",
        "--behaviors",
        "real",
        "--qtable",
        tmp_path / "q" / "qtable.json",
        "--emotion",
        "sadness",
        "--out",
        tmp_path / "ep",
    )
    assert result.exit_code == 0, result.output
    report = json.loads((tmp_path / "ep" / "result.json").read_text())
    assert report["behavior"] == "comforting" and report["qtable"].endswith("qtable.json")


def test_sim_run_refuses_bad_input_and_keeps_what_was_there(cli, tmp_path):
    out = tmp_path / "kept"
    out.mkdir()
    (out / "mine.txt").write_text("precious")
    before = snapshot(out)
    result = cli("sim", "run", "--emotion", "anger", "--out", out)
    assert result.exit_code == 1 and "is not empty; pass --force" in result.stderr
    result = cli("sim", "run", "--emotion", "joyful", "--out", tmp_path / "new")
    assert result.exit_code == 1 and "error: " in result.stderr and "joyful" in result.stderr
    result = cli("sim", "run", "--emotion", "anger", "--out", tmp_path / "new2", "--qtable", tmp_path / "none.json")
    assert result.exit_code == 1 and "none.json" in result.stderr
    result = cli("sim", "run", "--emotion", "anger", "--out", tmp_path / "new3", "--map", tmp_path / "no-map.yaml")
    assert result.exit_code == 1 and "map file not found" in result.stderr
    assert snapshot(out) == before
    assert not (tmp_path / "new").exists() and not (tmp_path / "new2").exists() and not (tmp_path / "new3").exists()
