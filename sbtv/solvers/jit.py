"""Compiled CasADi Functions with an on-disk cache, and a clean fallback.

The SQP evaluates f, g, their derivatives and the Hessian of the Lagrangian in one
CasADi call per iteration; on the QSS problem that call takes 0.8 ms in CasADi's
SX virtual machine and 0.24 ms compiled (measured here, gcc -O1). Compiling takes
~25 s, so the shared library is cached under ``$SBTV_CACHE`` (default
``~/.cache/sbtv``), keyed by a hash of the serialised Function and the compiler
flags: the cost is paid once per machine and vehicle structure. If there is no C
compiler, or compiling or loading fails, the interpreted Function is used and the
reason is kept in :data:`LAST_FALLBACK`.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

CFLAGS = ["-O1", "-fPIC", "-shared"]
"""-O1: -O2/-O3 compile several times longer for the same evaluation speed here."""
COMPILE_TIMEOUT = 600
"""Seconds before a compilation is abandoned (and the interpreted Function used)."""
MIN_INSTRUCTIONS = 20000
"""Smaller Functions stay interpreted: compiling them costs more than it saves (the QSS
problems have ~150 000 instructions, the Hock-Schittkowski problems < 1000)."""
LAST_FALLBACK: dict[str, str] = {}
"""Function name -> why it runs interpreted (empty when compiled)."""


def cache_dir() -> Path:
    """Where compiled Functions are kept."""
    return Path(os.environ.get("SBTV_CACHE", Path.home() / ".cache" / "sbtv"))


def compiled(fn: ca.Function) -> ca.Function:
    """A compiled twin of ``fn`` from the cache (compiling it on a miss), or ``fn``."""
    if fn.n_instructions() < MIN_INSTRUCTIONS:
        return fn
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        LAST_FALLBACK[fn.name()] = "no C compiler on PATH"
        return fn
    key = hashlib.sha256(fn.serialize().encode() + " ".join(CFLAGS).encode()).hexdigest()[:20]
    lib = cache_dir() / f"{fn.name()}_{key}.so"
    try:
        if not lib.exists():
            lib.parent.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryDirectory() as tmp:
                src = Path(tmp) / f"{fn.name()}.c"
                gen = ca.CodeGenerator(src.name, {"with_header": False})
                gen.add(fn)
                gen.generate(tmp + os.sep)
                out = Path(tmp) / lib.name
                subprocess.run([cc, *CFLAGS, str(src), "-o", str(out), "-lm"], check=True,
                               capture_output=True, timeout=COMPILE_TIMEOUT)
                os.replace(out, lib)  # atomic: concurrent runs never load half a file
        ext = ca.external(fn.name(), str(lib))
        LAST_FALLBACK.pop(fn.name(), None)
        return ext
    except (subprocess.SubprocessError, OSError, RuntimeError) as exc:
        LAST_FALLBACK[fn.name()] = f"{type(exc).__name__}: {exc}"
        return fn
