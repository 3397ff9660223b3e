"""Ctrl-C stops a run, also when it lands inside IPOPT.

CasADi's IPOPT interface runs Python's signal handler from inside the solve, catches the
KeyboardInterrupt it raises and returns a status (``NonIpopt_Exception_Thrown``,
``User_Requested_Stop``); sbtv then
recorded a failed point and went on (a study interrupted while IPOPT ran ended with rc 0
about half the time, and its file held a point that had only been interrupted).
"""

import os
import signal

import casadi as ca
import numpy as np
import pytest

from sbtv.solvers.base import interrupts_pass_through


@pytest.fixture(autouse=True)
def _sigint_is_python_s():
    """Python's own SIGINT handler for each test: a process started in the background by a
    non-interactive shell inherits SIGINT ignored (POSIX), and Python then leaves it so; a
    signal sent to it would do nothing and these tests would measure the shell, not sbtv."""
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, before)


class _SignalOnFirstIteration(ca.Callback):
    """An IPOPT iteration callback that sends this process SIGINT at the first iteration,
    so the signal arrives in the middle of the solve, every time."""

    def __init__(self, nx: int, ng: int) -> None:
        ca.Callback.__init__(self)
        self.nx, self.ng = nx, ng
        self.sent = False
        self.construct("signal_on_first_iteration", {})

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int):
        n = ca.nlpsol_out(i)
        if n in ("f",):
            return ca.Sparsity.scalar()
        if n in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if n in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        if not self.sent:
            self.sent = True
            os.kill(os.getpid(), signal.SIGINT)
        return [0]


def _solver():
    x = ca.SX.sym("x", 2)
    cb = _SignalOnFirstIteration(2, 1)
    return cb, ca.nlpsol("interrupted", "ipopt",
                         {"x": x, "f": (x[0] - 1) ** 4 + (x[1] + 2) ** 4, "g": x[0] + x[1]},
                         {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
                          "iteration_callback": cb})


def test_casadi_swallows_an_interrupt_inside_ipopt():
    """The behaviour this guards against (if CasADi changes it, the guard is moot)."""
    cb, solver = _solver()
    solver(x0=[1.0, 2.0])
    # no exception: the solve returns a status as if it had failed (which one depends on
    # where the signal lands: a Python callback or a CasADi evaluation)
    assert cb.sent and solver.stats()["return_status"] in ("User_Requested_Stop",
                                                            "NonIpopt_Exception_Thrown")


def test_the_interrupt_passes_through_the_solve():
    before = signal.getsignal(signal.SIGINT)
    cb, solver = _solver()
    with pytest.raises(KeyboardInterrupt, match="during a solve"):
        with interrupts_pass_through():
            solver(x0=[1.0, 2.0])
    assert cb.sent
    assert signal.getsignal(signal.SIGINT) is before  # restored


def test_a_solve_without_a_signal_returns_as_before():
    before = signal.getsignal(signal.SIGINT)
    x = ca.SX.sym("x", 2)
    solver = ca.nlpsol("plain", "ipopt", {"x": x, "f": ca.sumsqr(x - 1)},
                       {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes"})
    with interrupts_pass_through():
        sol = solver(x0=[0.0, 0.0])
    assert np.allclose(np.array(sol["x"]).ravel(), 1.0, atol=1e-6)
    assert signal.getsignal(signal.SIGINT) is before


def test_a_swallowed_interrupt_still_stops_the_run(tmp_path, monkeypatch):
    """Where a KeyboardInterrupt is swallowed (a weakref callback, a C extension), the
    handler's flag still stops the run after the case it was computing is committed."""
    from helpers import tiny_study, write_study

    from sbtv.errors import INTERRUPTED
    from sbtv.store import open_results
    from sbtv.study import load_study, runner

    study = load_study(write_study(tmp_path, tiny_study("swallowed", "50.0, 60.0, 70.0")))
    real = runner.run_case
    calls = []

    def swallowing(inputs):
        calls.append(inputs)
        if len(calls) == 2:
            INTERRUPTED.set()  # the handler ran; its exception went nowhere
        return real(inputs)

    monkeypatch.setattr(runner, "run_case", swallowing)
    out = tmp_path / "s.h5"
    INTERRUPTED.clear()
    try:
        with pytest.raises(KeyboardInterrupt):
            runner.run_study(study, out, executor="serial", quiet=True)
    finally:
        INTERRUPTED.clear()
    assert len(calls) == 2 and len(open_results(out).cases) == 2
