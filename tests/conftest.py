"""Shared fixtures (the test helpers are importable through pytest's ``pythonpath``)."""

import pytest

from sbtv.model import default_vehicle
from sbtv.model.vehicle import build_qss_model


@pytest.fixture(scope="session")
def vehicle():
    return default_vehicle()


@pytest.fixture(scope="session")
def model(vehicle):
    return build_qss_model(vehicle)
