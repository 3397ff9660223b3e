"""Running a study on an executor and writing its HDF5 file.

Executors: ``serial``; ``processes`` (local worker processes, one per core, the
default); ``dask`` (a ``distributed`` cluster: ``scheduler="tcp://host:port"``, or
a LocalCluster when no scheduler is given). Each finished case is committed to
the results file before the next result is taken (see :mod:`sbtv.store.hdf5`);
``resume=True`` computes only the cases the file lacks. A case that raises, or
whose worker process dies, is recorded as a failed case and the study goes on.
"""

from __future__ import annotations

import logging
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

from sbtv.conventions import EXECUTORS
from sbtv.errors import ConfigError, SbtvError, raise_if_interrupted
from sbtv.store.case import CaseResult
from sbtv.store.hdf5 import Results, ResultsWriter, open_results
from sbtv.study.compute import installed_vehicle, run_case
from sbtv.study.optimise import CACHE_DECIMALS, Evaluation, OptimisationSpec, optimise
from sbtv.study.schema import METRICS, Case, Study
from sbtv.study.uncertainty import study_tables

_METRIC_ATTR = {"pi": "performance_index", "pi_acc": "performance_index_acc",
                "si": "steering_index", "ay_max": "ay_max"}

LOG = logging.getLogger(__name__)


@dataclass
class RunSummary:
    """What a run did."""

    path: str
    computed: int
    skipped: int
    failed: int
    wall_time: float
    warnings: int = 0
    """Cases stored with status "warning" (computed, but a rating is not determined, e.g.
    SI); they are not failures and do not change the exit code."""
    partial: int = 0
    """Cases stored with status "partial" (some envelope points did not converge; the
    ratings cover the converged ones)."""

    @property
    def exit_code(self) -> int:
        """The rule of ``sbtv run``'s exit code: 1 when any case of this run failed or is
        partial (or an optimisation found no valid point), else 0; warnings do not count."""
        return 1 if self.failed or self.partial else 0


def _serial(cases: list[Case], workers: int, scheduler: str | None
            ) -> Iterator[tuple[Case, CaseResult]]:
    for c in cases:
        yield c, run_case(c.inputs)


def _worker_init() -> None:
    """Start of every local worker process: it dies with the run (Linux PR_SET_PDEATHSIG, so
    a killed run leaves no orphans computing) and leaves SIGINT to the run, which stops
    the workers itself (an IPOPT solve interrupted in a worker raises KeyboardInterrupt)."""
    import ctypes
    import signal

    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):  # not Linux: workers end when their pipe closes
        pass
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _stop(pool: ProcessPoolExecutor) -> None:
    """Kill the pool's workers at once (an interrupt: nothing they compute is wanted)."""
    for proc in list(getattr(pool, "_processes", {}).values()):  # the executor's own
        proc.kill()
    pool.shutdown(wait=False, cancel_futures=True)


def _processes(cases: list[Case], workers: int, scheduler: str | None
               ) -> Iterator[tuple[Case, CaseResult]]:
    # fork: workers start in milliseconds with sbtv and CasADi already imported (spawn cost
    # ~2 s per worker here, which dominated short studies). The parent has built no NLP
    # and runs no threads at this point, so nothing unsafe is inherited.
    ctx = get_context("fork" if "fork" in _start_methods() else "spawn")
    pending = list(cases)
    suspects: list[Case] = []
    while pending:
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx,
                                   initializer=_worker_init)
        futs: dict[Future, Case] = {}
        queue = list(pending)
        broken = False
        try:
            while queue or futs:
                while queue and len(futs) < 2 * workers:
                    c = queue.pop(0)
                    try:
                        futs[pool.submit(run_case, c.inputs)] = c
                    except BrokenProcessPool:  # a worker died since the last wait: the
                        queue.insert(0, c)     # case was never sent; the pool is rebuilt
                        broken = True
                        break
                if broken:
                    suspects.extend(futs.values())
                    break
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
        except BaseException:  # an interrupt (or the consumer stopped): stop at once
            _stop(pool)
            raise
        finally:
            if broken:
                # a broken pool's other workers are killed too: their cases are re-run
                # alone below, and a worker left writing its result into a pipe nobody
                # reads would block the interpreter's exit (seen: pytest hung after its
                # summary, twice in one day)
                _stop(pool)
            else:
                pool.shutdown(wait=True, cancel_futures=True)
        if broken:
            # a worker died: run each suspect alone once; a second death marks it failed
            seen: set[str] = set()
            for c in suspects:
                if c.case_id in seen:
                    continue
                seen.add(c.case_id)
                with ProcessPoolExecutor(max_workers=1, mp_context=ctx,
                                         initializer=_worker_init) as solo:
                    try:
                        res = solo.submit(run_case, c.inputs).result()
                    except BrokenProcessPool:
                        # recorded failed, with NaN ratings like any other failure
                        res = CaseResult.failure(c.case_id, "the worker process died "
                                                 "(killed or crashed) while computing this "
                                                 "case, twice")
                pending.remove(c)
                yield c, res
            suspects = []


