"""QP subproblems of the SQP and their back-ends, registered by name.

Layout after qpsolvers' own: the data (:mod:`.data`), one module per back-end
(:mod:`.osqp_`, :mod:`.proxqp_`, :mod:`.qpsolvers_`), and this registry; a back-end is any
object with the :class:`QPBackend` protocol, made by a factory registered with
:func:`register_backend`.

The SQP poses every subproblem in CasADi's two-sided form and multiplier
convention (:class:`QPData`):

    min 1/2 d^T B d + q^T d   s.t.  A_eq d = b_eq,  l_in <= A_in d <= u_in,
                                    l_box <= d <= u_box,
    stationarity  B d + q + A_eq^T y + A_in^T z + z_box = 0,

with z, z_box > 0 at an upper and < 0 at a lower bound.

Back-ends:

* every solver of ``qpsolvers`` (one call of :func:`qpsolvers.solve_problem` per
  QP). qpsolvers' own convention is ``P x + q + A^T y + G^T z + z_box = 0`` with
  ``z >= 0`` for ``G x <= h`` and ``z_box < 0`` at an active lower bound, so the
  two-sided rows are split into ``A_in d <= u`` and ``-A_in d <= -l`` and
  ``z = z_upper - z_lower``; y and z_box carry over unchanged (checked by
  ``tests/test_qp.py``);
* ``proxqp`` directly through ``proxsuite.proxqp.dense.QP``, because qpsolvers
  cannot set ProxSuite's infeasibility threshold ``eps_primal_inf`` (at its
  default 1e-4 it declared feasible SQP subproblems infeasible here) nor pass a
  dual warm start to the object API. It uses the same two-sided form natively;
* ``osqp`` directly through ``osqp.OSQP`` (:class:`OsqpDirect`), because qpsolvers sets
  OSQP up from scratch for every QP and warm-starts the primal only; the adapter keeps
  one solver object per QP shape (numeric updates), warm-starts primal and dual, and
  stages its tolerances. ``proxqp-qpsolvers`` and ``osqp-qpsolvers`` are the plain
  qpsolvers paths, against which ``tests/test_qp.py`` checks both adapters.

qpsolvers' :class:`qpsolvers.Problem` / :class:`qpsolvers.Solution` are the exchange
format: :meth:`QPData.to_problem` and :meth:`QPResult.from_solution` /
:meth:`QPResult.to_solution` convert losslessly (tested), the SQP keeps the two-sided
form internally because its bookkeeping (SOC, elastic rows, multiplier updates) is
row by row.

Every result's residuals are recomputed here (qpsolvers returns ``x`` even when
``found`` is False): a QP counts as solved only if they are small.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

from sbtv.errors import SolverError
from sbtv.solvers.qp.data import QP_ACCEPT, QP_INEXACT, QP_TOL, QPData, QPResult, finish_result

__all__ = ["QP_ACCEPT", "QP_INEXACT", "QP_TOL", "QPBackend", "QPData", "QPResult",
           "finish_result", "installed_qp_backends", "qp_backend", "register_backend",
           "reset_backend"]


class QPBackend(Protocol):
    """What the SQP needs of a QP back-end."""

    name: str

    def solve(self, data: QPData, warm: QPResult | None = None) -> QPResult:
        """Solve one QP (warm-started from ``warm`` when given); the result's residuals
        are recomputed by :func:`finish_result`."""
        ...


def reset_backend(backend: QPBackend) -> None:
    """Clear whatever state a back-end keeps between QPs (its ``reset()``, if it has one):
    the SQP does this at the start of every solve, so that no solve depends on another."""
    reset = getattr(backend, "reset", None)
    if callable(reset):
        reset()


_FACTORIES: dict[str, tuple[Callable[[], QPBackend], str]] = {}
"""Back-end name -> (factory, the qpsolvers name whose installation it needs)."""


def register_backend(name: str, factory: Callable[[], QPBackend], needs: str) -> None:
    """Register a QP back-end under ``name``; ``needs`` is the qpsolvers solver name that
    must be installed for it."""
    _FACTORIES[name] = (factory, needs)


def _direct_osqp() -> QPBackend:
    from sbtv.solvers.qp.osqp_ import OsqpDirect

    return OsqpDirect()


def _direct_proxqp() -> QPBackend:
    from sbtv.solvers.qp.proxqp_ import ProxqpDirect

    return ProxqpDirect()


def _direct_daqp() -> QPBackend:
    from sbtv.solvers.qp.daqp_ import DaqpDirect

    return DaqpDirect()


register_backend("osqp", _direct_osqp, "osqp")
register_backend("proxqp", _direct_proxqp, "proxqp")
register_backend("daqp", _direct_daqp, "daqp")


def qp_backend(name: str) -> QPBackend:
    """A fresh QP back-end by name: a registered one (``osqp``, ``proxqp`` and ``daqp`` are
    the direct adapters), or ``<solver>`` / ``<solver>-qpsolvers`` for the plain qpsolvers
    path of any installed qpsolvers solver."""
    import qpsolvers

    from sbtv.solvers.qp.qpsolvers_ import QpsolversBackend

    if name in _FACTORIES:
        factory, needs = _FACTORIES[name]
        if needs not in qpsolvers.available_solvers:
            raise SolverError(f"QP back-end '{name}' needs the qpsolvers solver '{needs}': "
                              f"pip install 'qpsolvers[{needs}]'")
        return factory()
    base = name.removesuffix("-qpsolvers")
    if base not in qpsolvers.available_solvers:
        raise SolverError(f"QP back-end '{base}' is not installed; qpsolvers has "
                          f"{sorted(qpsolvers.available_solvers)} (pip install "
                          f"'qpsolvers[{base}]')")
    return QpsolversBackend(base)


def installed_qp_backends() -> list[str]:
    """qpsolvers back-ends installed here that accept dense QPs with box bounds."""
    import qpsolvers

    return sorted(qpsolvers.available_solvers)
