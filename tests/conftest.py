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


@pytest.fixture
def interpreted(monkeypatch):
    """The test's Functions interpreted (``SBTV_JIT=0``). For a structure only such tests
    use (the four-motor and brake-by-wire ones; tests/test_architectures.py does the same
    per module): were one of its tests to compile it, which one paid its gcc (25-40 s)
    depended on where xdist sent the tests first, and a warm run on a compile cache left
    by a cold one compiled both again (2026-12-22: 294 s warm against 282 s cold). The
    compiled Functions equal the interpreted ones (tests/test_compile.py)."""
    monkeypatch.setenv("SBTV_JIT", "0")


@pytest.fixture(scope="session")
def default_envelope():
    """``default_envelope(mode, solver="ipopt")``: the bundled vehicle's envelope at 50 km/h,
    mu = 1, default settings, computed once per test run (per xdist worker) and shared by
    every file that checks it (it was computed again in test_envelope, test_failures and
    test_solvers_qss). Envelopes are read, never changed, by the tests."""
    import sbtv

    done = {}

    def get(mode, solver="ipopt"):
        if (mode, solver) not in done:
            done[mode, solver] = sbtv.envelope(mode=mode, speed_kph=50.0, mu=1.0,
                                               solver=solver)
        return done[mode, solver]

    return get


@pytest.fixture(scope="module")
def interpreted_ymd():
    """The yaw-moment diagram's own NLP interpreted (SBTV_JIT=0) in a module that uses it
    (``pytestmark``): only tests/test_ymd.py and tests/test_ymd_study.py build it, and
    compiling it cost 35 s of gcc in a cold CI run against 7 s more of evaluation in the two
    (2026-12-22, stop 39).
    The envelope problem of the bundled vehicle, which every other module shares in this
    process, is built compiled first, so it is not left interpreted for them; the compiled
    Functions equal the interpreted ones (tests/test_compile.py)."""
    from sbtv.api import get_problem

    get_problem(default_vehicle())
    mp = pytest.MonkeyPatch()
    mp.setenv("SBTV_JIT", "0")
    yield
    mp.undo()
