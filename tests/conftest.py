"""Shared fixtures (the test helpers are importable through pytest's ``pythonpath``), and
the compile announcements shown on the terminal: pytest captures the library's log, so on
a cold compile cache the suite would otherwise sit silent for minutes at its first tests."""

import logging

import pytest

from sbtv.model import default_vehicle
from sbtv.model.vehicle import build_qss_model


class _TerminalHandler(logging.Handler):
    """Writes ``sbtv.solvers.jit`` INFO records past pytest's capture, on their own line."""

    def __init__(self, config: pytest.Config) -> None:
        super().__init__(logging.INFO)
        self.config = config

    def emit(self, record: logging.LogRecord) -> None:
        reporter = self.config.pluginmanager.get_plugin("terminalreporter")
        capture = self.config.pluginmanager.get_plugin("capturemanager")
        if reporter is None or capture is None:
            return
        with capture.global_and_fixture_disabled():
            reporter.ensure_newline()
            reporter.write_line(f"sbtv: {record.getMessage()}", yellow=True)


def pytest_configure(config: pytest.Config) -> None:
    log = logging.getLogger("sbtv.solvers.jit")
    log.addHandler(_TerminalHandler(config))
    log.setLevel(logging.INFO)


@pytest.fixture(scope="session")
def vehicle():
    return default_vehicle()


@pytest.fixture(scope="session")
def model(vehicle):
    return build_qss_model(vehicle)