def _start_methods() -> list[str]:
    import multiprocessing

    return multiprocessing.get_all_start_methods()


SCHEDULER_TIMEOUT = 10.0
"""Seconds to reach a Dask scheduler before ``--scheduler`` counts as wrong."""


def _connect(client_cls: Any, address: str) -> Any:
    """A Dask client of the scheduler at ``address`` (``tcp://host:port``), or a ConfigError
    saying what is wrong with the address."""
    import re

    if not re.fullmatch(r"(tcp|tls|inproc|ucx)://[^\s/:]+(:\d+)?|[^\s/:]+:\d+", address):
        raise ConfigError("<command line>", "--scheduler", "a scheduler address such as "
                          "tcp://127.0.0.1:8786", address)
    try:
        return client_cls(address, timeout=SCHEDULER_TIMEOUT)
    except (OSError, TimeoutError) as exc:
        raise ConfigError("<command line>", "--scheduler", f"a reachable Dask scheduler "
                          f"(none answered within {SCHEDULER_TIMEOUT:g} s: {exc})",
                          address) from None


WORKER_START_TIMEOUT = 60.0
"""Seconds for a local Dask cluster's workers to come up (they take 1-2 s). A worker forked
from a process with threads can hang as it starts (seen once in the full suite: the cluster
waited 15 minutes for its second worker, and the run with it); the cluster is then started
again with spawned workers."""


CLUSTER_CLOSE_TIMEOUT = 10.0
"""Seconds a local cluster that failed to start gets to close; its worker processes are
then killed (a loaded machine took longer to close a half-started cluster, and the time-out
ended the run, leaving its workers behind)."""


def _close_local(client: Any, cluster: Any, before: set[Any]) -> None:
    """Close a local cluster that did not start; if it does not close within
    CLUSTER_CLOSE_TIMEOUT, kill the Dask worker processes started since ``before`` (this
    process's children when the cluster was created)."""
    import multiprocessing

    try:
        client.close()
        cluster.close(timeout=CLUSTER_CLOSE_TIMEOUT)
        return
    except (TimeoutError, OSError, RuntimeError) as exc:
        LOG.warning("the local Dask cluster did not close within %g s (%s); killing its "
                    "workers", CLUSTER_CLOSE_TIMEOUT, type(exc).__name__)
    for proc in multiprocessing.active_children():
        if proc not in before and proc.name.startswith("Dask Worker"):
            proc.kill()
            proc.join(5)


def _local_cluster(client_cls: Any, cluster_cls: Any, workers: int) -> tuple[Any, Any]:
    """A local cluster of ``workers`` single-threaded worker processes and its client:
    forked where the platform can (as for the local process pool: a spawned Dask worker
    re-imports CasADi and sbtv, ~2 s each, which dominated short studies), spawned if the
    forked ones do not all start within WORKER_START_TIMEOUT; an SbtvError if neither do."""
    import multiprocessing

    import dask

    methods = (["fork"] if "fork" in _start_methods() else []) + ["spawn"]
    for method in methods:
        # the start method is read as each worker process starts: set while they do
        with dask.config.set({"distributed.worker.multiprocessing-method": method}):
            before = set(multiprocessing.active_children())
            cluster = cluster_cls(n_workers=0, threads_per_worker=1, processes=True,
                                  dashboard_address=None)
            client = client_cls(cluster)
            cluster.scale(workers)
            try:
                client.wait_for_workers(workers, timeout=WORKER_START_TIMEOUT)
                return cluster, client
            except TimeoutError:
                LOG.warning("the local Dask cluster's %d %s workers did not start within "
                            "%g s; closing it%s", workers, method, WORKER_START_TIMEOUT,
                            "" if method == methods[-1] else ", trying spawned workers")
                _close_local(client, cluster, before)
    raise SbtvError(f"the local Dask cluster's {workers} workers did not start within "
                    f"{WORKER_START_TIMEOUT:g} s (forked or spawned)")


