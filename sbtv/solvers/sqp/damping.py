"""Levenberg-type damping of the SQP's quadratic model: tau I added to the convexified
Hessian, which acts like a trust region on poorly curved models (N&W §10.3 for the idea
in least squares; the schedule and its measurements: docs/solver-tuning.md)."""

from __future__ import annotations

import numpy as np

from sbtv.solvers.sqp.settings import TAU_DOWN, TAU_MIN, TAU_STALL, TAU_UP


class Damping:
    """The damping tau: TAU_MIN in the first iteration, TAU_UP-fold after a backtracked
    step (when ``after_backtrack``), TAU_DOWN-fold lower (to zero below TAU_MIN) after a
    full one, and TAU_STALL-fold (from at least TAU_MIN) to retry a failed line search or
    to look further while an elastic step makes no progress."""

    def __init__(self, after_backtrack: bool = True) -> None:
        self.tau = TAU_MIN
        self.after_backtrack = after_backtrack

    def apply(self, B: np.ndarray) -> np.ndarray:
        """B + tau I (B itself when tau = 0)."""
        return B + self.tau * np.eye(B.shape[0]) if self.tau > 0 else B

    def stall(self) -> None:
        """Much more curvature: a shorter, better-conditioned step."""
        self.tau = max(TAU_MIN, self.tau) * TAU_STALL

    def after_step(self, alpha: float) -> None:
        """Update after an accepted step of length ``alpha``."""
        if alpha < 1.0 and self.after_backtrack:
            self.tau = max(TAU_MIN, self.tau * TAU_UP)
        else:
            self.tau = self.tau / TAU_DOWN if self.tau > TAU_MIN else 0.0
