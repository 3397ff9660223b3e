"""The SQP's iteration report (after scipy's ``_trustregion_constr/report.py``): fixed
columns, one header and one row per iteration, written to the ``sbtv.solvers.sqp`` logger
at INFO when the solve's verbosity is at least 1."""

from __future__ import annotations

import logging
from typing import Any

LOG = logging.getLogger("sbtv.solvers.sqp")

COLUMNS: tuple[tuple[str, str, int, str], ...] = (
    ("iter", "iter", 4, "d"),
    ("objective", "f", 14, ".7e"),
    ("primal", "primal", 9, ".2e"),
    ("stat", "stationarity", 9, ".2e"),
    ("compl", "complementarity", 9, ".2e"),
    ("alpha", "alpha", 8, ".2e"),
    ("penalty", "penalty", 9, ".2e"),
    ("qp it", "qp_iterations", 6, "d"),
)
"""(header, row key, width, format) of each column; the step's kind and whether the
second-order correction was taken follow as text."""


class IterationReport:
    """Writes the table when ``verbosity >= 1``; otherwise does nothing."""

    def __init__(self, verbosity: int, logger: logging.Logger = LOG) -> None:
        self.on = verbosity >= 1
        self.log = logger

    @staticmethod
    def header() -> str:
        """The header line."""
        return " ".join(f"{h:>{w}}" for h, _, w, _ in COLUMNS) + "  step"

    @staticmethod
    def row(values: dict[str, Any], step: str) -> str:
        """One iteration's line (``values`` has every row key of COLUMNS)."""
        return " ".join(f"{values[k]:{w}{f}}" for _, k, w, f in COLUMNS) + f"  {step}"

    def start(self) -> None:
        """Log the header."""
        if self.on:
            self.log.info(self.header())

    def iteration(self, values: dict[str, Any], step: str) -> None:
        """Log one iteration."""
        if self.on:
            self.log.info(self.row(values, step))
