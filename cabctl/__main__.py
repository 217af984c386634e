"""``python -m cabctl``."""

import sys

from cabctl.cli.app import main

sys.exit(main())
