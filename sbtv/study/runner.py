"""Running a study on an executor and writing its HDF5 file.

Executors: ``serial``; ``processes`` (local worker processes, one per core, the
default); ``dask`` (a ``distributed`` cluster: ``scheduler="tcp://host:port"``, or
a LocalCluster when no scheduler is given). Each finished case is committed to
the results file before the next result is taken (see :mod:`sbtv.store.hdf5`);
``resume=True`` computes only the cases the file lacks. A case that raises, or
whose worker process dies, is recorded as a failed case and the study goes on.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np

from sbtv.errors import ConfigError
from sbtv.store.hdf5 import ResultsWriter, open_results
from sbtv.study.compute import run_case
from sbtv.study.schema import METRICS, Case, Study

EXECUTORS = ("serial", "processes", "dask")
_METRIC_ATTR = {"pi": "performance_index", "pi_acc": "performance_index_acc",
                "si": "steering_index", "ay_max": "ay_max"}


@dataclass
class RunSummary:
    """What a run did."""

    path: str
    computed: int
    skipped: int
    failed: int
    wall_time: float


def _failed(error: str) -> dict[str, Any]:
    return {"status": "failed", "error": error, "wall_time": float("nan"), "scalars": {}}


def _serial(cases: list[Case], workers: int, scheduler: str | None
            ) -> Iterator[tuple[Case, dict[str, Any]]]:
    for c in cases:
        yield c, run_case(c.inputs)


def _processes(cases: list[Case], workers: int, scheduler: str | None
               ) -> Iterator[tuple[Case, dict[str, Any]]]:
    ctx = get_context("spawn")  # CasADi/IPOPT state is not shared with a forked parent
    pending = list(cases)
    suspects: list[Case] = []
    while pending:
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx)
        futs: dict[Future, Case] = {}
        queue = list(pending)
        broken = False
        try:
            while queue or futs:
                while queue and len(futs) < 2 * workers:
                    c = queue.pop(0)
                    futs[pool.submit(run_case, c.inputs)] = c
                done, _ = wait(futs, return_when=FIRST_COMPLETED)
                for fut in done:
                    c = futs.pop(fut)
                    try:
                        res = fut.result()
                    except BrokenProcessPool:
                        broken = True
                        suspects.append(c)
                        continue
                    pending.remove(c)
                    yield c, res
                if broken:
                    suspects.extend(futs.values())
                    break
        finally:
            pool.shutdown(wait=not broken, cancel_futures=True)
        if broken:
            # a worker died: run each suspect alone once; a second death marks it failed
            seen: set[str] = set()
            for c in suspects:
                if c.case_id in seen:
                    continue
                seen.add(c.case_id)
                with ProcessPoolExecutor(max_workers=1, mp_context=ctx) as solo:
                    try:
                        res = solo.submit(run_case, c.inputs).result()
                    except BrokenProcessPool:
                        res = _failed("the worker process died (killed or crashed) while "
                                      "computing this case, twice")
                pending.remove(c)
                yield c, res
            suspects = []


def _dask(cases: list[Case], workers: int, scheduler: str | None
          ) -> Iterator[tuple[Case, dict[str, Any]]]:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ConfigError("<command line>", "--executor dask",
                          "the Dask extra: pip install 'sbtv[dask]'") from None
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    try:
        futs = {client.submit(run_case, c.inputs, key=f"case-{c.case_id}", pure=False): c
                for c in cases}
        for fut in as_completed(futs):
            c = futs[fut]
            try:
                res = fut.result()
            except Exception as exc:  # KilledWorker and friends: a failed case
                res = _failed(f"Dask worker failure: {type(exc).__name__}: {exc}")
            yield c, res
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


_EXEC: dict[str, Callable[..., Iterator[tuple[Case, dict[str, Any]]]]] = {
    "serial": _serial, "processes": _processes, "dask": _dask}


def run_study(study: Study, out: str | Path, executor: str = "processes",
              workers: int | None = None, scheduler: str | None = None, resume: bool = False,
              overwrite: bool = False, quiet: bool = False) -> RunSummary:
    """Compute every case of ``study`` into ``out`` (see module docstring)."""
    if executor not in EXECUTORS:
        raise ConfigError("<command line>", "--executor", f"one of {list(EXECUTORS)}",
                          executor)
    workers = workers or os.cpu_count() or 1
    t0 = time.perf_counter()
    with ResultsWriter(out, study, resume=resume, overwrite=overwrite) as writer:
        todo = [c for c in study.cases if c.case_id not in writer.done]
        skipped = len(study.cases) - len(todo)
        bar = None
        if not quiet:
            from tqdm import tqdm

            bar = tqdm(total=len(todo), unit="case", desc=study.name, dynamic_ncols=True)
        points = failed = 0
        for case, res in _EXEC[executor](todo, workers, scheduler):
            writer.write_case(case, res)
            if res["status"] != "ok":
                failed += 1
            points += int(res.get("meta", {}).get("n_points", 0))
            if bar is not None:
                bar.set_postfix(points=points, failed=failed)
                bar.update(1)
            elif quiet:
                print(f"[{study.name}] {case.label}: {res['status']} "
                      f"({res.get('wall_time', float('nan')):.1f} s)", flush=True)
        if bar is not None:
            bar.close()
        tables = sensitivity_tables(study, out)
        writer.write_tables(tables, grid_index(study))
    return RunSummary(str(out), len(todo), skipped, failed, time.perf_counter() - t0)


def sensitivity_tables(study: Study, path: str | Path) -> dict[str, list[dict[str, Any]]]:
    """Central finite-difference sensitivity tables from the stored case ratings."""
    res = open_results(path)
    tables: dict[str, list[dict[str, Any]]] = {}
    for name, spec in study.sensitivity_cases.items():
        rows = []
        for e in spec["entries"]:
            if spec["method"] == "exact":
                rows.extend(_exact_rows(res, e, spec["metrics"]))
                continue
            vals = {tag: res.cases[e[tag]].attrs if e[tag] in res.cases else {}
                    for tag in ("base", "minus", "plus")}
            for metric in spec["metrics"]:
                attr = _METRIC_ATTR[metric]
                m0, mm, mp = (float(vals[t].get(attr, np.nan)) for t in ("base", "minus", "plus"))
                h = e["step"]
                rows.append(_row(e, metric, m0, mm, mp, (mp - mm) / (2 * h), 0.5 * (mp - mm),
                                 spec["method"]))
        tables[name] = rows
    return tables


def _row(e: dict[str, Any], metric: str, m0: float, mm: float, mp: float, deriv: float,
         diff: float, method: str) -> dict[str, Any]:
    p0 = e["base_value"]
    return {"parameter": e["parameter"], "unit": e["unit"], "mode": e["mode"],
            "speed_kph": e["speed_kph"], "mu": e["mu"], "base_value": p0, "step": e["step"],
            "metric": metric, "value": m0, "value_minus": mm, "value_plus": mp,
            "derivative": deriv, "difference": diff,
            "difference_percent": 100 * diff / m0 if m0 else np.nan,
            "elasticity": deriv * p0 / m0 if m0 else np.nan, "method": method}


def _exact_rows(res: Any, e: dict[str, Any], metrics: list[str]) -> list[dict[str, Any]]:
    """Rows of an exact sensitivity: derivative from the base case's own solution; the
    'difference' is the first-order change for a 5 % step of the parameter (or of 1 unit
    where it is zero)."""
    c = res.cases.get(e["base"])
    out = []
    for metric in metrics:
        m0 = float(c.attrs.get(_METRIC_ATTR[metric], np.nan)) if c else np.nan
        deriv = np.nan
        if c is not None and c.gradients:
            names = list(c.gradients["parameter"])
            if e["parameter"] in names:
                deriv = float(c.gradients[metric][names.index(e["parameter"])])
        h = 0.05 * abs(e["base_value"]) or 1.0
        out.append(_row({**e, "step": h}, metric, m0, np.nan, np.nan, deriv, deriv * h,
                        "exact"))
    return out


def grid_index(study: Study) -> dict[str, Any] | None:
    """Grid cases indexable by parameter values (parameters, values matrix, ids, modes)."""
    gt = study.raw.get("grid")
    if not gt:
        return None
    params = list(gt["parameters"])
    ids, vals, modes = [], [], []
    for c in study.cases:
        if c.kind != "grid":
            continue
        ids.append(c.case_id)
        modes.append(c.mode)
        vals.append([c.inputs["overrides"].get(p, study.vehicle.get(p)) for p in params])
    return {"parameters": params, "values": vals, "case_ids": ids, "modes": modes}


__all__ = ["EXECUTORS", "METRICS", "RunSummary", "run_study", "sensitivity_tables"]
