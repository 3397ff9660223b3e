"""Build of sbtv's one C module at ``pip install``: the SQP's lean path.

``sbtv/solvers/sqp/lean.c`` is compiled by the machine's C compiler against DAQP's headers
from CasADi's wheel (CasADi is a build requirement in ``pyproject.toml``, so the isolated
build environment has it). The module is not linked to ``libdaqp``: at run time
:mod:`sbtv.solvers.sqp.lean` loads the installed CasADi's ``libdaqp.so`` first, and uses the
module only when its stamp (:func:`sbtv.solvers.sqp.leankey.lean_key`) matches that CasADi's
headers and the source. The extension is optional: without a compiler, or without CasADi
at build time, the install goes on and the module is built on first use (or the Python SQP
solves every point, and says so once).
"""

from __future__ import annotations

import importlib.util
import logging
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

HERE = Path(__file__).resolve().parent
LOG = logging.getLogger("sbtv.setup")


def _leankey():
    spec = importlib.util.spec_from_file_location(
        "sbtv_leankey", HERE / "sbtv" / "solvers" / "sqp" / "leankey.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


class BuildLean(build_ext):
    """build_ext with DAQP's include directory and the module's stamp from the build
    environment's CasADi; without CasADi the module is left to its first use."""

    def build_extensions(self) -> None:
        try:
            import casadi
        except ImportError as exc:
            LOG.warning("sbtv: no CasADi in the build environment (%s): the SQP's lean "
                        "path is built on first use", exc)
            return
        keys = _leankey()
        cas = Path(casadi.__file__).resolve().parent
        for ext in self.extensions:
            ext.include_dirs.append(str(cas / "include"))
            ext.define_macros.append((keys.KEY_MACRO, f'"{keys.lean_key(cas)}"'))
        super().build_extensions()


setup(
    ext_modules=[Extension("sbtv.solvers.sqp._lean", ["sbtv/solvers/sqp/lean.c"],
                           extra_compile_args=["-O2"], libraries=["m"], optional=True)],
    cmdclass={"build_ext": BuildLean},
)
