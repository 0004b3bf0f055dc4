"""``python -m hredm``: the same as the ``hredm`` command."""

from hredm.cli.main import run

run()