def _dask(cases: list[Case], workers: int, scheduler: str | None
          ) -> Iterator[tuple[Case, CaseResult]]:
    try:
        from distributed import Client, LocalCluster
        from distributed import wait as wait_futures
    except ImportError:
        raise ConfigError("<command line>", "--executor dask",
                          "the Dask extra: pip install 'sbtv[dask]'") from None
    cluster = None
    if scheduler:
        client = _connect(Client, scheduler)
    else:
        cluster, client = _local_cluster(Client, LocalCluster, workers)
    try:
        if scheduler:  # a remote cluster: its own worker count sets the chunks
            workers = max(1, len(client.scheduler_info().get("workers", {})))
        yield from _dask_chunks(client, wait_futures, cases, workers)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


CHUNKS_PER_WORKER = 4
"""Dask: a study is sent as about this many chunks per worker (each task computes a chunk of
cases in a row): Dask's cost per task (~1 ms of scheduling, plus the client's bookkeeping
of every future) then stays a small share of a coarse g-g-v grid's 10^4-10^5 cases, and a
worker's share still balances over several chunks."""
MAX_CHUNK = 64
"""The most cases in one Dask task (a chunk's results travel back together, so a chunk
bounds what the client holds for it)."""


def chunk_size(n_cases: int, workers: int) -> int:
    """Cases per Dask task for ``n_cases`` over ``workers`` (:data:`CHUNKS_PER_WORKER`,
    :data:`MAX_CHUNK`; at least 1)."""
    return max(1, min(MAX_CHUNK, n_cases // max(1, workers * CHUNKS_PER_WORKER)))


def run_chunk(chunk: list[dict[str, Any]]) -> list[CaseResult]:
    """Compute a chunk of cases in a row (what a Dask task runs); each case's failure is its
    own CaseResult, as in :func:`run_case`."""
    return [run_case(inputs) for inputs in chunk]


def _dask_chunks(client: Any, wait_futures: Any, cases: list[Case], workers: int
                 ) -> Iterator[tuple[Case, CaseResult]]:
    """The cases as chunks of :func:`chunk_size` with at most ``2 * workers`` chunks in
    flight (the client holds a bounded number of futures and results whatever the study's
    size); each chunk's results are yielded as it completes, then released.

    A worker's death counts against every task queued on it (Dask's ``allowed-failures``),
    so a failed task does not name its culprit: a chunk whose task failed is sent again
    case by case, and a case whose own task failed runs once more alone, with nothing else
    in flight, before it is recorded failed. Only the case that kills its worker is."""
    size = chunk_size(len(cases), workers)
    pending = [cases[k:k + size] for k in range(0, len(cases), size)][::-1]
    isolate: list[Case] = []    # failed beside others: to run again alone
    alone: set[str] = set()     # ran alone already
    futs: dict[Any, list[Case]] = {}

    def submit(chunk: list[Case]) -> None:
        key = f"cases-{chunk[0].case_id}-{len(chunk)}-{len(alone)}"
        fut = client.submit(run_chunk, [c.inputs for c in chunk], key=key, pure=False)
        futs[fut] = chunk

    def refill() -> None:
        if isolate:  # drain, then the suspect alone
            if not futs:
                c = isolate.pop()
                alone.add(c.case_id)
                submit([c])
            return
        while pending and len(futs) < 2 * workers:
            submit(pending.pop())

    refill()
    lonely = None  # since when the cluster has had no worker
    while futs:
        try:
            done, _ = wait_futures(list(futs), timeout=WATCH_SECONDS,
                                   return_when="FIRST_COMPLETED")
        except TimeoutError:
            if client.scheduler_info().get("workers"):
                lonely = None
            elif lonely is None:
                lonely = time.monotonic()
            elif time.monotonic() - lonely > NO_WORKERS_TIMEOUT:
                raise SbtvError(
                    f"the Dask cluster has had no worker for {NO_WORKERS_TIMEOUT:g} s (they "
                    "died and were not restarted); the cases committed are kept (sbtv run "
                    "--resume continues)") from None
            continue
        for fut in done:
            chunk = futs.pop(fut)
            try:
                results, why = fut.result(), ""
            except Exception as exc:  # KilledWorker and friends
                results, why = None, f"Dask worker failure: {type(exc).__name__}: {exc}"
            fut.release()  # the cluster lets go of the chunk's results
            if results is not None:
                yield from zip(chunk, results, strict=True)
            elif len(chunk) > 1:  # again, case by case
                pending.extend([c] for c in reversed(chunk))
            elif chunk[0].case_id not in alone:
                isolate.append(chunk[0])
            else:
                yield chunk[0], CaseResult.failure(chunk[0].case_id, why)
        refill()


WATCH_SECONDS = 5.0
"""Dask: how often the client looks whether its cluster still has workers while it waits."""
NO_WORKERS_TIMEOUT = 60.0
"""Dask: seconds without any worker after which a run ends with a clean error instead of
waiting for ever (a LocalCluster whose workers died and were not restarted hung a test run
of 2026-12-22 that way)."""


_EXEC: dict[str, Callable[..., Iterator[tuple[Case, CaseResult]]]] = {
    "serial": _serial, "processes": _processes, "dask": _dask}


def run_study(study: Study, out: str | Path, executor: str = "processes",
              workers: int | None = None, scheduler: str | None = None, resume: bool = False,
              overwrite: bool = False, quiet: bool = False) -> RunSummary:
    """Compute every case of ``study`` into ``out`` (see module docstring)."""
    if executor not in EXECUTORS:
        raise ConfigError("<command line>", "--executor", f"one of {list(EXECUTORS)}",
                          executor)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise ConfigError("<command line>", "--workers", "an integer >= 1", workers)
    workers = workers or os.cpu_count() or 1
    if executor == "dask" and scheduler:  # a wrong address fails before any file is made
        from distributed import Client

        _connect(Client, scheduler).close()
    t0 = time.perf_counter()

    with ResultsWriter(out, study, resume=resume, overwrite=overwrite) as writer:
        todo = [c for c in study.cases if c.case_id not in writer.done]
        skipped = len(study.cases) - len(todo)
        bar = None
        if not quiet:
            from tqdm import tqdm

            bar = tqdm(total=len(todo), unit="case", desc=study.name, dynamic_ncols=True)
        points = failed = warnings = partial = 0
        for case, res in _EXEC[executor](todo, workers, scheduler):
            writer.write_case(case, res)
            raise_if_interrupted()  # a signal whose KeyboardInterrupt was swallowed
            if res.status == "warning":
                warnings += 1
            elif res.status == "partial":
                partial += 1
            elif res.status != "ok":
                failed += 1
            points += res.n_points
            if bar is not None:
                bar.set_postfix(points=points, failed=failed)
                bar.update(1)
            elif quiet:
                LOG.info("[%s] %s: %s (%.1f s)", study.name, case.label, res.status,
                         res.wall_time)
        if bar is not None:
            bar.close()
        # the cases' ratings, read once for both (and only when a table needs them: reading
        # 10^4 committed parts takes ~50 s)
        if study.sensitivity_cases or study.uncertainty_cases:
            stored = open_results(out, tables=False)
            sens, unc = sensitivity_tables(study, stored), uncertainty_tables(study, stored)
        else:
            sens, unc = {}, {}
        writer.write_tables(sens, grid_index(study), unc)
        for spec in study.optimisations:
            failed += run_optimisation(study, spec, writer)
        writer.finalize()
    return RunSummary(str(out), len(todo), skipped, failed, time.perf_counter() - t0,
                      warnings, partial)


def _history_cache(rec: dict[str, Any] | None, spec: OptimisationSpec
                   ) -> dict[tuple[float, ...], Evaluation]:
    """Recorded evaluations of an interrupted optimisation, keyed like optimise's cache."""
    if not rec or "history" not in rec or rec["columns"] != list(spec.parameters):
        return {}
    h = rec["history"]
    names = rec["columns"]
    lo = np.array([spec.parameters[n][0] for n in names])
    span = np.array([spec.parameters[n][1] for n in names]) - lo
    cache = {}
    for k in range(len(h["value"])):
        p = h["parameters"][k]
        z = tuple(np.round((p - lo) / span, CACHE_DECIMALS))
        cache[z] = Evaluation(k, dict(zip(names, map(float, p), strict=True)),
                              float(h["value"][k]),
                              dict(zip(names, map(float, h["gradient"][k]), strict=True)),
                              bool(h["success"][k]), int(h["n_points"][k]),
                              int(h["n_failed"][k]))
    return cache


def run_optimisation(study: Study, spec: OptimisationSpec, writer: ResultsWriter) -> int:
    """Run one optimisation, committing every evaluation; store the optimum's case.

    Returns 1 if the optimisation found no valid point, else 0. A complete optimisation
    already in the file (``--resume``) is not repeated.
    """
    from sbtv.api import resolve_vehicle
    from sbtv.study.schema import Case, case_id

    existing = open_results(writer.path, tables=False).optimisation.get(spec.name, {})
    if existing.get("attrs", {}).get("complete"):
        return 0
    cache = _history_cache(existing, spec)
    veh = resolve_vehicle(study.vehicle_ref, study.base_overrides)
    installed = study.cases[0].inputs.get("installed", "as_built") if study.cases else \
        "as_built"
    veh = installed_vehicle(veh, spec.computes, installed)  # as the cases are sized
    evals: list[Any] = []

    def record(ev: Any) -> None:
        evals.append(ev)
        if not ev.cached:
            writer.write_optimisation(spec.name, spec, evals)
        # always, progress bar or not: an optimisation runs after the cases' bar is full
        LOG.info("[%s] optimisation %s #%d%s: %s = %.4f at %s", study.name, spec.name,
                 ev.index, " (from the file)" if ev.cached else "", spec.objective, ev.value,
                 {k: float(f"{v:.6g}") for k, v in ev.parameters.items()})

    LOG.info("[%s] optimisation %s: %s maximising %s over %s (each evaluation an envelope)",
             study.name, spec.name, spec.method, spec.objective, ", ".join(spec.parameters))
    result = optimise(spec, veh, on_evaluation=record, cache=cache)
    if result.optimum:
        inputs = {"vehicle": study.vehicle_ref, "solver": "ipopt", "steering": False,
                  "steering_points": 10, "accelerating_only": spec.accelerating_only,
                  "envelope": dict(spec.envelope), "mode": spec.mode,
                  "speed_kph": spec.speed_kph, "mu": spec.mu, "slip_limits": spec.slip_limits,
                  "overrides": dict(sorted({**study.base_overrides, **result.optimum}.items())),
                  "installed": installed}
        if spec.architecture is not None:
            inputs["architecture"] = dict(spec.architecture)
        case = Case(case_id(inputs), f"optimum_{spec.name}", "optimum", inputs)
        if case.case_id not in writer.done:
            writer.write_case(case, run_case(inputs))
        result.case_id = case.case_id  # type: ignore[attr-defined]
    writer.write_optimisation(spec.name, spec, result.evaluations, result)
    return 0 if result.optimum else 1


def sensitivity_tables(study: Study, res: Results) -> dict[str, list[dict[str, Any]]]:
    """Central finite-difference sensitivity tables from the stored case ratings (``res``:
    the results file read back without its point tables)."""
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
                row = _row(e, metric, m0, mm, mp, (mp - mm) / (2 * h), 0.5 * (mp - mm),
                           spec["method"])
                row["reason"] = _nan_reason(row["derivative"], metric, vals)
                rows.append(row)
        tables[name] = rows
    return tables


def uncertainty_tables(study: Study, res: Results) -> dict[str, dict[str, Any]]:
    """The [[uncertainty]] analyses' tables from the stored cases in ``res``
    (:func:`sbtv.study.uncertainty.study_tables`), with each analysis' plan (method,
    parameters, laws, seed, samples) for the file."""
    out = {}
    for name, plan in study.uncertainty_cases.items():
        out[name] = {"plan": {k: plan[k] for k in ("method", "metrics", "parameters", "laws",
                                                   "seed", "samples")},
                     **study_tables(plan, res)}
    return out


def _nan_reason(value: float, metric: str, cases: dict[str, dict[str, Any]]) -> str:
    """Why a sensitivity row's derivative is NaN ("" when it is a number): the cases it
    needed and their statuses."""
    if np.isfinite(value):
        return ""
    def why(a: dict[str, Any]) -> str:
        if metric == "pi" and a.get("accelerating_only"):
            return "not computed (accelerating_only: PI_acc is its area)"
        if metric == "si" and (a.get("accelerating_only") or not a.get("steering", True)):
            return "not computed (no steering characteristic: steering = false or " \
                   "accelerating_only)"
        return str(a.get("status", "missing")) + (f" ({a.get('error')})" if a.get("error")
                                                   else "")

    bad = [f"{tag} case {a.get('label', '?')}: {why(a)}"
           for tag, a in cases.items() if not np.isfinite(float(a.get(_METRIC_ATTR[metric],
                                                                     np.nan)))]
    return f"{metric} not determined for " + "; ".join(bad) if bad else "not determined"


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
        row = _row({**e, "step": h}, metric, m0, np.nan, np.nan, deriv, deriv * h, "exact")
        row["reason"] = "" if np.isfinite(deriv) else _nan_reason(
            deriv, metric, {"base": c.attrs if c else {}})
        out.append(row)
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


__all__ = ["EXECUTORS", "METRICS", "RunSummary", "run_study", "sensitivity_tables",
           "uncertainty_tables"]
