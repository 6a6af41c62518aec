import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))


@pytest.fixture(scope="session")
def wheel_env(tmp_path_factory):
    """The project installed from its freshly built wheel into a venv outside the checkout (tests/wheelenv.py)."""
    import wheelenv

    return wheelenv.build(tmp_path_factory.mktemp("wheel"))
