"""How long a study will take, told before it runs (``sbtv run --dry-run``).

The estimate adds the compilations the study's model structures still need on this machine
(their instruction counts against the compile cache, :func:`sbtv.solvers.jit.estimate_seconds`)
to the cases' solve time: each case's envelope at :data:`ENVELOPE_SECONDS`, its steering
characteristic at :data:`STEERING_SECONDS` and its yaw-moment diagrams' grid points at
:data:`YMD_POINT_SECONDS`, spread over the workers. The per-case figures are
measurements (``python benchmarks/envelope.py``, README), so a study with unusual settings
(many more points, a slow solver) takes longer than said.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import Any

ENVELOPE_SECONDS = 0.45
"""One case's envelope at the default settings, compiled, stability included: 0.36-0.7 s per
case in the studies' results files (``wall_time``; quickstart, thesis/friction,
architectures; 2026-12-21), the heavier architectures at the top."""
STEERING_SECONDS = 0.1
"""One steering characteristic of 10 points, on top of its envelope."""
YMD_POINT_SECONDS = 0.012
"""One yaw-moment-diagram grid point with its share of trims, limit and authority: 7.7-14
ms of CPU a point over 15 x 15 diagrams (``python benchmarks/ymd.py``, 2026-12-22), the
diagrams with points past the feasible edge at the top."""
SETUP_SECONDS = 1.4
"""What a worker pays once per model structure it meets: building the graphs, loading the
compiled libraries, composing the oracles (a worker's first case of a structure took
1.3-1.9 s against 0.4-0.7 s for the next)."""
STARTUP_SECONDS = 1.5
"""Importing sbtv and starting the worker pool."""
INTERPRETED_FACTOR = 2.5
"""Each envelope without compiled functions (``SBTV_JIT=0``): 0.44 s against 0.17 s with
sqp-daqp, 0.50 s against 0.25 s with IPOPT (measured 2026-12-21)."""


@dataclass(frozen=True)
class Estimate:
    """The parts of a study's expected wall time (s)."""

    cases: int
    workers: int
    solve: float
    compile: float
    structures_to_compile: int

    @property
    def total(self) -> float:
        """Compiling, then the cases over the workers."""
        return self.compile + self.solve

    def text(self) -> str:
        """One line for the command line."""
        from sbtv.units import plural

        total = f"{self.total:.0f}" if self.total >= 10 else f"{self.total:.1f}"
        line = (f"estimated time: about {total} s ({plural(self.cases, 'case')} on "
                f"{plural(self.workers, 'worker')}")
        if self.structures_to_compile:
            line += (f", after ~{self.compile:.0f} s compiling "
                     f"{plural(self.structures_to_compile, 'model structure')} new to this "
                     "machine's cache")
        return line + "; a loaded machine takes longer)"


def _ymd_seconds(table: dict[str, Any] | None) -> float:
    """A case's yaw-moment diagrams: their grid points at :data:`YMD_POINT_SECONDS`."""
    if not table:
        return 0.0
    n = 0
    for kind in table.get("kinds", []):
        pre = "radius_" if kind == "constant_radius" else ""
        steers = max(len(table.get(pre + "steer_deg", [])),
                     len(table.get(pre + "torque_difference", [])))
        n += len(table.get("beta_deg", [])) * steers
    return n * YMD_POINT_SECONDS


def estimate(study: Any, workers: int | None = None) -> Estimate:
    """The expected wall time of ``study`` (an expanded :class:`~sbtv.study.schema.Study`)
    with ``workers`` processes (default: this machine's cores, at most the cases)."""
    from sbtv.api import resolve_vehicle
    from sbtv.model.architecture import resolve
    from sbtv.problem.qss import QSSStructure, build_qss_problem
    from sbtv.solvers import jit
    from sbtv.solvers.base import jit_enabled, oracle_functions
    from sbtv.study.schema import case_architecture

    cases = list(study.cases)
    k = max(1, min(workers or os.cpu_count() or 1, len(cases) or 1))
    per = [ENVELOPE_SECONDS + (STEERING_SECONDS if c.inputs.get("steering") else 0.0)
           + _ymd_seconds(c.inputs.get("ymd")) for c in cases]
    compiled = jit_enabled()
    seconds, structures = 0.0, 0
    by_structure: dict[Any, int] = {}
    known: dict[str, Any] = {}
    for c in cases:
        sc = (c.inputs.get("envelope") or {}).get("require") == "self_centring"
        # a structure depends on the vehicle file, the architecture and the structural
        # (text) overrides only: a numeric override never changes it, so a grid of 1e4
        # values resolves its vehicle once, not 1e4 times
        text = {k: v for k, v in c.inputs["overrides"].items() if isinstance(v, str)}
        group = json.dumps([c.inputs["vehicle"], c.inputs["mode"],
                            c.inputs.get("architecture"), sc, text], sort_keys=True)
        if group not in known:
            veh = resolve_vehicle(c.inputs["vehicle"], c.inputs["overrides"])
            arch = resolve(case_architecture(c.inputs), veh)
            known[group] = (QSSStructure.of(veh, sc, arch), veh, arch)
        key, veh, arch = known[group]
        by_structure[key] = by_structure.get(key, 0) + 1
        if not compiled or by_structure[key] > 1:
            continue
        prob = build_qss_problem(veh, sc, arch, compile_now=False)  # the graphs only
        nlps = [prob.full.nlp, prob.straight.nlp]
        if c.inputs.get("ymd"):  # and the yaw-moment diagrams' own NLP (sbtv.problem.ymd)
            from sbtv.problem.ymd import build_ymd_problem

            plain = prob if not sc else build_qss_problem(veh, False, arch, compile_now=False)
            nlps.append(build_ymd_problem(plain.model).nlp)
        fns, cold = oracle_functions(nlps)
        todo = set(map(id, jit.uncached(fns, cold)))
        pending = [(f.n_instructions(), c) for f, c in zip(fns, cold, strict=True)
                   if id(f) in todo]
        if pending:
            structures += 1
            seconds += jit.estimate_seconds([n for n, _ in pending], cold=[c for _, c in pending])
    setup = SETUP_SECONDS * sum(min(k, n) for n in by_structure.values())
    solve = STARTUP_SECONDS + (sum(per) * (1.0 if compiled else INTERPRETED_FACTOR)
                               + setup) / k
    return Estimate(len(cases), k, solve, seconds, structures)
