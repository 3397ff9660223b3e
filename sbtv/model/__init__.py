"""Vehicle physics as CasADi expressions: parameters, TMeasy tyre, kinematics, QSS equations.

This package imports no solver and nothing else from sbtv but :mod:`sbtv.errors`.
"""

# the modules whose vehicle checks every validation runs register them on import
from sbtv.model import architecture, linkage  # noqa: E402, F401, I001
from sbtv.model.params import Vehicle, bundled_vehicles, default_vehicle, load_vehicle

__all__ = ["Vehicle", "bundled_vehicles", "default_vehicle", "load_vehicle"]
