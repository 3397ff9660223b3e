"""Quantities derived from a parameter set for people (``sbtv vehicle show``): static
loads, the design-pose geometry measured by the kinematics, the loaded radii.

Separate from :mod:`sbtv.model.params` so that the parameter declarations import nothing
of the kinematics (which builds on them).
"""

from __future__ import annotations

from sbtv.model.kinematics import design_loaded_radius, geometry_at_design
from sbtv.model.params import Vehicle, static_wheel_load


def derived_quantities(veh: Vehicle) -> dict[str, tuple[float, str, str]]:
    """Quantities derived from the parameters, ``name -> (value, unit, how)``."""
    out: dict[str, tuple[float, str, str]] = {}
    out["chassis.body_mass"] = (veh.body_mass, "kg", "total mass minus four uprights and wheels")
    out["static_load_front"] = (static_wheel_load(veh, "front"), "N",
                                "per front wheel, from cog_x")
    out["static_load_rear"] = (static_wheel_load(veh, "rear"), "N", "per rear wheel, from cog_x")
    for axle_name in ("front", "rear"):
        geo = geometry_at_design(veh, axle_name)
        out[f"{axle_name}.design_loaded_radius"] = (
            float(design_loaded_radius(veh, axle_name)), "m", "r_0 - static load / c_z")
        out[f"{axle_name}.scrub_radius"] = (
            geo["scrub_radius"], "m", "measured on the design pose (> 0 ground point "
            "inboard; ~ kingpin_offset - r_S tan(KPI) + spacer_width)")
        out[f"{axle_name}.kingpin_offset_with_spacer"] = (
            geo["kingpin_offset"], "m", "measured on the design pose, with spacer")
        out[f"{axle_name}.caster_trail_with_offset"] = (
            geo["caster_trail"], "m", "measured on the design pose, with wheel_x_offset")
        out[f"{axle_name}.track_with_spacer"] = (2 * geo["half_track"], "m",
                                                 "measured on the design pose")
    return out
