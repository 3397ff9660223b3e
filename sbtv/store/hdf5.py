"""HDF5 results: a crash-safe writer and a small reader (layout in results/SCHEMA.md).

Crash safety: the results file is never modified in place. Every finished case
is committed by writing a complete new file next to it (the previous cases are
copied group by group by HDF5, then the new case), flushing and fsync-ing it, and
atomically renaming it over the old one. A run killed at any moment, SIGKILL
included, therefore leaves either the previous or the new complete file, never a
half-written one. An exclusive ``flock`` on ``<file>.lock`` keeps two runs from
writing the same file.
"""

from __future__ import annotations

import datetime as _dt
import fcntl
import json
import os
import subprocess
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from sbtv import __version__
from sbtv.errors import ConfigError, SbtvError
from sbtv.store.tables import STRING_DTYPE, read_table, to_python, write_table

SCHEMA_VERSION = "1"


def _git_commit() -> str:
    try:
        here = Path(__file__).resolve().parent
        return subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True,
                              text=True, timeout=5).stdout.strip()
    except Exception:
        return ""


def package_versions() -> dict[str, str]:
    """Versions of the numerical stack, for provenance."""
    out = {}
    for mod in ("casadi", "qpsolvers", "osqp", "proxsuite", "h5py", "numpy", "scipy"):
        try:
            m = __import__(mod)
            out[mod] = str(getattr(m, "__version__", "unknown"))
        except Exception:
            out[mod] = "not installed"
    return out


def _attr(v: Any) -> Any:
    if v is None:
        return "null"
    if isinstance(v, dict | list):
        return json.dumps(v, sort_keys=True)
    if isinstance(v, bool | np.bool_):
        return bool(v)
    return v


