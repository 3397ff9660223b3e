"""The task-shaped Python API: ``sbtv.envelope(...)``, ``sbtv.steering_characteristic(...)``."""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

from sbtv.conventions import DEFAULT_VEHICLE, MODES, MU_RANGE, SPEED_RANGE_KPH, in_range
from sbtv.errors import ConfigError
from sbtv.model.architecture import VEHICLE_ARCHITECTURE, Architecture, resolve
from sbtv.model.params import Vehicle, load_vehicle
from sbtv.problem.envelope import Envelope, EnvelopeComputer, EnvelopeSettings
from sbtv.problem.qss import ProblemCache, QSSProblem, SlipLimits, slip_limits
from sbtv.problem.steering import FIT_FRACTION, SteeringCharacteristic, compute_steering
from sbtv.problem.ymd import YawMomentDiagram, YMDComputer, YMDSettings
from sbtv.units import kph_to_mps

PROBLEMS = ProblemCache()
"""The process's compiled QSS problems, keyed by :class:`sbtv.problem.qss.QSSStructure`."""
MIN_STEER_POINTS = 4
"""Fewest points of a steering characteristic (SI needs >= 3 in the fit range)."""


def get_problem(vehicle: Vehicle, problems: ProblemCache | None = None,
                settings: EnvelopeSettings | None = None,
                architecture: str | Architecture | None = None) -> QSSProblem:
    """The compiled QSS problem of ``vehicle``'s structure from ``problems`` (default: the
    process's :data:`PROBLEMS`), built on first use; with the self-centring row when
    ``settings`` require it (``require = "self_centring"``); for ``architecture`` (a mode
    name, ``vehicle`` or an :class:`~sbtv.model.architecture.Architecture`; default: the
    thesis' modes, which share one problem)."""
    sc = settings is not None and settings.require == "self_centring"
    arch = None if architecture is None else resolve(architecture, vehicle)
    # not `problems or PROBLEMS`: an empty cache has len 0, so a fresh ProblemCache was
    # passed over for the process's and stayed empty
    return (PROBLEMS if problems is None else problems).get(vehicle, sc, arch)


def resolve_vehicle(vehicle: str | Vehicle, overrides: Mapping[str, Any] | None = None
                    ) -> Vehicle:
    """A Vehicle from a bundled name, a path or a Vehicle, with validated overrides."""
    if isinstance(vehicle, Vehicle):
        return vehicle.with_overrides(overrides) if overrides else vehicle
    return load_vehicle(vehicle, overrides)


def _check(mode: str | Architecture, speed_kph: float, mu: float, slip: SlipLimits) -> None:
    if isinstance(mode, Architecture):
        mode.validate("<arguments>", "mode")
    elif mode not in (*MODES, VEHICLE_ARCHITECTURE):
        raise ConfigError("<arguments>", "mode",
                          f"one of {[*MODES, VEHICLE_ARCHITECTURE]} or an Architecture", mode)
    if not in_range(speed_kph, SPEED_RANGE_KPH):
        raise ConfigError("<arguments>", "speed_kph",
                          "a speed in [{:g}, {:g}] km/h".format(*SPEED_RANGE_KPH), speed_kph)
    if not in_range(mu, MU_RANGE):
        raise ConfigError("<arguments>", "mu",
                          "a friction coefficient in [{:g}, {:g}]".format(*MU_RANGE), mu)
    slip_limits(slip)


def envelope(vehicle: str | Vehicle = DEFAULT_VEHICLE, mode: str | Architecture = "sbtv",
             speed_kph: float = 50.0, mu: float = 1.0, slip_limits: SlipLimits = "drivable",
             solver: str = "ipopt", settings: EnvelopeSettings | None = None,
             overrides: Mapping[str, Any] | None = None, accelerating_only: bool = False,
             problems: ProblemCache | None = None) -> Envelope:
    """Compute a performance envelope.

    Parameters
    ----------
    vehicle : str or Vehicle
        Bundled vehicle name, TOML path or a :class:`Vehicle`.
    mode : {"sbw", "sbtv", "combined", "vehicle"} or Architecture
        Steering mode (a thesis mode on the vehicle's powertrain axle), the vehicle file's
        own ``[architecture]`` (``vehicle``) or any actuator architecture
        (:class:`sbtv.model.architecture.Architecture`).
    speed_kph : float
        Vehicle speed (km/h).
    mu : float
        Road friction coefficient (-).
    slip_limits : str or dict
        Drivability preset (``drivable``, ``tight``, ``off``) or explicit limits.
    solver : str
        NLP solver name.
    settings : EnvelopeSettings, optional
        Point counts and refinement tolerances.
    overrides : mapping, optional
        Vehicle parameter overrides (dotted paths, SI units).
    accelerating_only : bool
        Compute only the a_x >= 0 side (thesis chapter 8).
    problems : ProblemCache, optional
        Where the compiled problem comes from (default: the process's ``PROBLEMS``).

    Returns
    -------
    Envelope
        Points with states, border criteria and solver statistics; ``pi``, ``pi_acc``.
    """
    _check(mode, speed_kph, mu, slip_limits)
    veh = resolve_vehicle(vehicle, overrides)
    st = settings or EnvelopeSettings(solver=solver)
    if accelerating_only:
        st.accelerating_only = True
    t0 = time.perf_counter()
    prob = get_problem(veh, problems, st, mode)
    build = time.perf_counter() - t0
    comp = EnvelopeComputer(prob, veh, mode, kph_to_mps(speed_kph), mu, slip_limits, st)
    pts = comp.run()
    return Envelope(mode=comp.mode, architecture=comp.arch, speed=comp.speed, mu=mu,
                    slip_limits=slip_limits, settings=st, points=pts, build_time=build,
                    wall_time=time.perf_counter() - t0,
                    vehicle_name=veh.name, vehicle=veh, multistart=dict(comp.multistart))


