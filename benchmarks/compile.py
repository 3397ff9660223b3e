"""Compile benchmark: wall time and gcc's peak memory to compile one model structure on a
cold cache, against the monolithic Functions sbtv compiled before (a reference built and
compiled in the same run).

Run:  python benchmarks/compile.py [--structures default,self_centring,...]
      [--no-reference]

Structures: ``default`` (the thesis modes), ``self_centring`` (with the self-centring row,
cold), ``self_centring_after_default`` (the same once the default is in the cache, as for a
user who ran an envelope before ``--require self_centring``), ``all_in`` (the largest
architecture).

Per structure, in a fresh cache directory and a child process of its own (so gcc's peak
resident memory, read from the child's ``RUSAGE_CHILDREN``, is that structure's):

- ``sbtv``: what a cold ``sbtv envelope`` / study pays: building the full and the
  straight-line problems and compiling every Function their solvers need (the IPOPT oracle's
  parts, which the SQP composes too, and the SQP's line-search f and g), in parallel as
  :mod:`sbtv.solvers.jit` does;
- ``reference``: the same problems with one Jacobian, one Hessian and one SQP all-in-one
  Function per NLP, as compiled up to 2026-12-21.

Prints seconds, the largest gcc process (MB), the instruction count of the largest
Function, and the ratio sbtv / reference. Goals (issue #24): <= 30 s and <= 1 GB per
structure on an idle machine.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time

STRUCTURES = {
    "default": dict(self_centring=False, architecture=None),
    "self_centring": dict(self_centring=True, architecture=None),
    "self_centring_after_default": dict(self_centring=True, architecture=None, after="default"),
    "all_in": dict(self_centring=False, architecture="all_in"),
}
"""What is compiled (``after``: another structure compiled first, untimed, into the same
cache: what a user who ran the default envelope pays for ``--require self_centring``)."""
ALL_IN = {"name": "all_in", "front_steering": "sbtv", "rear_steering": "sbw",
          "front_drive": "individual", "rear_drive": "individual", "brakes": "by_wire"}
"""The largest architecture (studies/architectures.toml)."""


def _functions(structure: str, reference: bool) -> tuple[list, list[bool], float]:
    import casadi as ca

    from sbtv.model import default_vehicle
    from sbtv.model.architecture import from_table
    from sbtv.problem.qss import build_qss_problem

    veh = default_vehicle()
    spec = STRUCTURES[structure]
    arch = from_table(ALL_IN, "benchmarks/compile.py", "all_in") if spec["architecture"] \
        else None
    t0 = time.perf_counter()
    prob = build_qss_problem(veh, bool(spec["self_centring"]), arch, compile_now=False)
    if not reference:
        from sbtv.solvers.base import oracle_functions

        fns, cold = oracle_functions([prob.full.nlp, prob.straight.nlp])
        return fns, cold, time.perf_counter() - t0
    fns = []
    for nlp in (prob.full.nlp, prob.straight.nlp):
        d = ca.densify
        fg = ca.Function(f"{nlp.name}_sqp_fg", [nlp.x, nlp.p], [d(nlp.f), d(nlp.g)])
        x, p, f, g = nlp.x, nlp.p, nlp.f, nlp.g
        lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", nlp.ng)
        hess = ca.hessian(lam_f * f + ca.dot(lam_g, g), x)[0]
        lam = ca.SX.sym("lam", nlp.ng)
        h = ca.hessian(f + ca.dot(lam, g), x)[0]
        fns += [ca.Function(f"{nlp.name}_grad_f", [x, p], [f, ca.gradient(f, x)]),
                ca.Function(f"{nlp.name}_jac_g", [x, p], [g, ca.jacobian(g, x)]),
                ca.Function(f"{nlp.name}_hess_l", [x, p, lam_f, lam_g], [ca.triu(hess)]),
                ca.Function(f"{nlp.name}_sqp_all", [x, p, lam],
                            [d(f), d(g), d(ca.gradient(f, x)), d(ca.jacobian(g, x)), d(h)]),
                fg]
    return fns, [False] * len(fns), time.perf_counter() - t0


def _child(structure: str, reference: bool) -> None:
    from sbtv.solvers import jit

    fns, cold, build = _functions(structure, reference)
    todo = jit.uncached(fns, cold)
    t0 = time.perf_counter()
    jit.compiled_many(fns, cold)
    wall = time.perf_counter() - t0
    failed = {k: v for k, v in jit.LAST_FALLBACK.items() if "SBTV_JIT" not in v}
    pending = set(map(id, todo))
    todo_cold = [c for f, c in zip(fns, cold, strict=True) if id(f) in pending]
    sizes = [f.n_instructions() for f in fns if id(f) in pending]
    print(json.dumps({"build": build, "compile": wall, "functions": len(sizes),
                      "largest": max(sizes, default=0), "instructions": sum(sizes),
                      "estimate": jit.estimate_seconds(sizes, cold=todo_cold),
                      "peak_mb": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024,
                      "failed": failed}))


def _run(structure: str, reference: bool) -> dict:
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "SBTV_CACHE": cache, "SBTV_JIT": "1"}
        first = STRUCTURES[structure].get("after")
        names = [str(first), structure] if first else [structure]
        for name in names:  # each in its own process: gcc's peak is that structure's
            cmd = [sys.executable, __file__, "--child", name]
            if reference:
                cmd.append("--reference")
            out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
        return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--structures", default=",".join(STRUCTURES))
    ap.add_argument("--no-reference", action="store_true")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--reference", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child:
        _child(a.child, a.reference)
        return
    print(f"{'structure':15s} {'variant':10s} {'build s':>8s} {'compile s':>10s} "
          f"{'estimate s':>10s} {'gcc peak MB':>12s} {'functions':>9s} {'largest':>8s}")
    for name in a.structures.split(","):
        rows = {"sbtv": _run(name, False)}
        if not a.no_reference:
            rows["reference"] = _run(name, True)
        for variant, r in rows.items():
            print(f"{name:15s} {variant:10s} {r['build']:8.1f} {r['compile']:10.1f} "
                  f"{r['estimate']:10.1f} {r['peak_mb']:12.0f} {r['functions']:9d} "
                  f"{r['largest']:8d}" + (f"  FAILED {r['failed']}" if r["failed"] else ""))
        if "reference" in rows:
            print(f"{name:15s} ratio sbtv/reference: time "
                  f"{rows['sbtv']['compile'] / rows['reference']['compile']:.2f}, gcc peak "
                  f"{rows['sbtv']['peak_mb'] / rows['reference']['peak_mb']:.2f}")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
