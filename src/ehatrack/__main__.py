"""``python -m ehatrack``: the command line."""

import sys

from ehatrack.cli import main

sys.exit(main())
