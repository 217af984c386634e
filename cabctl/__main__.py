"""``python -m cabctl``."""

import sys

from cabctl.cli import main

sys.exit(main())
