"""sbtv: performance envelopes (g-g diagrams) and steering-system ratings from QSS vehicle NLPs.

>>> import sbtv
>>> env = sbtv.envelope("x5_e70_sbtv", mode="sbtv", speed_kph=50, mu=1.0)  # doctest: +SKIP
>>> env.pi, env.pi_acc                                                        # doctest: +SKIP
"""

import logging
from typing import Any

__version__ = "0.3.0"

logging.getLogger("sbtv").addHandler(logging.NullHandler())  # the application configures

_LAZY = {"envelope", "steering_characteristic", "yaw_moment_diagram", "load_vehicle",
         "default_vehicle", "EnvelopeSettings", "YMDSettings"}


def __getattr__(name: str) -> Any:  # lazy: `sbtv --version` need not import CasADi
    if name in ("envelope", "steering_characteristic", "yaw_moment_diagram"):
        from sbtv import api

        return getattr(api, name)
    if name in ("load_vehicle", "default_vehicle"):
        from sbtv.model import params

        return getattr(params, name)
    if name == "EnvelopeSettings":
        from sbtv.problem.envelope import EnvelopeSettings

        return EnvelopeSettings
    if name == "YMDSettings":
        from sbtv.problem.ymd import YMDSettings

        return YMDSettings
    raise AttributeError(f"module 'sbtv' has no attribute {name!r}")
