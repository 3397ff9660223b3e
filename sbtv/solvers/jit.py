"""Compiled CasADi Functions with an on-disk cache, and a clean fallback.

The SQP evaluates f, g, their derivatives and the Hessian of the Lagrangian in one call
per iteration; on the QSS problem that call takes 0.8 ms in CasADi's SX virtual machine
and 0.07 ms compiled (gcc -O1, evaluated in place with ``Function.buffer``): it is composed
from the compiled IPOPT oracle (:meth:`sbtv.solvers.base.NLP.oracle`), which IPOPT,
sqpmethod and the KKT verification use too, so each structure compiles one Hessian
(a second, all-in-one Function evaluated in 0.054 ms against 0.069 ms, but cost 26 s and
1 GB of gcc more per structure). A model structure compiles in 23-32 s on 2 cores with
gcc at most ~1 GB (``python benchmarks/compile.py``; misses compile in parallel, the
largest first), so the shared library is cached under ``$SBTV_CACHE`` (default
``~/.cache/sbtv``), keyed by a hash of the serialised Function and the compiler flags:
the cost is paid once per machine and vehicle structure. If there is no C compiler, or
compiling or loading fails, the interpreted Function is used and the reason is kept in
:data:`LAST_FALLBACK`. ``SBTV_JIT=0`` in the environment (``--no-compile`` on the command
line) switches compilation off: every Function runs interpreted. A compilation is
announced on the ``sbtv.solvers.jit`` logger with its estimated time, then each Function
as it completes (INFO; the CLI shows it on stderr, the test suite on the terminal).
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
import time
import weakref
from collections.abc import Iterator, Sequence
from pathlib import Path

import casadi as ca

LOG = logging.getLogger(__name__)

CFLAGS = ["-O1", "-fPIC", "-shared"]
"""-O1: -O2/-O3 compile several times longer for the same evaluation speed here."""
COLD_CFLAGS = ["-O0", "-fPIC", "-shared"]
"""For Functions evaluated a few times per envelope (the straight-line problem's: 3 solves
of ~50 an envelope): -O0 compiles in 40 % of -O1's time and evaluates ~1.8x slower (the
default full Hessian: 8.5 s against 22 s of gcc, 320 against 180 us; 2026-12-21)."""
COMPILE_TIMEOUT = 600
"""Seconds before a compilation is abandoned (and the interpreted Function used)."""
MIN_INSTRUCTIONS = 5000
"""Smaller Functions stay interpreted: compiling them costs more than it saves (the QSS
problems' derivative Functions have ~150 000 instructions, their f and g alone ~6600, which
took 47 us interpreted against 7 us compiled; the Hock-Schittkowski problems < 1000)."""
COMPILE_RATE = 5000.0
"""Instructions per second one gcc process compiles at :data:`CFLAGS`, two at a time (the
estimate of :func:`estimate_seconds`; :data:`COLD_CFLAGS` at ~2.5x): fitted to ``python
benchmarks/compile.py`` on an idle 2-core machine, 2026-12-21, where the default structure
(its largest Function the full problem's Hessian, 143 000 instructions) took 23-25 s
(estimated 29), the self-centring one 35 s cold and 22 s after the default (36, 25), the
largest architecture 30-32 s (34)."""
LAST_FALLBACK: dict[str, str] = {}
"""Function name -> why it runs interpreted (empty when compiled)."""


def enabled() -> bool:
    """Whether compiling is allowed (``SBTV_JIT=0`` in the environment switches it off;
    read at each call, so a test or ``--no-compile`` can set it)."""
    return os.environ.get("SBTV_JIT", "1") != "0"


def c_compiler() -> str | None:
    """The C compiler on PATH (gcc, else cc), or None."""
    return shutil.which("gcc") or shutil.which("cc")


def cache_dir() -> Path:
    """Where compiled Functions are kept."""
    return Path(os.environ.get("SBTV_CACHE", Path.home() / ".cache" / "sbtv"))


def compiled(fn: ca.Function) -> ca.Function:
    """A compiled twin of ``fn`` from the cache (compiling it on a miss), or ``fn``."""
    return compiled_many([fn])[0]


def _flags(cold: bool) -> list[str]:
    return COLD_CFLAGS if cold else CFLAGS


_KEYS: weakref.WeakKeyDictionary[ca.Function, dict[bool, str]] = weakref.WeakKeyDictionary()
"""The cache keys computed so far, per Function object and flag set: serialising a QSS
problem's derivative Functions to hash them takes ~40 ms each, which the lean SQP's first
solve of an NLP paid again (0.25 s) after the NLP's compilation had computed them."""


def library(fn: ca.Function, cold: bool = False) -> Path:
    """Where the compiled ``fn`` is cached (a hash of its serialised form and the flags;
    ``cold``: at :data:`COLD_CFLAGS`), under the cache directory of the moment."""
    keys = _KEYS.setdefault(fn, {})
    if cold not in keys:
        keys[cold] = hashlib.sha256(fn.serialize().encode() + " ".join(_flags(cold)).encode()
                                    ).hexdigest()[:20]
    return cache_dir() / f"{fn.name()}_{keys[cold]}.so"


def uncached(fns: list[ca.Function], cold: Sequence[bool] | None = None
             ) -> list[ca.Function]:
    """Those of ``fns`` that would be compiled now (large enough, not in the cache)."""
    flags = list(cold) if cold is not None else [False] * len(fns)
    return [fn for fn, c in zip(fns, flags, strict=True)
            if fn.n_instructions() >= MIN_INSTRUCTIONS and not library(fn, c).exists()]


def compiled_many(fns: list[ca.Function], cold: Sequence[bool] | None = None
                  ) -> list[ca.Function]:
    """Compiled twins of several Functions; cache misses compile in parallel (one gcc
    process per Function, at most ``os.cpu_count()`` at a time); ``cold[i]``: ``fns[i]`` is
    evaluated rarely and compiled at :data:`COLD_CFLAGS`."""
    flags = list(cold) if cold is not None else [False] * len(fns)
    out = list(fns)
    if not enabled():
        for fn in fns:
            LAST_FALLBACK[fn.name()] = "SBTV_JIT=0"
        return out
    cc = c_compiler()
    todo: list[tuple[int, Path]] = []
    for i, fn in enumerate(fns):
        if fn.n_instructions() < MIN_INSTRUCTIONS:
            continue
        if cc is None:
            LAST_FALLBACK[fn.name()] = "no C compiler on PATH"
            continue
        todo.append((i, library(fn, flags[i])))
    missing = [(i, lib) for i, lib in todo if not lib.exists()]
    with _compile_lock(bool(missing)):
        # another process may have compiled them while this one waited for the lock
        missing = [(i, lib) for i, lib in missing if not lib.exists()]
        _compile(cc, fns, missing, flags)
    for i, lib in todo:
        fn = fns[i]
        if not lib.exists():
            continue
        try:
            out[i] = ca.external(fn.name(), str(lib))
            LAST_FALLBACK.pop(fn.name(), None)
        except RuntimeError as exc:
            LAST_FALLBACK[fn.name()] = f"{type(exc).__name__}: {exc}"
    return out


def ensure_library(fn: ca.Function, cold: bool = False) -> Path | None:
    """The cached library of ``fn``, compiled now when missing whatever its size (the lean
    SQP calls even small Functions by their C entry points: :mod:`sbtv.solvers.sqp.lean`),
    or None (no compiler, ``SBTV_JIT=0``, or gcc failed: the reason in
    :data:`LAST_FALLBACK`)."""
    lib = library(fn, cold)
    if lib.exists():
        return lib
    if not enabled():
        return None
    cc = c_compiler()
    if cc is None:
        LAST_FALLBACK[fn.name()] = "no C compiler on PATH"
        return None
    with _compile_lock(True):
        if not lib.exists():
            _compile(cc, [fn], [(0, lib)], [cold])
    return lib if lib.exists() else None


@contextlib.contextmanager
def _compile_lock(needed: bool) -> Iterator[None]:
    """Hold the cache's compile lock (``<cache>/.compile.lock``, an exclusive flock) while
    this process compiles, so the workers of one machine compile each Function once: the
    others wait and then load the library (a Dask or process-pool study started cold
    compiled every Function once per worker, racing on the cache). Without a compile to
    do, nothing is locked."""
    if not needed:
        yield
        return
    try:
        cache_dir().mkdir(parents=True, exist_ok=True)
        fh = open(cache_dir() / ".compile.lock", "a+")  # noqa: SIM115
    except OSError:  # an unwritable cache: compiling will fail and fall back anyway
        yield
        return
    with fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


COLD_SPEEDUP = 2.5
"""How much faster gcc compiles at :data:`COLD_CFLAGS` than at :data:`CFLAGS` (8.5 s
against 22 s for the default full Hessian)."""


def estimate_seconds(n_instructions: list[int], cores: int | None = None,
                     cold: Sequence[bool] | None = None) -> float:
    """Wall time (s) gcc is expected to take for Functions of these instruction counts,
    compiled ``cores`` at a time (default: this machine's): each takes
    ``n / COMPILE_RATE`` s (``cold[i]``: at :data:`COLD_CFLAGS`, :data:`COLD_SPEEDUP` times
    faster), and the batch at least its longest Function and at least the total spread
    over the cores. An estimate from :data:`COMPILE_RATE`, measured on an idle 2-core
    machine (benchmarks/compile.py); a loaded machine takes longer."""
    if not n_instructions:
        return 0.0
    flags = list(cold) if cold is not None else [False] * len(n_instructions)
    each = [n / COMPILE_RATE / (COLD_SPEEDUP if c else 1.0)
            for n, c in zip(n_instructions, flags, strict=True)]
    k = max(1, cores or os.cpu_count() or 1)
    return max(max(each), sum(each) / k)


def _compile(cc: str | None, fns: list[ca.Function], missing: list[tuple[int, Path]],
             cold: list[bool]) -> None:
    """Compile the ``missing`` Functions (index into ``fns``, target library) in parallel,
    announcing the batch with its estimated time and each Function as it completes."""
    if not missing:
        return
    sizes = [fns[i].n_instructions() for i, _ in missing]
    cores = max(1, os.cpu_count() or 1)
    names = ", ".join(fns[i].name() for i, _ in missing)
    LOG.info("compiling %d function(s) of this model structure (%s): about %.0f s on %d "
             "core(s), once per machine and structure, cached in %s; SBTV_JIT=0 or "
             "--no-compile runs them interpreted instead (no wait, each envelope 2-2.5x "
             "slower)", len(missing), names,
             estimate_seconds(sizes, cores, [cold[i] for i, _ in missing]), cores,
             cache_dir())
    t_start = time.perf_counter()
    done = 0
    with tempfile.TemporaryDirectory() as tmp:
        running: list[tuple[int, Path, Path, subprocess.Popen[bytes], float]] = []
        # the largest first, and a free core takes the next as soon as any gcc ends: the
        # batch then takes about its longest Function or its total over the cores
        queue = sorted(missing, key=lambda job: -fns[job[0]].n_instructions())
        while queue or running:
            while queue and len(running) < cores:
                i, lib = queue.pop(0)
                try:
                    running.append((i, lib, *_start_compile(cc or "gcc", fns[i], lib,
                                                            Path(tmp), _flags(cold[i])),
                                    time.perf_counter()))
                except (OSError, RuntimeError) as exc:
                    LAST_FALLBACK[fns[i].name()] = f"{type(exc).__name__}: {exc}"
            if not running:  # every remaining start failed
                continue
            k = _first_done(running)
            i, lib, out_so, proc, t0 = running.pop(k)
            try:
                proc.wait(timeout=max(1.0, COMPILE_TIMEOUT - (time.perf_counter() - t0)))
                if proc.returncode != 0:
                    err = (Path(tmp) / lib.stem / "gcc.err").read_bytes()
                    raise RuntimeError(f"{cc} failed: {err.decode(errors='replace')[-500:]}")
                lib.parent.mkdir(parents=True, exist_ok=True)
                os.replace(out_so, lib)  # atomic: concurrent runs never load half a file
                done += 1
                LOG.info("compiled %s (%d of %d) in %.1f s", fns[i].name(), done,
                         len(missing), time.perf_counter() - t0)
            except (subprocess.SubprocessError, OSError, RuntimeError) as exc:
                proc.kill()
                out_so.unlink(missing_ok=True)
                LAST_FALLBACK[fns[i].name()] = f"{type(exc).__name__}: {exc}"
                LOG.warning("compiling %s failed; it runs interpreted (%s)", fns[i].name(),
                            LAST_FALLBACK[fns[i].name()][:200])
    LOG.info("compiling done: %d of %d function(s) in %.1f s", done, len(missing),
             time.perf_counter() - t_start)


def _first_done(running: list[tuple[int, Path, Path, subprocess.Popen[bytes], float]]
                ) -> int:
    """Index of a finished gcc in ``running`` (polling every 50 ms), or of one past
    :data:`COMPILE_TIMEOUT` (its ``communicate`` then times out at once)."""
    while True:
        for k, job in enumerate(running):
            if job[3].poll() is not None or time.perf_counter() - job[4] > COMPILE_TIMEOUT:
                return k
        time.sleep(0.05)


def _start_compile(cc: str, fn: ca.Function, lib: Path, tmp: Path, flags: list[str]
                   ) -> tuple[Path, subprocess.Popen[bytes]]:
    """Generate C for ``fn`` in ``tmp`` and start gcc on it (returns the output path)."""
    work = tmp / lib.stem
    work.mkdir()
    src = work / f"{fn.name()}.c"
    gen = ca.CodeGenerator(src.name, {"with_header": False})
    gen.add(fn)
    gen.generate(str(work) + os.sep)
    # the output must live on the cache's file system for os.replace to be atomic
    out = lib.parent / f".{lib.name}.{os.getpid()}.tmp"
    lib.parent.mkdir(parents=True, exist_ok=True)
    # gcc's messages go to a file: a pipe nobody reads while others compile could fill up
    # and stall it
    with open(work / "gcc.err", "wb") as err:
        proc = subprocess.Popen([cc, *flags, str(src), "-o", str(out), "-lm"],
                                stdout=subprocess.DEVNULL, stderr=err)
    return out, proc