class ResultsWriter:
    """Writes one study's results file, case by case, crash-safely (see module doc)."""

    def __init__(self, path: str | Path, study: Any, resume: bool = False,
                 overwrite: bool = False) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock_file = open(self.path.with_name(self.path.name + ".lock"), "w")  # noqa: SIM115
        try:
            fcntl.flock(self._lock_file, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._lock_file.close()
            raise SbtvError(f"{self.path}: another sbtv run is writing this file (lock "
                            f"{self.path}.lock is held); wait for it or choose --out") from None
        self._lock_file.write(str(os.getpid()))
        self._lock_file.flush()
        self.study = study
        self.done: set[str] = set()
        exists = self.path.exists()
        if exists and not (resume or overwrite):
            self.close()
            raise ConfigError(str(self.path), "--out", "a new file, or --resume to complete it, "
                              "or --overwrite to replace it (the file exists)")
        if exists and resume:
            with h5py.File(self.path, "r") as f:
                if f.attrs.get("study_name") != study.name:
                    self.close()
                    raise ConfigError(str(self.path), "--resume",
                                      f"a results file of study '{study.name}' (it holds "
                                      f"'{f.attrs.get('study_name')}')")
                self.done = set(f.get("cases", {}).keys())
        elif exists and overwrite:
            self.path.unlink()
        if not self.path.exists():
            self._commit(lambda f: None)

    def close(self) -> None:
        """Release the lock."""
        try:
            fcntl.flock(self._lock_file, fcntl.LOCK_UN)
        finally:
            self._lock_file.close()

    def __enter__(self) -> ResultsWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ commit
    def _root_attrs(self, f: h5py.File) -> None:
        st = self.study
        f.attrs["schema_version"] = SCHEMA_VERSION
        f.attrs["sbtv_version"] = __version__
        f.attrs["git_commit"] = _git_commit()
        f.attrs["study_name"] = st.name
        f.attrs["study_description"] = st.description
        f.attrs["study_path"] = st.path
        f.attrs["study_text"] = st.text
        f.attrs["study_resolved"] = st.resolved_json()
        f.attrs["created"] = _dt.datetime.now(_dt.UTC).isoformat()
        for k, v in package_versions().items():
            f.attrs[f"version_{k}"] = v

    def _commit(self, add: Any) -> None:
        """Write old content + ``add(new_file)`` to a temp file, fsync, rename over."""
        tmp = self.path.with_name(self.path.name + ".tmp")
        if tmp.exists():
            tmp.unlink()
        with h5py.File(tmp, "w") as new:
            if self.path.exists():
                with h5py.File(self.path, "r") as old:
                    for k, v in old.attrs.items():
                        new.attrs[k] = v
                    for name in old:
                        old.copy(old[name], new, name)
            else:
                self._root_attrs(new)
            new.require_group("cases")
            add(new)
            new.flush()
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, self.path)
        dfd = os.open(self.path.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)

    def write_case(self, case: Any, result: Mapping[str, Any]) -> None:
        """Commit one finished (or failed) case."""

        def add(f: h5py.File) -> None:
            g = f["cases"].create_group(case.case_id)
            g.attrs["label"] = case.label
            g.attrs["kind"] = case.kind
            for k, v in case.inputs.items():
                g.attrs[k] = _attr(v)
            g.attrs["status"] = result["status"]
            g.attrs["error"] = result.get("error", "")
            g.attrs["wall_time"] = float(result.get("wall_time", float("nan")))
            for k, v in result.get("scalars", {}).items():
                g.attrs[k] = float(v)
            for k, v in result.get("meta", {}).items():
                g.attrs[k] = _attr(v)
            for k, v in result.get("steering_fit", {}).items():
                g.attrs[k] = _attr(v)
            cols = result.get("columns", {})
            for part in ("envelope", "steering", "gradients"):
                if part not in result:
                    continue
                pg = g.create_group(part)
                write_table(pg, result[part])
                for key in ("state", "inputs", "outputs"):
                    if key in pg and key in cols:
                        pg[key].attrs["columns"] = json.dumps(cols[key])
                        pg[key].attrs["units"] = json.dumps(cols[f"{key}_units"])

        self._commit(add)
        self.done.add(case.case_id)

    def write_optimisation(self, name: str, spec: Any, evaluations: list[Any],
                           result: Any | None = None) -> None:
        """Commit an optimisation's history (after every evaluation) and, at the end, its
        outcome; the group is replaced each time."""
        from dataclasses import asdict

        def add(f: h5py.File) -> None:
            og = f.require_group("optimisation")
            if name in og:
                del og[name]
            g = og.create_group(name)
            g.attrs["spec"] = json.dumps(asdict(spec), sort_keys=True)
            g.attrs["complete"] = result is not None
            if result is not None:
                g.attrs["optimum"] = json.dumps(result.optimum, sort_keys=True)
                g.attrs["value"] = result.value
                g.attrs["initial_value"] = result.initial_value
                g.attrs["message"] = result.message
                g.attrs["success"] = result.success
                g.attrs["optimum_case"] = getattr(result, "case_id", "")
            names = list(spec.parameters)
            if evaluations:
                hg = g.create_group("history")
                hg.create_dataset("parameters", data=np.array(
                    [[e.parameters[n] for n in names] for e in evaluations], float))
                hg.create_dataset("gradient", data=np.array(
                    [[e.gradient[n] for n in names] for e in evaluations], float))
                hg.create_dataset("value", data=np.array([e.value for e in evaluations]))
                hg.create_dataset("success", data=np.array([e.success for e in evaluations]))
                hg.create_dataset("n_points", data=np.array([e.n_points for e in evaluations]))
                hg.create_dataset("n_failed", data=np.array([e.n_failed for e in evaluations]))
                hg.attrs["columns"] = json.dumps(names)

        self._commit(add)

    def write_tables(self, tables: Mapping[str, list[dict[str, Any]]],
                     grid: Mapping[str, Any] | None = None) -> None:
        """Commit the sensitivity tables (and the grid index) after the cases."""

        def add(f: h5py.File) -> None:
            for name in ("sensitivity", "grid"):
                if name in f:
                    del f[name]
            sg = f.create_group("sensitivity")
            for tname, rows in tables.items():
                tg = sg.create_group(tname)
                if not rows:
                    continue
                cols: dict[str, list[Any]] = {k: [r[k] for r in rows] for k in rows[0]}
                write_table(tg, cols)
            if grid:
                gg = f.create_group("grid")
                gg.attrs["parameters"] = json.dumps(grid["parameters"])
                gg.create_dataset("values", data=np.asarray(grid["values"], float))
                gg.create_dataset("case_ids", data=np.array(grid["case_ids"], dtype=object),
                                  dtype=STRING_DTYPE)
                gg.create_dataset("modes", data=np.array(grid["modes"], dtype=object),
                                  dtype=STRING_DTYPE)

        self._commit(add)


