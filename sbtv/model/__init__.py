"""Vehicle physics as CasADi expressions: parameters, TMeasy tyre, kinematics, QSS equations.

This package imports no solver and nothing else from sbtv but :mod:`sbtv.errors`.
"""

from sbtv.model.params import Vehicle, bundled_vehicles, default_vehicle, load_vehicle

__all__ = ["Vehicle", "bundled_vehicles", "default_vehicle", "load_vehicle"]
