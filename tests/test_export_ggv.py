"""g-g-v exports read the way their consumers read them: TUM's global racing-line tool
(trajectory_planning_helpers: ``np.loadtxt(comments='#', delimiter=',')``, then the velocity
profile's acceleration limits) and TUM's online planner (``ggManager``: ``np.load`` and
CasADi linear interpolants over (V, g~, alpha)); their semantics on the default vehicle; and
the selection errors."""

import math
import shutil

import casadi as ca
import h5py
import numpy as np
import pytest
from helpers import run_small_study

from sbtv.errors import ConfigError
from sbtv.model.params import default_vehicle
from sbtv.report.export import diamond_radius, export, polar_radius
from sbtv.store import open_results

STUDY = """
[study]
name = "ggvtest"
[cases]
modes = ["sbtv"]
speeds_kph = [30.0, 90.0, 150.0]
mu = [1.0]
steering = false
[envelope]
n_initial = 7
max_points = 25
[grid]
[grid.parameters]
gravity = [8.0, 9.81]
"""


@pytest.fixture(scope="module")
def ggv_file(tmp_path_factory):
    return run_small_study(tmp_path_factory.mktemp("ggv"), STUDY, "ggvtest")


def _load_like_tph(path):
    """trajectory_planning_helpers.import_veh_dyn_info, as it reads and checks the files."""
    with open(path, "rb") as fh:
        data = np.loadtxt(fh, comments="#", delimiter=",")
    if data.ndim == 1:
        data = np.expand_dims(data, 0)
    return data


@pytest.mark.slow
def test_ggv_csv_loads_and_means_what_the_tool_assumes(ggv_file, tmp_path):
    out = tmp_path / "x5.ggv.csv"
    export(ggv_file, "ggv-csv", out, case="*gravity=9.81")
    ggv = _load_like_tph(out)
    machines = _load_like_tph(tmp_path / "x5.ax_max_machines.csv")
    # the tool's own checks
    assert ggv.shape == (3, 3) and machines.shape == (3, 2)
    assert not (np.any(ggv[:, 0] < 0) or np.any(ggv[:, 1:] > 50) or np.any(ggv[:, 1:] < 0))
    assert not (np.any(machines[:, 1] > 20) or np.any(machines[:, 1] < 0))
    assert np.all(np.diff(ggv[:, 0]) > 0)
    # its velocity profile's limits at a_y = 0 give back the envelope's ends: braking
    # -ax_tyre + ax_drag, accelerating min(ax_tyre, machines) + ax_drag, with
    # ax_drag = -v^2 drag_coeff / m and drag_coeff = 0.5 c_w A rho_air
    veh = default_vehicle()
    a = veh.aero
    drag_coeff = 0.5 * a.drag_coefficient * a.frontal_area * a.air_density
    m = veh.chassis.total_mass
    res = open_results(ggv_file)
    base = {round(c.attrs["speed_kph"] / 3.6, 9): c for c in res.cases.values()
            if math.isclose(c.attrs["gravity"], 9.81)}
    for v, ax_tyre, ay_max in ggv:
        c = base[round(v, 9)]
        ax_drag = -v**2 * drag_coeff / m
        mach = np.interp(v, machines[:, 0], machines[:, 1])
        assert -ax_tyre + ax_drag == pytest.approx(c.attrs["ax_min"], abs=1e-9)
        assert min(ax_tyre, mach) + ax_drag == pytest.approx(c.attrs["ax_max"], abs=1e-9)
        # the tyre's braking limit is far above the drive limit (not the drive limit, which
        # would cap its braking near 3 m/s^2)
        assert ax_tyre > 3.0 * mach
        assert ax_tyre > 8.0
        # ay_max: where the tyres carry no longitudinal force, between the envelope's a_y
        # at a_x = 0 and its absolute a_y,max
        assert min(c.attrs["ay_at_ax0"], c.attrs["ay_max"]) - 1e-9 <= ay_max
        assert ay_max <= c.attrs["ay_max"] + 1e-9
    text = out.read_text()
    for word in ("vehicle: x5_e70_sbtv", "mode: sbtv", "mu: 1.0", "sbtv 0.", "ax_max_mps2: tyre"):
        assert word in text


