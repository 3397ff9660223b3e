"""HDF5 results: a crash-safe writer with a constant cost per case, and the reader (layout
and guarantees in results/SCHEMA.md).

A run writes into a *parts directory* next to the results file, ``<file>.parts/``: a
``header.h5`` with the study's provenance, then one small HDF5 file per committed case
(``cases/<case_id>.h5``), per optimisation (``optimisation/<name>.h5``, replaced after
every evaluation) and for the sensitivity tables (``tables.h5``). Every part is written
to a temporary name, fsync-ed and renamed (then the directory fsync-ed), so a commit
costs what the case costs, whatever the file already holds, and a run killed at any
moment (SIGKILL included) leaves every committed part whole and never a half-written
one. At the end of the run the parts are merged, once, into a complete new results file
that is fsync-ed and renamed over ``<file>``; only then is the parts directory removed.

:func:`open_results` reads ``<file>`` together with a parts directory left by an
interrupted run (parts are newer: a case retried on ``--resume`` replaces its failed
record), so every committed case is readable at every moment. A run that replaces a file
(``--overwrite``) leaves the old file untouched until the new one is complete. An
exclusive POSIX lock on ``<file>.lock`` (held by the writing process alone, gone when it
dies; the file itself is removed when the run closes cleanly) keeps two runs from writing
the same file.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import errno
import fcntl
import json
import logging
import os
import shutil
import subprocess
import threading
from collections.abc import Collection, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from sbtv import __version__
from sbtv.errors import ConfigError, SbtvError
from sbtv.store.case import CaseResult
from sbtv.store.tables import (
    STRING_DTYPE,
    checksummed,
    read_dataset,
    read_table,
    to_python,
    write_table,
)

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


LOG = logging.getLogger(__name__)

PARTS_SUFFIX = ".parts"
"""A results file ``X.h5`` collects its run's parts in ``X.h5.parts/``."""


def parts_dir(path: str | Path) -> Path:
    """The parts directory of a results file (of the file a symlink points to: a link and
    its target are one results file, written and read through the same parts)."""
    path = Path(path)
    if path.is_symlink():
        path = path.resolve()
    return path.with_name(path.name + PARTS_SUFFIX)


