"""``python -m pvrelief``: the ``pvrelief`` command."""

import sys

from pvrelief.cli import main

sys.exit(main())
