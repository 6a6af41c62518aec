"""``python -m sumo_bridge.cli``: the same as ``lateral-study``."""

import sys

from . import main

sys.exit(main())
