"""``python -m ehatrack.cli``."""
import sys

from . import main

sys.exit(main())
