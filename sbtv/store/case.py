"""One computed case as it crosses study -> store -> report: :class:`CaseResult`.

A case is computed by :func:`sbtv.study.compute.run_case` (in this process, a worker
process or a Dask worker, so the result is picklable plain data), committed by
:meth:`sbtv.store.hdf5.ResultsWriter.write_case` and read back as
:class:`sbtv.store.hdf5.CaseRecord`. What a case holds is written here, once: the runner,
the writer and the benchmarks all read these fields and nothing else.

The result carries its case's identity (``case_id``: the hash of the resolved inputs,
the vehicle's values and sbtv's version among them, results/SCHEMA.md), so a result can
be committed only under the case it was computed for.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

STATUSES = ("ok", "warning", "partial", "failed")
"""A case's status: ``ok``; ``warning`` (a rating not determined, e.g. SI, with the reason
in ``error``); ``partial`` (some envelope points did not converge; the ratings cover the
converged ones); ``failed`` (no rating, every one NaN, the reason or traceback in
``error``)."""

RATING_KEYS = ("performance_index", "performance_index_acc", "steering_index",
               "steering_index_linear", "critical_speed", "ay_max", "ay_at_ax0", "ax_min",
               "ax_max")
"""Case ratings stored as attributes (SI units; NaN when not defined or failed; the
critical speed is NaN unless the SI word is "oversteer")."""

TABLES = ("envelope", "steering", "gradients", "ymd")
"""The point tables a case may hold, each a column table (:mod:`sbtv.store.tables`)."""

Table = Mapping[str, Any]
"""A column table: column name -> 1-D sequence, or 2-D array named by ``columns``."""


@dataclass(frozen=True)
class CaseResult:
    """What one case computed (or why it could not).

    Parameters
    ----------
    case_id : str
        The case's identity (:func:`sbtv.study.schema.case_id` of its inputs).
    status : str
        One of :data:`STATUSES`.
    error : str
        Why the status is not ``ok`` (reasons joined by "; ", or a traceback).
    wall_time : float
        Seconds the case took where it was computed (NaN when a worker was lost).
    scalars : dict[str, float]
        The ratings (:data:`RATING_KEYS`, SI units; NaN where not computed) and any
        bracket ratings; a failed case has every rating NaN, never 0 or a leftover.
    meta : dict[str, Any]
        Per-case facts stored as attributes (point counts, wheelbase, drag deceleration,
        the eigenvalue critical speeds, ...).
    columns : dict[str, list[str]]
        Names and units of the 2-D columns (``state``, ``inputs``, ``outputs`` and their
        ``*_units``) of the point tables.
    envelope, steering, gradients, ymd : Table or None
        The point tables (:data:`TABLES`), absent when not computed (``ymd``: the points of
        the case's yaw-moment diagrams, :func:`sbtv.study.compute.ymd_table`).
    steering_fit : dict[str, Any]
        The steering index's fit range, intercept and word.
    """

    case_id: str
    status: str
    error: str = ""
    wall_time: float = math.nan
    scalars: dict[str, float] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)
    columns: dict[str, list[str]] = field(default_factory=dict)
    envelope: Table | None = None
    steering: Table | None = None
    gradients: Table | None = None
    ymd: Table | None = None
    steering_fit: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"case status {self.status!r} is not one of {STATUSES}")
        if not isinstance(self.case_id, str) or not self.case_id:
            raise ValueError("a case result needs its case's id")
        if self.status == "failed":
            # a failed case has no rating: any key not given is NaN, so it reads back
            # as NaN like every other failure (never missing, never 0)
            for k in RATING_KEYS:
                self.scalars.setdefault(k, math.nan)
            if not self.error:
                raise ValueError("a failed case result needs its reason")

    @classmethod
    def failure(cls, case_id: str, error: str, wall_time: float = math.nan) -> CaseResult:
        """A failed case: ``error`` says why; every rating NaN."""
        return cls(case_id=case_id, status="failed", error=error, wall_time=wall_time,
                   scalars={k: math.nan for k in RATING_KEYS})

    @property
    def converged(self) -> bool:
        """Whether the case counts as done (``--resume`` retries only failed cases)."""
        return self.status != "failed"

    @property
    def n_points(self) -> int:
        """Envelope points the case attempted (0 when it failed before the envelope)."""
        return int(self.meta.get("n_points", 0))

    def tables(self) -> Iterator[tuple[str, Table]]:
        """(name, table) of every point table the case holds, in :data:`TABLES` order."""
        for name in TABLES:
            tab = getattr(self, name)
            if tab is not None:
                yield name, tab
