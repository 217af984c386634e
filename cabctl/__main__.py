"""``python -m cabctl``: the ``cabctl`` program (:func:`cabctl.cli.console`)."""

import sys

from cabctl.cli import console

sys.exit(console())
