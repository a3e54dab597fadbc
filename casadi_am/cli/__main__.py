"""``python -m casadi_am.cli``."""

import sys

from .main import main

sys.exit(main())