def steering_characteristic(vehicle: str | Vehicle = DEFAULT_VEHICLE,
                            mode: str | Architecture = "sbtv",
                            speed_kph: float = 50.0, mu: float = 1.0,
                            slip_limits: SlipLimits = "drivable", solver: str = "ipopt",
                            n_points: int = 10, fit_fraction: float = FIT_FRACTION,
                            overrides: Mapping[str, Any] | None = None,
                            envelope_result: Envelope | None = None,
                            problems: ProblemCache | None = None,
                            tv_yaw: str = "zero") -> SteeringCharacteristic:
    """Compute the steering characteristic, SI and v_crit (thesis ch. 6).

    ``envelope_result`` (same vehicle, mode and operating point) supplies the
    a_y-at-a_x=0 end point; without it that point is computed first. ``tv_yaw``
    (:data:`sbtv.problem.steering.TV_YAW`): ``zero`` (default) holds the torque-vectoring
    yaw moment of a redundant architecture at zero, ``free`` leaves it to the least-rack
    point.
    """
    from sbtv.problem.steering import TV_YAW

    if tv_yaw not in TV_YAW:
        raise ConfigError("<arguments>", "tv_yaw", f"one of {list(TV_YAW)}", tv_yaw)
    _check(mode, speed_kph, mu, slip_limits)
    if n_points < MIN_STEER_POINTS:
        raise ConfigError("<arguments>", "n_points", f"an integer >= {MIN_STEER_POINTS}",
                          n_points)
    veh = resolve_vehicle(vehicle, overrides)
    prob = get_problem(veh, problems, architecture=mode)
    st = EnvelopeSettings(solver=solver)
    comp = EnvelopeComputer(prob, veh, mode, kph_to_mps(speed_kph), mu, slip_limits, st)
    ax0 = None
    if envelope_result is not None and envelope_result.settings.frame == "vehicle":
        ax0 = next((p for p in envelope_result.points if p.kind == "ay_at_ax0"), None)
    if ax0 is None or not ax0.success:
        eq = comp.solve_straight(0.0, None, "equilibrium", brake_free=False)
        ax0 = comp.ay_at_ax0(eq)
    if not ax0.success:  # recorded, not raised: the failed end point is the result
        nan = float("nan")
        return SteeringCharacteristic(mode=comp.mode, speed=comp.speed, mu=mu,
                                      wheelbase=veh.wheelbase, points=[ax0],
                                      steering_index=nan, fit_intercept=nan,
                                      fit_range=(nan, nan), fit_points=0,
                                      reason="the a_y-at-a_x=0 end point did not converge: "
                                             f"{ax0.status} ({ax0.message})")
    return compute_steering(comp, ax0, n_points, fit_fraction, tv_yaw)


def yaw_moment_diagram(vehicle: str | Vehicle = DEFAULT_VEHICLE,
                       mode: str | Architecture = "sbw", speed_kph: float = 50.0,
                       mu: float = 1.0, settings: YMDSettings | None = None,
                       overrides: Mapping[str, Any] | None = None,
                       problems: ProblemCache | None = None) -> YawMomentDiagram:
    """Compute a yaw-moment diagram (Milliken moment method, :mod:`sbtv.problem.ymd`).

    Parameters
    ----------
    vehicle : str or Vehicle
        Bundled vehicle name, TOML path or a :class:`Vehicle`.
    mode : str or Architecture
        Steering mode or actuator architecture, as for :func:`envelope`.
    speed_kph : float
        Speed of a constant-speed diagram (km/h); a constant-radius diagram starts from
        straight running at this speed.
    mu : float
        Road friction coefficient (-).
    settings : YMDSettings, optional
        Grid (body slip angles, steering inputs), kind, steering input, slip limits, solver.
    overrides : mapping, optional
        Vehicle parameter overrides (dotted paths, SI units).
    problems : ProblemCache, optional
        Where the compiled problem comes from (default: the process's ``PROBLEMS``).

    Returns
    -------
    YawMomentDiagram
        Grid points (failed ones recorded with their status, NaN in the matrices), trims,
        limit, derivatives and control authority.
    """
    _check(mode, speed_kph, mu, "drivable")
    st = settings or YMDSettings()
    st.validate("<arguments>")
    veh = resolve_vehicle(vehicle, overrides)
    prob = get_problem(veh, problems, architecture=mode)
    return YMDComputer(prob, veh, mode, kph_to_mps(speed_kph), mu, st).run()