# ------------------------------------------------------------------------- reader
@dataclass
class CaseRecord:
    """One case read back: its attributes and its tables."""

    case_id: str
    attrs: dict[str, Any]
    envelope: dict[str, np.ndarray] = field(default_factory=dict)
    steering: dict[str, np.ndarray] = field(default_factory=dict)
    gradients: dict[str, np.ndarray] = field(default_factory=dict)
    """Exact d(metric)/d(parameter) per requested parameter (``parameter``, ``pi``, ...)."""
    columns: dict[str, list[str]] = field(default_factory=dict)

    @property
    def label(self) -> str:
        """Readable label."""
        return str(self.attrs.get("label", self.case_id))

    def column(self, part: str, table: str, name: str) -> np.ndarray:
        """One named column of ``state``/``inputs``/``outputs`` of ``envelope``/``steering``."""
        cols = self.columns[f"{part}.{table}"]
        return getattr(self, part)[table][:, cols.index(name)]

    def records(self, part: str = "envelope") -> list[dict[str, Any]]:
        """The points of a table as a list of dicts (pandas-friendly)."""
        tab = getattr(self, part)
        n = len(tab.get("ax", []))
        out = []
        for i in range(n):
            row: dict[str, Any] = {}
            for k, v in tab.items():
                if np.ndim(v) == 1:
                    row[k] = v[i].item() if hasattr(v[i], "item") else v[i]
            for t in ("state", "inputs", "outputs"):
                if t in tab:
                    for j, c in enumerate(self.columns[f"{part}.{t}"]):
                        row[c] = float(tab[t][i, j])
            out.append(row)
        return out


@dataclass
class Results:
    """A results file read back (see :func:`open_results`)."""

    path: str
    attrs: dict[str, Any]
    cases: dict[str, CaseRecord]
    sensitivity: dict[str, list[dict[str, Any]]]
    grid: dict[str, Any]
    optimisation: dict[str, dict[str, Any]] = field(default_factory=dict)
    """name -> {"attrs": ..., "history": {parameters, gradient, value, ...}, "columns"}"""

    def by_label(self, label: str) -> CaseRecord:
        """The case with a given label."""
        for c in self.cases.values():
            if c.label == label:
                return c
        raise KeyError(label)

    def scalars(self) -> list[dict[str, Any]]:
        """One record per case: label, inputs and ratings."""
        return [{"case_id": c.case_id, **c.attrs} for c in self.cases.values()]


def check_results_file(path: str | Path) -> Path:
    """The path of an existing HDF5 file, or a ConfigError saying what is wrong with it."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(str(path), "<file>", "an existing sbtv results file (.h5)")
    if not h5py.is_hdf5(path):
        raise ConfigError(str(path), "<file>", "an HDF5 file written by sbtv (this is not HDF5)")
    return path


def open_results(path: str | Path) -> Results:
    """Read a results file into numpy arrays and plain records."""
    path = check_results_file(path)
    with h5py.File(path, "r") as f:
        attrs = {k: to_python(v) for k, v in f.attrs.items()}
        cases: dict[str, CaseRecord] = {}
        for cid, g in f.get("cases", {}).items():
            rec = CaseRecord(cid, {k: to_python(v) for k, v in g.attrs.items()})
            for part in ("envelope", "steering", "gradients"):
                if part in g:
                    tab, cols = read_table(g[part])
                    setattr(rec, part, tab)
                    for k, c in cols.items():
                        rec.columns[f"{part}.{k}"] = c
            cases[cid] = rec
        sens = {}
        for name, g in f.get("sensitivity", {}).items():
            tab, _ = read_table(g)
            n = len(next(iter(tab.values()))) if tab else 0
            sens[name] = [{k: to_python(v[i]) for k, v in tab.items()} for i in range(n)]
        grid = {}
        if "grid" in f:
            g = f["grid"]
            grid = {"parameters": json.loads(g.attrs["parameters"]), "values": g["values"][()],
                    "case_ids": [to_python(x) for x in g["case_ids"][()]],
                    "modes": [to_python(x) for x in g["modes"][()]]}
        opt = {}
        for name, g in f.get("optimisation", {}).items():
            orec: dict[str, Any] = {"attrs": {k: to_python(v) for k, v in g.attrs.items()}}
            if "history" in g:
                orec["history"] = {k: ds[()] for k, ds in g["history"].items()}
                orec["columns"] = json.loads(g["history"].attrs["columns"])
            opt[name] = orec
    return Results(str(path), attrs, cases, sens, grid, opt)
