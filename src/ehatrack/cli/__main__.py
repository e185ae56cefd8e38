"""``python -m ehatrack.cli``."""

import sys

from ehatrack.cli import main

sys.exit(main())
