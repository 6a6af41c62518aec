"""``python -m sumo_bridge.cli``: the same as ``lateral-study``."""

import sys

from . import main

if __name__ == "__main__":  # importing this module (the wheel test imports every module) runs nothing
    sys.exit(main())
