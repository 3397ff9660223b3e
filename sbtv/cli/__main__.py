"""``python -m sbtv.cli``."""

import sys

from sbtv.cli import main

sys.exit(main())
