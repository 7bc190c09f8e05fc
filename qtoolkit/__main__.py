"""``python -m qtoolkit``: the same command line as the ``qtoolkit`` console script."""

import sys

from qtoolkit.cli.main import console

sys.exit(console())