@pytest.mark.slow
def test_ggv_polar_loads_like_the_online_planner(ggv_file, tmp_path):
    out = export(ggv_file, "ggv-polar", tmp_path / "polar")
    res = open_results(ggv_file)
    for frame in ("vehicle", "velocity"):
        d = out / f"{frame}_frame"
        V = np.insert(np.load(d / "v_list.npy"), 0, 0.0)
        g = np.insert(np.load(d / "g_list.npy"), 0, 0.0)
        alpha = np.load(d / "alpha_list.npy")
        rho = np.load(d / "rho.npy")
        assert rho.shape == (3, 2, alpha.size)
        rho = np.insert(rho, 0, rho[0], axis=0)
        rho = np.insert(rho, 0, 1e-3 * np.ones_like(rho[0, 1]), axis=1)
        interp = ca.interpolant("rho", "linear", [V, g, alpha], rho.ravel(order="F"))
        diamond = {k: np.load(d / f"{k}.npy") for k in ("gg_exponent", "ax_min", "ax_max",
                                                         "ay_max")}
        for k, arr in diamond.items():
            assert arr.shape == (3, 2), k
        for c in res.cases.values():
            v, gv = c.attrs["speed_kph"] / 3.6, c.attrs["gravity"]
            ok = np.asarray(c.envelope["success"], bool)
            cx, cy = ("ax", "ay") if frame == "vehicle" else ("a_tangential", "a_normal")
            x = c.column("envelope", "outputs", cx)[ok]
            y = c.column("envelope", "outputs", cy)[ok]
            # every envelope point (and its mirror) is on the interpolated boundary
            for xi, yi in zip(x, y, strict=True):
                for sy in (1.0, -1.0):
                    r = float(interp(ca.vertcat(v, gv, math.atan2(xi, sy * yi))))
                    assert r == pytest.approx(math.hypot(xi, yi), rel=0.02, abs=0.02)
            # the planner's diamond constraints hold on the diamond's own boundary, and the
            # diamond lies inside the envelope
            i = list(np.load(d / "v_list.npy")).index(v)
            j = list(np.load(d / "g_list.npy")).index(gv)
            p, amin, amax, aymax = (float(diamond[k][i, j]) for k in diamond)
            assert 1.0 <= p <= 2.0 and amin < 0 < amax and aymax > 0
            # the fit's own angles include these 301 and the envelope's points
            a_half = np.union1d(np.linspace(-np.pi / 2, np.pi / 2, 301), np.arctan2(x, y))
            rd = diamond_radius(a_half, p, amin, amax, aymax)
            env = polar_radius(x, y, a_half)
            assert np.all(rd <= env + 1e-9)
            bx, by = rd * np.sin(a_half), rd * np.cos(a_half)
            lhs = abs(amin) * np.maximum(1 - np.minimum(np.abs(by) / aymax, 1) ** p,
                                         1e-3) ** (1 / p) - np.abs(bx)
            assert np.all(amax - bx >= -1e-9) and np.all(aymax - np.abs(by) >= -1e-9)
            assert np.all(lhs >= -1e-6)
    meta = (out / "sbtv_ggv.json").read_text()
    assert "area_ratio" in meta and "mode: sbtv" in meta


@pytest.mark.slow
def test_ggv_selection_errors(ggv_file, tmp_path):
    with pytest.raises(ConfigError, match="gravity"):  # two gravities, one file
        export(ggv_file, "ggv-csv", tmp_path / "a.ggv.csv")
    with pytest.raises(ConfigError, match="--case"):
        export(ggv_file, "ggv-csv", tmp_path / "a.ggv.csv", case="nothing*")
    with pytest.raises(ConfigError, match="--mode.*sbtv"):
        export(ggv_file, "ggv-csv", tmp_path / "a.ggv.csv", mode="sbw")
    with pytest.raises(ConfigError, match="--mu"):
        export(ggv_file, "ggv-csv", tmp_path / "a.ggv.csv", mu=0.5, case="*9.81")
    assert not (tmp_path / "a.ggv.csv").exists()
    # a partial envelope is not exported
    bad = tmp_path / "partial.h5"
    shutil.copy(ggv_file, bad)
    with h5py.File(bad, "a") as f:
        cid = next(iter(f["cases"]))
        f["cases"][cid].attrs["status"] = "partial"
    with pytest.raises(ConfigError, match="complete envelopes"):
        export(bad, "ggv-polar", tmp_path / "p")
    # a solver comparison is not a study
    cmp_file = tmp_path / "cmp.h5"
    shutil.copy(ggv_file, cmp_file)
    with h5py.File(cmp_file, "a") as f:
        f.attrs["kind"] = "solver_comparison"
    with pytest.raises(ConfigError, match="solver comparison"):
        export(cmp_file, "ggv-csv", tmp_path / "c.ggv.csv")


def test_several_modes_need_a_choice(tmp_path):
    path = run_small_study(tmp_path, """
[study]
name = "two"
[cases]
modes = ["sbw", "sbtv"]
speeds_kph = [50.0]
steering = false
[envelope]
n_initial = 5
max_points = 12
""", "two")
    with pytest.raises(ConfigError, match=r"--mode.*\['sbtv', 'sbw'\]"):
        export(path, "ggv-csv", tmp_path / "t.ggv.csv")
    out = export(path, "ggv-csv", tmp_path / "t.ggv.csv", mode="sbw")
    assert _load_like_tph(out).shape == (1, 3)


def test_a_diamond_that_cannot_fit_is_nan_with_a_reason():
    from sbtv.report.export import fit_diamond

    alpha = np.linspace(-np.pi, np.pi, 721)
    rho = np.where(alpha < 0, 0.0, 5.0)  # no braking at all: no diamond has |a_x,min| > 0
    fit = fit_diamond(alpha, rho)
    assert all(math.isnan(fit[k]) for k in ("gg_exponent", "ax_min", "ax_max", "ay_max"))
    assert "no diamond" in fit["reason"]
