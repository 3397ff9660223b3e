"""The key of a built lean module (``lean.c``): which source and which DAQP it was built for.

Kept free of imports beyond the standard library: ``setup.py`` loads this file by its path
to stamp the module it builds at ``pip install`` (CasADi in the isolated build environment
gives DAQP's headers), and :mod:`sbtv.solvers.sqp.lean` computes the same key at run time
from the installed CasADi. A module whose stamp differs (``lean.c`` edited in an editable
install, or another CasADi at run time than at build time: the DAQP structs it was compiled
against may have changed) is not used; the module is then built on first use instead.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

SOURCE = Path(__file__).with_name("lean.c")
"""The C source of the lean path."""
KEY_MACRO = "SBTV_LEAN_KEY"
"""The preprocessor macro the key is compiled in as (``sbtv_lean_key()`` returns it)."""


def lean_key(casadi_dir: Path, source: Path = SOURCE) -> str:
    """A 20-hex-digit hash of the C source and of every DAQP header in ``casadi_dir``
    (``casadi/include/daqp/*.h``: the layouts of the structs the module passes to DAQP)."""
    h = hashlib.sha256(source.read_bytes())
    for header in sorted((casadi_dir / "include" / "daqp").glob("*.h")):
        h.update(header.name.encode())
        h.update(header.read_bytes())
    return h.hexdigest()[:20]
