import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from sbtv.model import default_vehicle  # noqa: E402
from sbtv.model.vehicle import build_qss_model  # noqa: E402


@pytest.fixture(scope="session")
def vehicle():
    return default_vehicle()


@pytest.fixture(scope="session")
def model(vehicle):
    return build_qss_model(vehicle)
