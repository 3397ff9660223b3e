"""Steering characteristic, steering index and critical speed (thesis ch. 4.2 and 6).

At a_x = 0 (eq. 6.2) the rack position is imposed (eq. 6.3) at ``n_points``
equidistant values in [0, u_max] (eq. 6.4), u_max being the rack position of the
a_y-at-a_x=0 envelope point, and each point maximises a_y like an envelope point.
The first point (u = 0) is the straight-line equilibrium. The slip-angle
difference alpha_f - alpha_r (eq. 4.2, axle means of the wheel slip angles) is
plotted over a_y; the steering index SI (eq. 4.5) is the slope of a least-squares
line through the points with ``a_y <= fit_fraction * a_y,end`` (the linear range;
the fraction is a setting and the range used is stored). The critical speed
follows eq. (4.11), v_crit = sqrt(l / -SI), for SI < 0 only.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from sbtv.problem.envelope import EnvelopeComputer, PointResult

FIT_FRACTION = 0.5
"""Default upper end of the SI fit range as a fraction of the end point's a_y."""
MIN_FIT_POINTS = 3
"""Fewest points a steering-index fit accepts."""


@dataclass
class SteeringCharacteristic:
    """Steering behaviour of one vehicle, mode and operating point."""

    mode: str
    speed: float
    mu: float
    wheelbase: float
    points: list[PointResult]
    steering_index: float
    """SI (rad per m/s^2); > 0 understeer, < 0 oversteer (eqs. 4.6, 4.7)."""
    fit_intercept: float
    fit_range: tuple[float, float]
    """(a_y,min, a_y,max) of the points used in the fit (m/s^2)."""
    fit_points: int

    @staticmethod
    def slip_angle_difference(p: PointResult) -> float:
        """alpha_f - alpha_r of a point (rad), eq. (4.2)."""
        o = p.outputs
        return 0.5 * (o["slip_angle1"] + o["slip_angle2"]) - 0.5 * (
            o["slip_angle3"] + o["slip_angle4"])

    @property
    def critical_speed(self) -> float:
        """v_crit = sqrt(l / -SI) (m/s) for an oversteering vehicle, eq. (4.11); inf else."""
        return critical_speed(self.steering_index, self.wheelbase)

    @property
    def complete(self) -> bool:
        """True when every point converged."""
        return all(p.success for p in self.points)

    def plot(self, path: str | None = None, ax: Any = None) -> Any:
        """alpha_f - alpha_r over a_y with the fitted line."""
        from sbtv.problem.plotting import plot_steering

        return plot_steering(self, path=path, ax=ax)


def critical_speed(si: float, wheelbase: float) -> float:
    """Eq. (4.11): sqrt(l / -SI) for SI < 0 (m/s), ``inf`` for SI >= 0."""
    if not np.isfinite(si) or si >= 0:
        return float("inf")
    return float(np.sqrt(wheelbase / -si))


def fit_steering_index(ay: np.ndarray, dalpha: np.ndarray, fit_fraction: float = FIT_FRACTION
                       ) -> tuple[float, float, tuple[float, float], int]:
    """Least-squares slope of alpha_f - alpha_r over a_y in the linear range.

    Returns (SI, intercept, (a_y lo, a_y hi), number of points); SI is nan when
    fewer than :data:`MIN_FIT_POINTS` points lie in the range.
    """
    ay, da = np.asarray(ay, float), np.asarray(dalpha, float)
    if ay.size == 0:
        return float("nan"), float("nan"), (float("nan"), float("nan")), 0
    top = fit_fraction * np.max(ay)
    sel = ay <= top + 1e-12
    if sel.sum() < MIN_FIT_POINTS:
        return float("nan"), float("nan"), (float("nan"), float("nan")), int(sel.sum())
    slope, icpt = np.polyfit(ay[sel], da[sel], 1)
    return float(slope), float(icpt), (float(ay[sel].min()), float(ay[sel].max())), int(sel.sum())


def compute_steering(comp: EnvelopeComputer, ax0: PointResult, n_points: int = 10,
                     fit_fraction: float = FIT_FRACTION) -> SteeringCharacteristic:
    """Steering characteristic continued from an a_y-at-a_x=0 point ``ax0``."""
    u_max = ax0.state["rack"]
    # the first point is trivial (thesis 6.2): straight running, a_y = 0 and no slip
    # angle difference; it is the straight-line equilibrium, not an optimisation
    # (maximising a_y with the rack centred has the single feasible value a_y = 0)
    origin = comp.solve_straight(0.0, None, "steering", brake_free=False)
    pts: list[PointResult] = [origin]
    cur = origin
    for k in range(1, n_points + 1):
        u = u_max * k / n_points
        p = comp.solve_full(0.0, cur, "steering", rack=u)
        if not p.success and cur is not ax0:
            p2 = comp.solve_full(0.0, ax0, "steering", rack=u)
            if p2.success:
                p2.attempts = 2
                p = p2
        pts.append(p)
        if p.success:
            cur = p
    ok = [p for p in pts if p.success]
    si, icpt, rng, n = fit_steering_index(
        np.array([p.ay for p in ok]),
        np.array([SteeringCharacteristic.slip_angle_difference(p) for p in ok]), fit_fraction)
    return SteeringCharacteristic(mode=comp.mode, speed=comp.speed, mu=comp.mu,
                                  wheelbase=comp.veh.wheelbase, points=pts, steering_index=si,
                                  fit_intercept=icpt, fit_range=rng, fit_points=n)
