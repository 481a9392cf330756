"""``python -m pvrelief``: the ``pvrelief`` command."""

from pvrelief.cli import run

run()