def _fsync_dir(d: Path) -> None:
    fd = os.open(d, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


MERGE_SPACE_FACTOR = 1.2
"""Free space a merge wants, as a multiple of its parts' size (the merged file holds them
all, plus HDF5's own structure)."""


def _atomic_h5(target: Path, fill: Any, in_memory: bool = True) -> None:
    """Write an HDF5 file through ``fill(file)`` to a temporary name, fsync it, rename it
    to ``target`` and fsync the directory: ``target`` is then either the old or the new
    complete file, whenever the process dies.

    ``in_memory`` (a part file, small): HDF5 builds the file in memory and Python writes its
    image, so a full disk is one clean OSError of Python's write. Written by HDF5 itself, a
    failed write left h5py's objects half-closed: ~60 tracebacks from their deallocation,
    then a segmentation fault at exit. A merge (``in_memory`` False, as large as the whole
    study) checks the free space first (:data:`MERGE_SPACE_FACTOR`)."""
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(f".{target.name}.{os.getpid()}.tmp")
    if tmp.exists():
        tmp.unlink()
    try:
        # libver v110: version-2 object headers, whose metadata (attributes included)
        # HDF5 checksums, as the datasets' data is (tables.checksummed)
        if in_memory:
            with h5py.File(f"{tmp}.core", "w", driver="core", backing_store=False,
                           libver=("v110", "latest")) as f:
                fill(f)
                f.flush()
                image = f.id.get_file_image()
            with open(tmp, "wb") as fh:
                fh.write(image)
                fh.flush()
                os.fsync(fh.fileno())
        else:
            # fs_strategy "none": HDF5 tracks no freed space (a merged file is written once),
            # whose in-memory list grew 1.3 kB with every case copied (2026-12-22: flat from
            # the 1000th copy with it, on 6000 parts; the file 0.05 % smaller)
            with h5py.File(tmp, "w", libver=("v110", "latest"), fs_strategy="none") as f:
                fill(f)
                f.flush()
            fd = os.open(tmp, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        os.replace(tmp, target)
    except (OSError, RuntimeError) as exc:  # a full disk, a quota, a read-only file system
        # (h5py reports a failed write as RuntimeError when it closes the file)
        why = _write_failure(exc, target.parent)
        _remove_quietly(tmp)
        raise SbtvError(f"{target}: cannot write results ({why}); the cases "
                        "committed before are kept (sbtv run --resume continues)") from None
    except BaseException:
        _remove_quietly(tmp)
        raise
    _fsync_dir(target.parent)


FULL_BELOW = 1 << 20
"""Free bytes below which a failed write is reported as a full disk (HDF5's error of a
write that filled the disk does not always carry ENOSPC: when it fails while closing the
file it can be an internal one such as 'Slist already enabled?')."""


def _write_failure(exc: BaseException, folder: Path) -> str:
    """What to tell of a failed write: the OS's reason, or 'No space left on device' where
    the file system is full at the moment of the failure (read before the partial file is
    removed), else the first line of HDF5's message."""
    text = (exc.strerror if isinstance(exc, OSError) else None) or str(exc)
    try:
        free = shutil.disk_usage(folder).free
    except OSError:
        free = None
    if (getattr(exc, "errno", None) == errno.ENOSPC or "errno = 28" in text
            or (free is not None and free < FULL_BELOW)):
        left = "" if free is None else f", {free / 1024:.0f} kB free"
        return f"No space left on device{left}"
    return text.splitlines()[0] if text else type(exc).__name__


def _remove_quietly(p: Path) -> None:
    try:
        p.unlink(missing_ok=True)
    except OSError:
        pass


def study_hash(study: Any) -> str:
    """A hash of what a study computes: its resolved cases and sensitivity plan, and its
    optimisations (a ``--resume`` with a different hash is refused); the description is
    left out."""
    import hashlib
    from dataclasses import asdict

    resolved = json.loads(study.resolved_json())
    resolved.pop("description", None)  # free text: it changes no result (nor a resume)
    doc = {"resolved": resolved,
           "optimisations": [asdict(o) for o in getattr(study, "optimisations", [])]}
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()


def damaged(path: str | Path, exc: BaseException) -> ConfigError:
    """The error for a results file HDF5 cannot read (cut, or damaged after sbtv wrote it:
    a metadata checksum fails as RuntimeError, a data checksum as OSError)."""
    return ConfigError(str(path), "<file>", f"a complete, intact HDF5 file (it cannot be "
                       f"read: {exc}; the file was damaged after sbtv wrote it, or is cut)")


def is_results_file(path: str | Path) -> bool:
    """Whether ``path`` is a readable HDF5 file written by sbtv (a study's results)."""
    path = Path(path)
    if not path.is_file() or not h5py.is_hdf5(path):
        return False
    try:
        with h5py.File(path, "r") as f:
            return "schema_version" in f.attrs and "study_name" in f.attrs
    except OSError:
        return False
    except RuntimeError as exc:  # HDF5 read it but a metadata checksum failed: damaged
        raise damaged(path, exc) from None


_HELD: set[str] = set()
"""Results files this process is writing (the POSIX lock excludes other processes only)."""
_HELD_LOCK = threading.Lock()


class ResultsWriter:
    """Writes one study's results, case by case, crash-safely (see module doc)."""

    def __init__(self, path: str | Path, study: Any, resume: bool = False,
                 overwrite: bool = False) -> None:
        # the file itself, not a symlink to it: a link and its target must share one lock
        # (two writers otherwise), and the rename at the end must replace the target, not
        # turn the link into a file
        self.path = Path(path).resolve() if Path(path).is_symlink() else Path(path)
        self.parts = parts_dir(self.path)
        if self.path.exists() and not self.path.is_file():
            raise ConfigError(str(self.path), "--out", "a results file path (this is a "
                              "directory or a special file, which sbtv never replaces)")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            # "a+": opening must not truncate the pid a live holder wrote
            self._lock_file = open(self.path.with_name(self.path.name + ".lock"), "a+")  # noqa: SIM115
        except OSError as exc:
            raise ConfigError(str(self.path), "--out", f"a writable location ({exc.strerror})"
                              ) from None
        # a POSIX record lock (lockf), not flock: it belongs to this process alone, so worker
        # processes forked from it do not hold it, and it goes when the process dies (a
        # lock file left by a killed run is stale and harmless)
        key = str(self.path.resolve())
        lock_path = self.path.with_name(self.path.name + ".lock")
        try:
            with _HELD_LOCK:  # POSIX locks do not exclude a second writer of this process
                if key in _HELD:
                    raise BlockingIOError
                for _ in range(20):
                    fcntl.lockf(self._lock_file, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    # the holder removes the lock file when it is done (close): a lock won on
                    # a file removed meanwhile locks nothing, so open the new one and retry
                    try:
                        same = os.stat(lock_path).st_ino == os.fstat(
                            self._lock_file.fileno()).st_ino
                    except FileNotFoundError:
                        same = False
                    if same:
                        break
                    self._lock_file.close()
                    self._lock_file = open(lock_path, "a+")  # noqa: SIM115
                else:
                    raise BlockingIOError
                _HELD.add(key)
            self._key = key
        except OSError:
            try:
                holder = self.path.with_name(self.path.name + ".lock").read_text().strip()
            except OSError:
                holder = "?"
            self._lock_file.close()
            raise SbtvError(f"{self.path}: another sbtv run (process {holder or '?'}) is "
                            f"writing this file (lock {self.path}.lock is held); wait for it "
                            "or choose --out") from None
        try:
            self._lock_file.seek(0)
            self._lock_file.truncate(0)
            # past Python's buffer: a failed write must not be retried by close()
            os.write(self._lock_file.fileno(), str(os.getpid()).encode())
        except OSError as exc:  # a full disk: no pid, no run (an empty lock file is stale)
            self.close()
            raise SbtvError(f"{self.path}: cannot write results ({exc.strerror}: the lock "
                            f"file {lock_path.name} takes the run's pid)") from None
        try:
            self._open(study, resume, overwrite)
        except BaseException:
            self.close()
            raise

    def _remove_stale_temporaries(self) -> None:
        """Remove the temporary files a killed run left beside the results file and in its
        parts (``.<name>.<pid>.tmp``, from :func:`_atomic_h5`): this run holds the file's
        lock, so no live run is writing them."""
        stale = list(self.path.parent.glob(f".{self.path.name}.*.tmp"))
        if self.parts.exists():
            stale += list(self.parts.rglob(".*.tmp"))
        for p in stale:
            with contextlib.suppress(OSError):
                p.unlink()
        if stale:
            LOG.info("%s: removed %d temporary file(s) a stopped run left", self.path,
                     len(stale))

    def _open(self, study: Any, resume: bool, overwrite: bool) -> None:
        self._remove_stale_temporaries()
        self.study = study
        self.hash = study_hash(study)
        self.done: set[str] = set()
        """Cases committed with a status other than ``failed`` (not computed again)."""
        exists, interrupted = self.path.exists(), self.parts.exists()
        if exists and not is_results_file(self.path):
            raise ConfigError(str(self.path), "--out", "a new file or an sbtv results file "
                              "(this file is not one, so sbtv will not replace it)")
        if (exists or interrupted) and not (resume or overwrite):
            what = "the file exists" if exists else "an interrupted run left its parts"
            raise ConfigError(str(self.path), "--out", "a new file, or --resume to complete "
                              f"it, or --overwrite to replace it ({what})")
        if interrupted and overwrite:
            shutil.rmtree(self.parts)
            interrupted = False
        if resume and interrupted and not (self.parts / "header.h5").is_file():
            # a run stopped while writing the header (a full disk, a kill): without it the
            # parts could never be merged and every later --resume failed. Their case
            # files are named by case id (a hash of the case's inputs), so they stay; the
            # header is written again, over the complete file if there is one
            if exists:
                self._check_resumable(open_results(self.path, tables=False), study)
            LOG.warning("%s: the parts folder had no header (a run stopped while writing "
                        "it); repaired, keeping its %d committed case file(s)", self.path,
                        len(list((self.parts / "cases").glob("*.h5"))))
            self._write_header(base="main" if exists else "none")
        if resume and (exists or interrupted):
            held = open_results(self.path, tables=False)
            if held is not None:
                self._check_resumable(held, study)
                self.done = {cid for cid, c in held.cases.items()
                             if c.attrs.get("status") != "failed"}
            if not interrupted:  # a complete file: the new parts extend it
                self._write_header(base="main")
        else:
            self._write_header(base="none")

    def _check_resumable(self, held: Any, study: Any) -> None:
        """Refuse to resume a file of another study, or one computed from another study
        text (the study hash), naming what changed."""
        old_hash = held.attrs.get("study_hash")
        if held.attrs.get("study_name") != study.name:
            raise ConfigError(str(self.path), "--resume",
                              f"a results file of study '{study.name}' (it holds "
                              f"'{held.attrs.get('study_name')}')")
        if old_hash is None:
            raise ConfigError(str(self.path), "--resume", "a file written with a study "
                              "hash (this one predates them, so what it was computed "
                              "from cannot be checked); --overwrite recomputes it")
        if old_hash != self.hash:
            raise ConfigError(str(self.path), "--resume", "the study the file was "
                              "started with (" + _what_changed(held, study) + "); "
                              "--overwrite recomputes it, or choose another --out")

    def _write_header(self, base: str) -> None:
        """The parts directory's header: this run's provenance and what it builds on
        (``main``: the results file's cases stay; ``none``: a new file)."""
        def fill(f: h5py.File) -> None:
            self._root_attrs(f)
            f.attrs["parts_base"] = base

        _atomic_h5(self.parts / "header.h5", fill)

    def close(self) -> None:
        """Release the lock, removing its file (while still held, so no other run can be
        holding it: one that opened it meanwhile finds it gone and opens a new one)."""
        try:
            if getattr(self, "_key", ""):
                with contextlib.suppress(OSError):
                    os.unlink(self.path.with_name(self.path.name + ".lock"))
            fcntl.lockf(self._lock_file, fcntl.LOCK_UN)
        finally:
            self._lock_file.close()
            with _HELD_LOCK:
                _HELD.discard(getattr(self, "_key", ""))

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
        f.attrs["study_hash"] = self.hash
        f.attrs["created"] = _dt.datetime.now(_dt.UTC).isoformat()
        for k, v in package_versions().items():
            f.attrs[f"version_{k}"] = v

    def write_case(self, case: Any, result: CaseResult) -> None:
        """Commit one finished (or failed) case: one part file, whatever the study holds.

        ``result`` must be the one computed for ``case`` (its ``case_id``): a result
        committed under another case's id would be read as that case's."""
        if not isinstance(result, CaseResult):
            raise TypeError(f"write_case takes a CaseResult, not {type(result).__name__}")
        if result.case_id != case.case_id:
            raise ValueError(f"the result of case {result.case_id} cannot be committed as "
                             f"case {case.case_id} ({case.label})")

        def fill(f: h5py.File) -> None:
            g = f.create_group("cases").create_group(case.case_id)
            g.attrs["label"] = case.label
            g.attrs["kind"] = case.kind
            for k, v in case.inputs.items():
                g.attrs[k] = _attr(v)
            g.attrs["status"] = result.status
            g.attrs["error"] = result.error
            g.attrs["wall_time"] = float(result.wall_time)
            for k, v in result.scalars.items():
                g.attrs[k] = float(v)
            for k, v in result.meta.items():
                g.attrs[k] = _attr(v)
            for k, v in result.steering_fit.items():
                g.attrs[k] = _attr(v)
            cols = result.columns
            for part, tab in result.tables():
                pg = g.create_group(part)
                write_table(pg, tab)
                for key in ("state", "inputs", "outputs"):
                    if key in pg and key in cols:
                        pg[key].attrs["columns"] = json.dumps(cols[key])
                        pg[key].attrs["units"] = json.dumps(cols[f"{key}_units"])

        _atomic_h5(self.parts / "cases" / f"{case.case_id}.h5", fill)
        if result.converged:
            self.done.add(case.case_id)
        else:
            self.done.discard(case.case_id)

    def write_optimisation(self, name: str, spec: Any, evaluations: list[Any],
                           result: Any | None = None) -> None:
        """Commit an optimisation's history (after every evaluation) and, at the end, its
        outcome; its part file is replaced each time."""
        from dataclasses import asdict

        def fill(f: h5py.File) -> None:
            g = f.create_group("optimisation").create_group(name)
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
                checksummed(hg, "parameters", np.array(
                    [[e.parameters[n] for n in names] for e in evaluations], float))
                checksummed(hg, "gradient", np.array(
                    [[e.gradient[n] for n in names] for e in evaluations], float))
                checksummed(hg, "value", np.array([e.value for e in evaluations]))
                checksummed(hg, "success", np.array([e.success for e in evaluations]))
                checksummed(hg, "n_points", np.array([e.n_points for e in evaluations]))
                checksummed(hg, "n_failed", np.array([e.n_failed for e in evaluations]))
                checksummed(hg, "wall_time", np.array(
                    [getattr(e, "wall_time", np.nan) for e in evaluations], float))
                hg.attrs["columns"] = json.dumps(names)

        _atomic_h5(self.parts / "optimisation" / f"{name}.h5", fill)

    def write_tables(self, tables: Mapping[str, list[dict[str, Any]]],
                     grid: Mapping[str, Any] | None = None,
                     uncertainty: Mapping[str, Mapping[str, Any]] | None = None) -> None:
        """Commit the sensitivity tables (the grid index, the uncertainty analyses' tables)
        after the cases."""

        def fill(f: h5py.File) -> None:
            sg = f.create_group("sensitivity")
            for tname, rows in tables.items():
                tg = sg.create_group(tname)
                if not rows:
                    continue
                cols: dict[str, list[Any]] = {k: [r[k] for r in rows] for k in rows[0]}
                write_table(tg, cols)
            if uncertainty:
                ug = f.create_group("uncertainty")
                for uname, parts in uncertainty.items():
                    ag = ug.create_group(uname)
                    ag.attrs["plan"] = json.dumps(parts["plan"], sort_keys=True)
                    for tname in ("ratings", "indices", "comparisons"):
                        tg = ag.create_group(tname)
                        rows = parts.get(tname) or []
                        if rows:
                            write_table(tg, {k: [r[k] for r in rows] for k in rows[0]})
            if grid:
                gg = f.create_group("grid")
                gg.attrs["parameters"] = json.dumps(grid["parameters"])
                checksummed(gg, "values", np.asarray(grid["values"], float))
                checksummed(gg, "case_ids", np.array(grid["case_ids"], dtype=object),
                                  dtype=STRING_DTYPE)
                checksummed(gg, "modes", np.array(grid["modes"], dtype=object),
                                  dtype=STRING_DTYPE)

        _atomic_h5(self.parts / "tables.h5", fill)

    def finalize(self) -> None:
        """Merge the parts (and, when resuming a complete file, its content) into one new
        results file, fsync it and rename it over the old one; then remove the parts.
        The one step whose cost grows with the study, done once per run."""
        merge_parts(self.path)


def merge_parts(path: str | Path) -> None:
    """Fold ``<path>.parts/`` into ``path`` (see :meth:`ResultsWriter.finalize`); nothing
    to do without a parts directory."""
    path = Path(path)
    parts = parts_dir(path)
    if not parts.exists():
        return
    header = parts / "header.h5"
    with h5py.File(header, "r") as h:
        base = to_python(h.attrs.get("parts_base", "none"))
        attrs = dict(h.attrs)
    # names, not Path objects: 180 against 350 B a case held through the merge (tracemalloc)
    case_parts = {p.stem: str(p) for p in sorted((parts / "cases").glob("*.h5"))}
    opt_parts = {p.stem: p for p in sorted((parts / "optimisation").glob("*.h5"))}
    tables = parts / "tables.h5"

    def fill(new: h5py.File) -> None:
        cases = new.create_group("cases")
        if base == "main" and path.exists():
            with h5py.File(path, "r") as old:
                for k, v in old.attrs.items():
                    new.attrs[k] = v
                for cid in old.get("cases", {}):
                    if cid not in case_parts:
                        old.copy(old["cases"][cid], cases, cid)
                for grp in ("optimisation", "sensitivity", "grid", "uncertainty"):
                    if grp in old and not (grp == "optimisation" and opt_parts) and not (
                            grp in ("sensitivity", "grid", "uncertainty")
                            and tables.exists()):
                        old.copy(old[grp], new, grp)
                if "optimisation" in old and opt_parts:
                    og = new.require_group("optimisation")
                    for name in old["optimisation"]:
                        if name not in opt_parts:
                            old.copy(old["optimisation"][name], og, name)
        for k, v in attrs.items():
            if k != "parts_base" and (base == "none" or k not in new.attrs
                                      or k in ("study_hash",)):
                new.attrs[k] = v
        for cid, name in case_parts.items():
            with h5py.File(name, "r") as part:
                part.copy(part["cases"][cid], cases, cid)
        for name, p in opt_parts.items():
            with h5py.File(p, "r") as part:
                part.copy(part["optimisation"][name], new.require_group("optimisation"), name)
        if tables.exists():
            with h5py.File(tables, "r") as part:
                for grp in part:
                    part.copy(part[grp], new, grp)

    need = MERGE_SPACE_FACTOR * sum(p.stat().st_size for p in parts.rglob("*.h5"))
    free = shutil.disk_usage(path.parent).free
    if free < need:  # before HDF5 writes a byte (a full disk mid-write crashed it)
        raise SbtvError(f"{path}: cannot write results (the merge needs about "
                        f"{need / 1e6:.1f} MB, {free / 1e6:.1f} MB are free); the cases "
                        f"committed are kept in {parts} (free space, then sbtv run --resume "
                        "merges them)")
    _atomic_h5(path, fill, in_memory=False)
    # the file now holds every case: say so before removing the parts, so a kill during
    # the removal leaves parts that only repeat the file (the reader reads both) instead of
    # a header that tells the reader to ignore the complete file (a silent subset)
    if base != "main":
        def mark(f: h5py.File) -> None:
            for k, v in attrs.items():
                f.attrs[k] = v
            f.attrs["parts_base"] = "main"

        _atomic_h5(header, mark)
    shutil.rmtree(parts)
    _fsync_dir(path.parent)


def _what_changed(held: Results, study: Any) -> str:
    """Which parts of a study differ from the one a results file was started with."""
    try:
        old = json.loads(held.attrs.get("study_resolved", "{}"))
    except (TypeError, json.JSONDecodeError):
        return "the file records no resolved study"
    new = json.loads(study.resolved_json())
    old_ids = {c["id"] for c in old.get("cases", [])}
    new_ids = {c["id"] for c in new.get("cases", [])}
    out = []

    def of(doc: dict[str, Any], key: str) -> set[str]:
        return {str(c.get("inputs", {}).get(key)) for c in doc.get("cases", [])}

    if of(old, "vehicle_digest") != of(new, "vehicle_digest"):
        out.append("the vehicle's values changed (its file was edited, or the bundled data "
                   "changed with an update)")
    if of(old, "sbtv_version") != of(new, "sbtv_version"):
        out.append(f"sbtv's version changed ({', '.join(sorted(of(old, 'sbtv_version')))} "
                   f"-> {', '.join(sorted(of(new, 'sbtv_version')))})")
    if old_ids != new_ids:
        out.append(f"{len(new_ids - old_ids)} cases new or changed, {len(old_ids - new_ids)} "
                   "gone")
    if old.get("sensitivity") != new.get("sensitivity"):
        out.append("the sensitivity analyses differ")
    if not out:
        out.append("the optimisations or settings differ")
    return "; ".join(out)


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
    ymd: dict[str, np.ndarray] = field(default_factory=dict)
    """The points of the case's yaw-moment diagrams (results/SCHEMA.md)."""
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
    uncertainty: dict[str, dict[str, Any]] = field(default_factory=dict)
    """name -> {"plan": {method, parameters, laws, ...}, "ratings", "indices",
    "comparisons": rows}"""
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
    """The path of a readable HDF5 file written by sbtv, or a ConfigError saying what is
    wrong with it (missing, not HDF5, truncated or unreadable, or foreign HDF5)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(str(path), "<file>", "an existing sbtv results file (.h5)")
    if not h5py.is_hdf5(path):
        raise ConfigError(str(path), "<file>", "an HDF5 file written by sbtv (this is not HDF5)")
    try:
        with h5py.File(path, "r") as f:
            ours = "sbtv_version" in f.attrs
    except (OSError, RuntimeError) as exc:  # RuntimeError: a damaged metadata checksum
        raise damaged(path, exc) from None
    if not ours:
        raise ConfigError(str(path), "<file>", "an HDF5 file written by sbtv (this one has "
                          "no sbtv_version attribute)")
    return path


def _read(f: h5py.File, into: Results, tables: bool | Collection[str] = True) -> None:
    """Add what ``f`` holds to ``into`` (later reads replace earlier ones by name); without
    ``tables`` the cases' point tables are skipped (their attributes and gradients are
    read); a collection of column names reads only those columns of the point tables."""
    into.attrs.update({k: to_python(v) for k, v in f.attrs.items()})
    only = None if isinstance(tables, bool) else tuple(tables)
    for cid, g in f.get("cases", {}).items():
        rec = CaseRecord(cid, {k: to_python(v) for k, v in g.attrs.items()})
        for part in ("envelope", "steering", "gradients", "ymd") if tables else ("gradients",):
            if part in g:
                tab, cols = read_table(g[part], None if part == "gradients" else only)
                setattr(rec, part, tab)
                for k, c in cols.items():
                    rec.columns[f"{part}.{k}"] = c
        into.cases[cid] = rec
    for name, g in f.get("sensitivity", {}).items():
        tab, _ = read_table(g)
        n = len(next(iter(tab.values()))) if tab else 0
        into.sensitivity[name] = [{k: to_python(v[i]) for k, v in tab.items()}
                                  for i in range(n)]
    for name, g in f.get("uncertainty", {}).items():
        plan: dict[str, Any] = {"plan": json.loads(to_python(g.attrs["plan"]))}
        for tname in ("ratings", "indices", "comparisons"):
            tab, _ = read_table(g[tname]) if tname in g else ({}, {})
            n = len(next(iter(tab.values()))) if tab else 0
            plan[tname] = [{k: to_python(v[i]) for k, v in tab.items()} for i in range(n)]
        into.uncertainty[name] = plan
    if "grid" in f:
        g = f["grid"]
        into.grid = {"parameters": json.loads(g.attrs["parameters"]),
                     "values": read_dataset(g["values"]),
                     "case_ids": [to_python(x) for x in read_dataset(g["case_ids"])],
                     "modes": [to_python(x) for x in read_dataset(g["modes"])]}
    for name, g in f.get("optimisation", {}).items():
        orec: dict[str, Any] = {"attrs": {k: to_python(v) for k, v in g.attrs.items()}}
        if "history" in g:
            orec["history"] = {k: read_dataset(ds) for k, ds in g["history"].items()}
            orec["columns"] = json.loads(g["history"].attrs["columns"])
        into.optimisation[name] = orec


def _read_file(path: Path, into: Results, tables: bool | Collection[str] = True) -> None:
    try:
        with h5py.File(path, "r") as f:
            _read(f, into, tables)
    except (OSError, RuntimeError) as exc:  # RuntimeError: HDF5's metadata checksums
        raise damaged(path, exc) from None


def open_results(path: str | Path, tables: bool | Collection[str] = True) -> Results:
    """Read a results file into numpy arrays and plain records, together with the parts an
    interrupted run left next to it (module docstring): every committed case.

    ``tables`` False skips the point tables of the cases (envelope and steering points),
    which is most of the file: the ratings, statuses and gradients are all attributes.
    A collection of column names (e.g. ``("success",)``) reads only those columns of the
    point tables: each column is a dataset, and a full case of the default study has ~60
    of them (22 ms a case read whole, against 4 ms without tables, 2026-12-22)."""
    if isinstance(tables, str):  # a str is a collection of its letters: no column matched
        raise TypeError(f"open_results(tables=...): a bool or a collection of column names, "
                        f"not the string {tables!r} (write ({tables!r},))")
    path = Path(path)
    parts = parts_dir(path)
    res = Results(str(path), {}, {}, {}, {}, {})
    if not (parts / "header.h5").is_file():
        _read_file(check_results_file(path), res, tables)
        return res
    with h5py.File(parts / "header.h5", "r") as h:
        base = to_python(h.attrs.get("parts_base", "none"))
    if base == "main" and path.exists():
        _read_file(check_results_file(path), res, tables)
    _read_file(parts / "header.h5", res)
    res.attrs.pop("parts_base", None)
    for sub in ("cases", "optimisation"):
        for p in sorted((parts / sub).glob("*.h5")):
            _read_file(p, res, tables)
    if (parts / "tables.h5").is_file():
        _read_file(parts / "tables.h5", res)
    res.attrs["interrupted"] = True
    return res
