"""Quick-look matplotlib plots of envelopes and steering characteristics."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from sbtv.style import CRITERION_FAMILIES, CRITERION_KEY, MARKERS, criterion_family

if TYPE_CHECKING:
    from sbtv.problem.envelope import Envelope
    from sbtv.problem.steering import SteeringCharacteristic


def _axes(ax: Any) -> tuple[Any, Any]:
    # no matplotlib.use() here: the caller's backend (Jupyter inline, a GUI, or the Agg
    # that matplotlib itself falls back to without a display) is left alone
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(figsize=(6.5, 5.0))
    else:
        fig = ax.figure
    return fig, ax


def plot_envelope(env: Envelope, path: str | None = None, ax: Any = None, label: str | None = None
                  ) -> Any:
    """g-g plot: a_y over a_x, points marked by border criterion, failures as red x."""
    fig, ax = _axes(ax)
    pts = env.solved
    lab = label or f"{env.mode} {env.speed * 3.6:.0f} km/h, mu={env.mu:g}"
    if not env.settings.accelerating_only:
        lab += f", PI={env.pi:.1f}"
    lab += f", PI_acc={env.pi_acc:.1f}"
    line, = ax.plot([p.ax for p in pts], [p.ay for p in pts], "-", lw=1.2, label=lab)
    seen = set(ax.get_legend_handles_labels()[1])
    keys: dict[str, str] = getattr(ax, "_sbtv_markers", {})
    ax._sbtv_markers = keys
    names = dict(CRITERION_FAMILIES)
    for p in pts:
        key = criterion_family(p.border)  # a marker per family: a few shapes, not 13-30
        mk = keys.setdefault(key, MARKERS[len(keys) % len(MARKERS)])
        text = " + ".join(names.get(k, k) for k in key.split("+")) if key != "none" else \
            "no limit active"
        ax.plot(p.ax, p.ay, mk, color=line.get_color(), ms=6, mfc="none",
                label=f"{key}: {text}" if key not in seen else None)
        seen.add(key)
    for p in env.failed:
        ax.plot(p.ax_target if p.ax_target is not None else p.ax, 0.0, "x", color="red",
                ms=8, label="failed" if "failed" not in seen else None)
        seen.add("failed")
    if path and not getattr(fig, "_sbtv_key", False):  # the key under the plot, once
        fig.subplots_adjust(bottom=0.3)
        fig.text(0.02, 0.01, CRITERION_KEY, fontsize=6, wrap=True, va="bottom")
        fig._sbtv_key = True
    return _finish(fig, ax, path, "a_x (m/s²)", "a_y (m/s²)", tight=False)


def _finish(fig: Any, ax: Any, path: str | None, xlabel: str, ylabel: str,
            tight: bool = True) -> Any:
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    if path:
        if tight:
            fig.tight_layout()
        fig.savefig(path, dpi=120)
    return ax


def plot_steering(sc: SteeringCharacteristic, path: str | None = None, ax: Any = None) -> Any:
    """Steering characteristic: alpha_f - alpha_r over a_y with the fitted SI line."""
    import numpy as np

    fig, ax = _axes(ax)
    ok = [p for p in sc.points if p.success]
    ay = np.array([p.ay for p in ok])
    da = np.array([sc.slip_angle_difference(p) for p in ok])
    lab = f"{sc.mode}: SI={sc.steering_index:.4g} rad/(m/s²)"
    if np.isfinite(sc.critical_speed):
        lab += f", v_crit={sc.critical_speed * 3.6:.0f} km/h"
    line, = ax.plot(ay, np.degrees(da), "o-", ms=4, label=lab)
    lo, hi = sc.fit_range
    xs = np.linspace(lo, hi, 10)
    ax.plot(xs, np.degrees(sc.fit_intercept + sc.steering_index * xs), "--",
            color=line.get_color(), lw=1)
    return _finish(fig, ax, path, "a_y (m/s²)", "alpha_f - alpha_r (deg)")


KC_PANELS = (("camber", "camber [deg]", 57.29577951308232), ("toe", "toe [deg]", 57.29577951308232),
             ("caster", "caster [deg]", 57.29577951308232),
             ("kpi", "kingpin inclination [deg]", 57.29577951308232),
             ("kingpin_offset", "kingpin offset [mm]", 1e3),
             ("scrub_radius", "scrub radius [mm]", 1e3), ("trail", "mech. trail [mm]", 1e3),
             ("roll_centre", "roll centre [mm]", 1e3),
             ("anti_brake", "anti-dive / anti-lift braking [%]", 100.0),
             ("mr_spring", "spring motion ratio [-]", 1.0),
             ("wheel_rate", "spring wheel rate [N/mm]", 1e-3),
             ("steering_ratio", "steer gain [deg/mm]", 0.05729577951308232))
"""The K&C plot's panels: (quantity, label, display factor)."""


def plot_kc(veh: Any, tables: list[Any], folder: Any) -> list[Any]:
    """K&C plots (:mod:`sbtv.model.kc`): one figure per axle and sweep,
    ``kc_<axle>_<sweep>.png`` in ``folder`` (made if missing); returns the paths."""
    from pathlib import Path

    import matplotlib.pyplot as plt

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for t in tables:
        x_name, x_label = (("wheel_travel", "wheel travel [mm]") if t.sweep == "travel"
                           else ("rack_travel", "rack travel [mm]"))
        fig, axes = plt.subplots(3, 4, figsize=(13, 8.5), sharex=True)
        x = t.values[x_name] * 1e3
        for ax, (name, label, factor) in zip(axes.ravel(), KC_PANELS, strict=True):
            ax.plot(x, t.values[name] * factor, "-o", ms=3, lw=1.2)
            ax.set_title(label, fontsize=9)
            ax.grid(True, alpha=0.3)
        for ax in axes[-1]:
            ax.set_xlabel(x_label)
        ax0 = getattr(veh, t.axle)
        kind = ax0.linkage if ax0.kinematics == "hardpoints" else "kingpin axis"
        fig.suptitle(f"{veh.name}: {t.axle} axle K&C ({kind}), left corner")
        fig.tight_layout()
        path = folder / f"kc_{t.axle}_{t.sweep}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        out.append(path)
    return out
