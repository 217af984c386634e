"""``python -m cabctl``."""

import sys

from cabctl.cli.main import main

sys.exit(main())
