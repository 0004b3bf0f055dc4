"""``hredm serve --help`` shows every default (a newcomer saw "TCP port ." where the default was swallowed)."""

import re

from typer.testing import CliRunner

from hredm.cli.main import app


def test_serve_help_shows_the_defaults():
    result = CliRunner().invoke(app, ["serve", "--help"], env={"COLUMNS": "200"})
    assert result.exit_code == 0
    text = re.sub(r"\s+", " ", result.output)
    for shown in ("(default: 127.0.0.1, or HREDM_HOST)", "(default: 8765, or HREDM_PORT)", "(default: hredm.db",
                  "(default: simulation", "(default: bridge)", "(default: retinaface"):  # fmt: skip
        assert shown in text, shown
    assert " ." not in text.replace("...", "")  # no help line ends in a swallowed default
