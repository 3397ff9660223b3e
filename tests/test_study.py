"""Studies: schema errors with messages, grid expansion, HDF5 round trip, kill and resume,
worker failures, Dask equals serial."""

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from helpers import refused_study, tiny_study, write_study

from sbtv.errors import ConfigError, SbtvError
from sbtv.store.hdf5 import ResultsWriter, open_results, parts_dir
from sbtv.study import load_study
from sbtv.study.runner import run_study

SMALL = """
[study]
name = "small"
description = "test"
[cases]
modes = ["sbtv"]
speeds_kph = [50.0]
steering = true
steering_points = 5
[envelope]
n_initial = 3
max_points = 8
"""


def _err(tmp_path, text, *fragments):
    return refused_study(tmp_path, text, *fragments)


def test_typo_key(tmp_path):
    _err(tmp_path, SMALL.replace("speeds_kph", "speed_kph"), "cases.speed_kph",
         "did you mean 'cases.speeds_kph'")


def test_wrong_type(tmp_path):
    _err(tmp_path, SMALL.replace("steering = true", 'steering = "yes"'), "cases.steering",
         "true or false")


def test_retired_envelope_key_names_the_known_ones(tmp_path):
    # slope_tol went with the arc-length refinement; refine_tol replaces it
    _err(tmp_path, SMALL + "slope_tol = 0.25\n", "envelope.slope_tol", "refine_tol")


def test_out_of_range(tmp_path):
    _err(tmp_path, SMALL.replace("[50.0]", "[500.0]"), "cases.speeds_kph", "[5, 300] km/h")


def test_unknown_mode_and_parameter(tmp_path):
    _err(tmp_path, SMALL.replace('["sbtv"]', '["sbtv", "abs"]'), "cases.modes", "abs")
    _err(tmp_path, SMALL + '[grid]\nparameters = { "front.spacer_wdth" = [0.0] }\n',
         "grid.parameters.front.spacer_wdth", "did you mean front.spacer_width")


def test_empty_grid_and_invalid_grid_values(tmp_path):
    _err(tmp_path, SMALL + '[grid]\nparameters = { "front.spacer_width" = [] }\n',
         "grid.parameters.front.spacer_width", "non-empty list")
    _err(tmp_path, SMALL + '[grid]\nparameters = { "front.spacer_width" = [0.0, 0.5] }\n',
         "grid.parameters", "front.spacer_width", "[0, 0.2]")


def test_zip_needs_equal_lengths(tmp_path):
    _err(tmp_path, SMALL + '[grid]\ncombine = "zip"\nparameters = { "front.spacer_width" = '
         '[0.0, 0.01], "front.wheel_x_offset" = [0.0] }\n', "grid.parameters", "equal length")


def test_optimisation_section_validated(tmp_path):
    _err(tmp_path, SMALL + "[optimisation]\nparameters = []\n", "optimisation[0].parameters",
         "a table of parameter = [lo, hi]")
    _err(tmp_path, SMALL + '[optimisation]\nparameters = { "front.spacer_width" = [0.0, 0.5] }\n',
         "optimisation[0].parameters.front.spacer_width", "inside the parameter's range")
    _err(tmp_path, SMALL + '[optimisation]\nmethod = "genetic"\n'
         'parameters = { "front.spacer_width" = [0.0, 0.1] }\n', "optimisation[0].method",
         "differential-evolution")


def test_grid_expansion_counts(tmp_path):
    text = SMALL.replace('["sbtv"]', '["sbw", "sbtv"]').replace("[50.0]", "[50.0, 100.0]")
    text += ('[grid]\nparameters = { "front.spacer_width" = [0.0, 0.05, 0.1], '
             '"front.wheel_x_offset" = { start = -0.02, stop = 0.02, num = 2 } }\n')
    st = load_study(write_study(tmp_path, text))
    assert len(st.cases) == 2 * 2 * 3 * 2
    assert len({c.case_id for c in st.cases}) == len(st.cases)
    zipped = text.replace("[grid]", '[grid]\ncombine = "zip"').replace(
        '[0.0, 0.05, 0.1]', '[0.0, 0.05]')
    assert len(load_study(write_study(tmp_path, zipped, "z.toml")).cases) == 2 * 2 * 2


def test_sensitivity_expansion_shares_the_base_case(tmp_path):
    text = SMALL + ('[[sensitivity]]\nname = "geo"\nparameters = ["front.kingpin.caster_trail",'
                    ' "front.anti_roll_bar_rate"]\nrelative_step = 0.1\n')
    st = load_study(write_study(tmp_path, text))
    assert len(st.cases) == 1 + 2 * 2          # base + (minus, plus) per parameter
    entries = st.sensitivity_cases["geo"]["entries"]
    assert entries[0]["step"] == pytest.approx(0.003)
    assert entries[0]["base"] == st.cases[0].case_id


def test_case_ids_are_stable(tmp_path):
    a = load_study(write_study(tmp_path, SMALL, "a.toml"))
    b = load_study(write_study(tmp_path, SMALL, "b.toml"))
    assert [c.case_id for c in a.cases] == [c.case_id for c in b.cases]


@pytest.fixture(scope="module")
def serial_result(tmp_path_factory):
    d = tmp_path_factory.mktemp("serial")
    text = SMALL.replace('["sbtv"]', '["sbw", "sbtv"]')
    text += ('[[sensitivity]]\nname = "geo"\nmodes = ["sbtv"]\nparameters = '
             '["front.kingpin.kingpin_offset"]\nrelative_step = 0.1\nmetrics = ["pi", "si"]\n')
    p = d / "study.toml"
    p.write_text(textwrap.dedent(text))
    st = load_study(p)
    out = d / "serial.h5"
    summary = run_study(st, out, executor="serial", quiet=True)
    return st, out, summary


def test_hdf5_round_trip(serial_result):
    st, out, summary = serial_result
    assert summary.computed == len(st.cases) and summary.failed == 0
    res = open_results(out)
    assert res.attrs["study_name"] == "small" and "casadi" in " ".join(res.attrs)
    assert res.attrs["study_text"].strip().startswith("[study]")
    assert set(res.cases) == {c.case_id for c in st.cases}
    for c in res.cases.values():
        assert c.attrs["status"] == "ok"
        n = len(c.envelope["ax"])
        assert n == c.attrs["n_points"] and c.envelope["state"].shape == (n, 15)
        pi = c.attrs["performance_index"]
        ok = c.envelope["success"]
        from sbtv.problem.envelope import envelope_area

        assert pi == pytest.approx(envelope_area(c.envelope["ax"][ok], c.envelope["ay"][ok]))
        assert c.column("envelope", "outputs", "ay") == pytest.approx(c.envelope["ay"],
                                                                      abs=1e-12)
        rec = c.records()[0]
        assert "fz1" in rec and "rack" in rec and "border" in rec
    rows = res.sensitivity["geo"]
    assert {r["metric"] for r in rows} == {"pi", "si"}
    r = next(r for r in rows if r["metric"] == "pi")
    assert r["derivative"] == pytest.approx((r["value_plus"] - r["value_minus"])
                                            / (2 * r["step"]))
    assert r["method"] == "finite-difference"


def test_existing_file_needs_resume_or_overwrite(serial_result):
    st, out, _ = serial_result
    with pytest.raises(ConfigError, match="--resume"):
        run_study(st, out, executor="serial", quiet=True)
    again = run_study(st, out, executor="serial", quiet=True, resume=True)
    assert again.computed == 0 and again.skipped == len(st.cases)


def test_two_writers_cannot_share_a_file(serial_result, tmp_path):
    st, _, _ = serial_result
    out = tmp_path / "locked.h5"
    with ResultsWriter(out, st):
        with pytest.raises(SbtvError, match=rf"another sbtv run \(process {os.getpid()}\)"):
            ResultsWriter(out, st, resume=True)


def test_a_closed_run_leaves_no_lock_file_and_the_next_still_excludes(serial_result,
                                                                      tmp_path):
    st, _, _ = serial_result
    out = tmp_path / "locked.h5"
    lock = tmp_path / "locked.h5.lock"
    with ResultsWriter(out, st):
        assert lock.read_text() == str(os.getpid())
    assert not lock.exists()
    with ResultsWriter(out, st, overwrite=True):   # the next run makes and holds a new one
        assert lock.exists()
        with pytest.raises(SbtvError, match="another sbtv run"):
            ResultsWriter(out, st, resume=True)
    assert not lock.exists()


def _case_arrays(path):
    res = open_results(path)
    out = {}
    for cid, c in res.cases.items():
        out[cid] = (c.attrs["performance_index"], c.attrs["steering_index"],
                    np.asarray(c.envelope["ay"]), np.asarray(c.envelope["state"]))
    return out


def _same(a, b):
    assert set(a) == set(b)
    for k in a:
        assert a[k][0] == pytest.approx(b[k][0], rel=1e-9)
        assert a[k][1] == pytest.approx(b[k][1], rel=1e-9, nan_ok=True)
        np.testing.assert_allclose(a[k][2], b[k][2], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(a[k][3], b[k][3], rtol=1e-9, atol=1e-12)


@pytest.mark.slow
def test_kill_and_resume_equals_uninterrupted(serial_result, tmp_path):
    st, ref, _ = serial_result
    out = tmp_path / "killed.h5"
    cmd = [sys.executable, "-m", "sbtv.cli", "run", st.path, "--out", str(out),
           "--executor", "serial", "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    # wait for the first committed case, then SIGKILL in the middle of the run
    deadline = time.time() + 120
    n = 0
    while time.time() < deadline:
        line = proc.stdout.readline().decode()
        if ": ok" in line or ": failed" in line:
            n += 1
            if n == 2:
                break
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    # every committed case is readable (the killed run's parts, each a whole HDF5 file)
    held = len(open_results(out).cases)
    assert 1 <= held < len(st.cases)
    for part in parts_dir(out).rglob("*.h5"):
        with h5py.File(part, "r"):
            pass
    summary = run_study(st, out, executor="serial", quiet=True, resume=True)
    assert summary.skipped == held and summary.computed == len(st.cases) - held
    _same(_case_arrays(out), _case_arrays(ref))
    assert open_results(out).sensitivity["geo"]


def test_raising_case_is_recorded_and_the_study_goes_on(serial_result, tmp_path,
                                                        monkeypatch):
    st, _, _ = serial_result
    import sbtv.study.compute as comp

    real = comp._run
    bad = st.cases[1].case_id

    def flaky(inputs, cid, t0):
        if cid == bad:
            raise RuntimeError("boom in the model")
        return real(inputs, cid, t0)

    monkeypatch.setattr(comp, "_run", flaky)
    out = tmp_path / "flaky.h5"
    summary = run_study(st, out, executor="serial", quiet=True)
    assert summary.failed == 1
    res = open_results(out)
    assert res.cases[bad].attrs["status"] == "failed"
    assert "boom in the model" in res.cases[bad].attrs["error"]
    assert sum(c.attrs["status"] == "ok" for c in res.cases.values()) == len(st.cases) - 1


def test_local_processes_equal_serial(serial_result, tmp_path):
    st, ref, _ = serial_result
    out = tmp_path / "proc.h5"
    run_study(st, out, executor="processes", workers=2, quiet=True)
    _same(_case_arrays(out), _case_arrays(ref))


@pytest.mark.slow
def test_dask_local_cluster_equals_serial(serial_result, tmp_path):
    pytest.importorskip("distributed")
    st, ref, _ = serial_result
    out = tmp_path / "dask.h5"
    run_study(st, out, executor="dask", workers=2, quiet=True)
    _same(_case_arrays(out), _case_arrays(ref))


@pytest.mark.slow
def test_a_local_cluster_whose_workers_do_not_start_is_started_again(serial_result,
                                                                       tmp_path, monkeypatch,
                                                                       caplog):
    """Forked Dask workers that do not come up within WORKER_START_TIMEOUT (a forked worker
    hung so once, and the run with it for 15 minutes): the cluster is closed and started
    again with spawned workers, saying so, and the study's results are the serial ones."""
    distributed = pytest.importorskip("distributed")
    import logging

    from sbtv.study import runner

    st, ref, _ = serial_result
    methods: list[str] = []
    original = distributed.Client.wait_for_workers

    def first_times_out(self, n_workers=0, timeout=None):
        import dask

        methods.append(dask.config.get("distributed.worker.multiprocessing-method"))
        if len(methods) == 1:
            raise TimeoutError("simulated: the workers did not start")
        return original(self, n_workers, timeout=timeout)

    monkeypatch.setattr(distributed.Client, "wait_for_workers", first_times_out)
    monkeypatch.setattr(runner, "_start_methods", lambda: ["fork", "spawn"])
    out = tmp_path / "dask.h5"
    with caplog.at_level(logging.WARNING, logger="sbtv.study.runner"):
        run_study(st, out, executor="dask", workers=2, quiet=True)
    assert methods == ["fork", "spawn"]
    assert any("trying spawned workers" in r.message for r in caplog.records)
    _same(_case_arrays(out), _case_arrays(ref))


def test_a_local_cluster_that_never_gets_its_workers_is_a_clean_error(monkeypatch):
    """Neither forked nor spawned workers come up: each cluster is closed and the run
    ends with an error naming the time-out, instead of waiting for ever."""
    dask = pytest.importorskip("dask")
    from sbtv.study import runner

    tried, closed = [], []

    class Cluster:
        def __init__(self, **kw):
            tried.append(dask.config.get("distributed.worker.multiprocessing-method"))

        def scale(self, n):
            pass

        def close(self, timeout=None):
            closed.append("cluster")

    class Client:
        def __init__(self, cluster):
            pass

        def wait_for_workers(self, n, timeout):
            raise TimeoutError

        def close(self):
            closed.append("client")

    monkeypatch.setattr(runner, "_start_methods", lambda: ["fork", "spawn"])
    with pytest.raises(SbtvError, match=r"2 workers did not start within 60 s "
                                        r"\(forked or spawned\)"):
        runner._local_cluster(Client, Cluster, 2)
    assert tried == ["fork", "spawn"] and closed == ["client", "cluster"] * 2


def test_a_local_cluster_that_does_not_close_has_its_workers_killed(monkeypatch, caplog):
    """A half-started cluster that does not close within CLUSTER_CLOSE_TIMEOUT (seen on a
    loaded CI machine: the time-out ended the run and left two Dask workers behind) has the
    worker processes it started killed, and the run goes on to the next start method;
    processes that were there before are left alone."""
    import logging
    import multiprocessing

    dask = pytest.importorskip("dask")
    from sbtv.study import runner

    ctx = multiprocessing.get_context("spawn")
    old = ctx.Process(target=time.sleep, args=(30,), name="Dask Worker process (older)")
    old.start()
    started = []

    class Cluster:
        def __init__(self, **kw):
            self.method = dask.config.get("distributed.worker.multiprocessing-method")
            if self.method == "fork":
                p = ctx.Process(target=time.sleep, args=(30,),
                                name="Dask Worker process (from Nanny)")
                p.start()
                started.append(p)

        def scale(self, n):
            pass

        def close(self, timeout=None):
            if self.method == "fork":
                raise TimeoutError("simulated: the cluster does not close")

    class Client:
        def __init__(self, cluster):
            self.cluster = cluster

        def wait_for_workers(self, n, timeout):
            if self.cluster.method == "fork":
                raise TimeoutError

        def close(self):
            pass

    monkeypatch.setattr(runner, "_start_methods", lambda: ["fork", "spawn"])
    try:
        with caplog.at_level(logging.WARNING, logger="sbtv.study.runner"):
            cluster, _ = runner._local_cluster(Client, Cluster, 2)
        assert cluster.method == "spawn"
        assert started and not started[0].is_alive()
        assert old.is_alive()
        assert any("did not close within" in r.message for r in caplog.records)
    finally:
        old.kill()
        old.join()


@pytest.mark.slow
def test_cli_dry_run_lists_cases(tmp_path):
    p = write_study(tmp_path, SMALL.replace('["sbtv"]', '["sbw", "sbtv"]'))
    out = subprocess.run([sys.executable, "-m", "sbtv.cli", "run", str(p), "--dry-run"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "2 cases" in out.stdout and "sbw_50kph_mu1" in out.stdout


def test_cli_bad_study_fails_before_work(tmp_path):
    p = write_study(tmp_path, SMALL.replace("speeds_kph", "speeds"))
    out = subprocess.run([sys.executable, "-m", "sbtv.cli", "run", str(p)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "cases.speeds" in out.stderr


def test_dead_worker_is_a_failed_case(serial_result, tmp_path, monkeypatch):
    st, _, _ = serial_result
    victim = st.cases[0].case_id
    monkeypatch.setenv("SBTV_FAULT_KILL_CASE", victim)   # inherited by spawned workers
    out = tmp_path / "dead.h5"
    import multiprocessing

    # children of earlier tests in this xdist worker are not this pool's: a Dask worker
    # process of an earlier test's cluster was once still alive here (stop 39, CI at 4dcf47f)
    before = set(multiprocessing.active_children())
    summary = run_study(st, out, executor="processes", workers=2, quiet=True)
    res = open_results(out)
    assert summary.failed == 1
    assert res.cases[victim].attrs["status"] == "failed"
    assert "worker process died" in res.cases[victim].attrs["error"]
    assert all(c.attrs["status"] == "ok" for k, c in res.cases.items() if k != victim)
    # no worker of the broken pool outlives the run (one left writing its result into a
    # pipe nobody reads blocked pytest's exit after its summary)
    def pool_left():
        return [c for c in multiprocessing.active_children() if c not in before]

    deadline = time.time() + 10
    while pool_left() and time.time() < deadline:
        time.sleep(0.05)
    assert pool_left() == []


def test_road_friction_sensitivity_perturbs_the_case_mu(tmp_path):
    text = SMALL + ('[[sensitivity]]\nname = "road"\nparameters = ["mu"]\nrelative_step = 0.1\n')
    st = load_study(write_study(tmp_path, text))
    e = st.sensitivity_cases["road"]["entries"][0]
    mus = {c.case_id: c.inputs["mu"] for c in st.cases}
    assert (mus[e["minus"]], mus[e["base"]], mus[e["plus"]]) == pytest.approx((0.9, 1.0, 1.1))
    _err(tmp_path, SMALL + '[[sensitivity]]\nparameters = ["mu"]\nmethod = "exact"\n',
         "sensitivity[0].parameters", "use 'finite-difference' for mu")


def test_vehicle_file_relative_to_the_study(tmp_path, vehicle, monkeypatch):
    import tomli_w

    from sbtv.model.params import to_dict

    data = to_dict(vehicle)
    data["front"]["spacer_width"] = 0.02
    (tmp_path / "veh").mkdir()
    (tmp_path / "veh" / "mine.toml").write_text(tomli_w.dumps(data))
    text = SMALL.replace("[cases]", '[vehicle]\npath = "veh/mine.toml"\n[cases]')
    st = load_study(write_study(tmp_path, text))
    assert st.vehicle.front.spacer_width == 0.02
    assert st.cases[0].inputs["vehicle"].endswith("veh/mine.toml")
    # stored absolute: workers and resumes started in another folder find the same file
    assert Path(st.cases[0].inputs["vehicle"]).is_absolute()
    monkeypatch.chdir(tmp_path / "veh")
    again = load_study(Path("..") / "s.toml")
    assert [c.case_id for c in again.cases] == [c.case_id for c in st.cases]
    bad = SMALL.replace("[cases]", '[vehicle]\npath = "veh/missing.toml"\n[cases]')
    _err(tmp_path, bad, "vehicle", "an existing TOML file")


def _start_and_wait(st, out, executor, n_commits=1):
    cmd = [sys.executable, "-m", "sbtv.cli", "run", st.path, "--out", str(out),
           "--executor", executor, "--workers", "2", "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    deadline, n, lines = time.time() + 120, 0, []
    while time.time() < deadline and n < n_commits:
        line = proc.stdout.readline().decode()
        lines.append(line)
        if ": ok" in line or ": failed" in line or ": warning" in line:
            n += 1
    return proc, lines


def _alive_with(pid_parent_cmdline_marker):
    """Processes whose command line contains the marker (the run's output path)."""
    found = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/cmdline", "rb") as f:
                    if pid_parent_cmdline_marker.encode() in f.read():
                        found.append(int(d))
            except OSError:
                pass
    return found


@pytest.mark.slow
def test_killed_run_leaves_no_workers_and_no_lock(serial_result, tmp_path):
    st, ref, _ = serial_result
    out = tmp_path / "killed_procs.h5"
    proc, _ = _start_and_wait(st, out, "processes")
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    deadline = time.time() + 10
    while _alive_with(str(out)) and time.time() < deadline:
        time.sleep(0.1)
    assert not _alive_with(str(out))                   # the workers died with the run
    summary = run_study(st, out, executor="serial", quiet=True, resume=True)  # no stale lock
    assert summary.skipped >= 1
    _same(_case_arrays(out), _case_arrays(ref))


@pytest.mark.slow
def test_ctrl_c_stops_at_once_and_commits_no_interrupted_solve(serial_result, tmp_path):
    st, ref, _ = serial_result
    out = tmp_path / "interrupted.h5"
    proc, _ = _start_and_wait(st, out, "serial")
    t0 = time.time()
    proc.send_signal(signal.SIGINT)
    rest = proc.communicate(timeout=30)[0].decode()
    assert proc.returncode == 130 and time.time() - t0 < 5
    assert rest.strip().splitlines()[-1].startswith("sbtv: interrupted")
    held = open_results(out)
    assert 1 <= len(held.cases) < len(st.cases)
    assert {c.attrs["status"] for c in held.cases.values()} <= {"ok", "warning"}
    run_study(st, out, executor="serial", quiet=True, resume=True)
    _same(_case_arrays(out), _case_arrays(ref))        # nothing altered was committed


@pytest.mark.slow
def test_a_symlinked_out_shares_the_lock_and_stays_a_link(serial_result, tmp_path):
    st, ref, _ = serial_result
    real = tmp_path / "real.h5"
    link = tmp_path / "link.h5"
    link.symlink_to(real)
    with ResultsWriter(real, st):
        with pytest.raises(SbtvError, match="another sbtv run"):
            ResultsWriter(link, st, overwrite=True)
    run_study(st, link, executor="serial", quiet=True, overwrite=True)
    assert link.is_symlink() and real.is_file() and not real.is_symlink()
    _same(_case_arrays(link), _case_arrays(ref))


def test_a_parts_folder_without_its_header_is_repaired_on_resume(serial_result, tmp_path,
                                                                caplog):
    """A run stopped while writing the header (a full disk, a kill) left parts nobody
    could merge: every later --resume failed with a FileNotFoundError traceback."""
    import logging
    import shutil

    from sbtv.store.hdf5 import parts_dir

    st, ref, _ = serial_result
    out = tmp_path / "r.h5"
    shutil.copy(ref, out)
    (parts_dir(out) / "cases").mkdir(parents=True)
    with caplog.at_level(logging.WARNING, logger="sbtv.store.hdf5"):
        summary = run_study(st, out, executor="serial", quiet=True, resume=True)
    assert any("had no header" in r.getMessage() for r in caplog.records)
    assert summary.skipped == len(st.cases) and summary.computed == 0
    assert not parts_dir(out).exists()
    _same(_case_arrays(out), _case_arrays(ref))


def test_resume_refuses_a_vehicle_whose_values_changed(tmp_path, capsys):
    """Case identity holds the vehicle's values, not only its path: an edited vehicle file
    (or bundled data changed by an update) is refused on --resume, naming the change,
    instead of one file holding cases of two vehicles."""
    from sbtv.cli import main

    assert main(["vehicle", "init", "my_suv", "--out", str(tmp_path / "my_suv.toml")]) == 0
    study = write_study(tmp_path, tiny_study("content", "50.0, 60.0",
                                             '[vehicle]\npath = "my_suv.toml"\n'))
    out = tmp_path / "c.h5"
    run_study(load_study(study), out, executor="serial", quiet=True)
    veh = tmp_path / "my_suv.toml"
    veh.write_text(veh.read_text().replace("total_mass = { value = 2843.0",
                                           "total_mass = { value = 1500.0"))
    with pytest.raises(ConfigError, match="the vehicle's values changed"):
        run_study(load_study(study), out, executor="serial", quiet=True, resume=True)
    held = open_results(out)
    assert {c.attrs["vehicle_digest"] for c in held.cases.values()} == {
        next(iter(held.cases.values())).attrs["vehicle_digest"]}


@pytest.mark.slow
def test_a_kill_while_the_parts_are_removed_never_shows_a_subset(serial_result, tmp_path,
                                                                 monkeypatch):
    """The merged file is in place and the parts are being removed when the run dies: the
    reader must still present every case (the header used to tell it to ignore the
    complete file), and the next run removes a stale temporary merge file."""
    import shutil

    from sbtv.store import hdf5
    from sbtv.store.hdf5 import parts_dir

    st, ref, _ = serial_result
    out = tmp_path / "k.h5"
    real_rmtree = shutil.rmtree

    def dies_halfway(path, *a, **k):
        cases = sorted((path / "cases").glob("*.h5"))
        for p in cases[: len(cases) // 2 + 1]:
            p.unlink()
        raise KeyboardInterrupt("killed while removing the parts")

    monkeypatch.setattr(hdf5.shutil, "rmtree", dies_halfway)
    with pytest.raises(KeyboardInterrupt):
        run_study(st, out, executor="serial", quiet=True)
    monkeypatch.setattr(hdf5.shutil, "rmtree", real_rmtree)
    assert parts_dir(out).exists() and out.exists()
    assert set(open_results(out).cases) == set(open_results(ref).cases)
    stale = tmp_path / f".{out.name}.12345.tmp"
    stale.write_text("half a merge")
    run_study(st, out, executor="serial", quiet=True, resume=True)
    assert not stale.exists() and not parts_dir(out).exists()
    _same(_case_arrays(out), _case_arrays(ref))


def test_labels_are_unique_within_a_study(tmp_path):
    """Grid values equal to 6 digits used to share a label (spacer_width=0.01 twice), so no
    --case pattern could select one of them."""
    study = load_study(write_study(tmp_path, """
[study]
name = "labels"
[cases]
modes = ["sbw"]
speeds_kph = [50.0]
[grid]
parameters = { "front.spacer_width" = [0.01, 0.0100000000001, 0.02] }
"""))
    labels = [c.label for c in study.cases]
    assert len(set(labels)) == len(labels) == 3, labels
    assert "sbw_50kph_mu1_front.spacer_width=0.02" in labels  # the unambiguous one as before


@pytest.mark.slow
def test_a_pool_broken_before_a_submit_is_rebuilt(serial_result, tmp_path, monkeypatch):
    """A worker that dies between two submits makes the next submit raise
    BrokenProcessPool: that case was never sent, and the run goes on in a new pool (it
    crashed with the traceback in 2 of 5 trials of killing a worker)."""
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool

    from sbtv.study import runner

    made = []

    class BreaksOnce(ProcessPoolExecutor):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            made.append(self)
            self.calls = 0

        def submit(self, *a, **k):
            self.calls += 1
            if self is made[0] and self.calls == 2:
                raise BrokenProcessPool("a worker died since the last wait")
            return super().submit(*a, **k)

    monkeypatch.setattr(runner, "ProcessPoolExecutor", BreaksOnce)
    st, ref, _ = serial_result
    out = tmp_path / "rebuilt.h5"
    summary = run_study(st, out, executor="processes", workers=2, quiet=True)
    assert summary.failed == 0 and summary.computed == len(st.cases) and len(made) >= 2
    _same(_case_arrays(out), _case_arrays(ref))


def test_a_description_only_change_resumes(serial_result, tmp_path):
    import shutil

    st, ref, _ = serial_result
    out = tmp_path / "d.h5"
    shutil.copy(ref, out)
    edited = Path(st.path).read_text().replace('description = "test"',
                                               'description = "test, reworded"')
    p = write_study(tmp_path, edited, "edited.toml")
    again = run_study(load_study(p), out, executor="serial", quiet=True, resume=True)
    assert again.computed == 0 and again.skipped == len(st.cases)


def _wait_for_handlers(pid, timeout=30.0):
    """Until the process catches SIGTERM (the CLI's handler; Python catches SIGINT from its
    start, SIGTERM only once sbtv installs its handler), read from /proc's SigCgt mask."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        with open(f"/proc/{pid}/status") as f:
            mask = next(int(ln.split()[1], 16) for ln in f if ln.startswith("SigCgt:"))
        if mask >> (signal.SIGTERM - 1) & 1:
            return
        time.sleep(0.002)
    raise AssertionError("the run never installed its signal handlers")


@pytest.mark.slow
def test_signals_at_many_moments_end_clean_and_resume_equals(serial_result, tmp_path):
    """SIGINT and SIGTERM at moments spread over a run: as soon as the command line's
    handlers are installed (sbtv's modules, numpy and CasADi still loading: before, the
    command modules loaded first and a Ctrl-C there was an import's KeyboardInterrupt
    traceback), while the first envelope's solver runs, right after a commit, during the
    sensitivity tables and the merge (the last seconds). Every trial ends with rc 130 and
    the one-line message (or rc 0 when the signal came after the run was done), no
    traceback and no 'Exception ignored'; whatever was committed resumes to the
    uninterrupted result. (A signal during the interpreter's own start, before any sbtv
    code runs, is Python's.)"""
    st, ref, _ = serial_result
    cmd = [sys.executable, "-m", "sbtv.cli", "run", st.path, "--executor", "serial",
           "--quiet"]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    t0 = time.time()
    whole = subprocess.run([*cmd, "--out", str(tmp_path / "whole.h5")], env=env,
                           capture_output=True, timeout=300)
    span = time.time() - t0
    assert whole.returncode == 0
    # (signal, after how many commits, then how far into the remaining run's span)
    moments = [(signal.SIGINT, 0, 0.0), (signal.SIGTERM, 0, 0.35), (signal.SIGINT, 1, 0.0),
               (signal.SIGTERM, len(st.cases), 0.0), (signal.SIGINT, len(st.cases), 0.3)]
    for k, (sig, commits, frac) in enumerate(moments):
        out = tmp_path / f"m{k}.h5"
        proc = subprocess.Popen([*cmd, "--out", str(out)], stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, env=env)
        _wait_for_handlers(proc.pid)
        seen, lines = 0, []
        while seen < commits:
            line = proc.stdout.readline().decode()
            lines.append(line)
            if not line:
                break
            seen += any(f": {s} (" in line for s in ("ok", "warning", "failed", "partial"))
        time.sleep(frac * span)
        proc.send_signal(sig)
        text = "".join(lines) + proc.communicate(timeout=60)[0].decode()
        what = f"trial {k} ({sig.name} after {commits} commits + {frac:g} of {span:.1f} s)"
        assert "Traceback" not in text and "Exception ignored" not in text, (what, text)
        if proc.returncode == 0:  # the signal came after the run had finished
            assert out.exists() and not parts_dir(out).exists(), what
        else:
            assert proc.returncode == 130, (what, proc.returncode, text[-1500:])
            assert text.strip().splitlines()[-1].startswith("sbtv: interrupted"), (what, text)
        if out.exists() or parts_dir(out).exists():
            run_study(st, out, executor="serial", quiet=True, resume=True)
        else:
            run_study(st, out, executor="serial", quiet=True)
        _same(_case_arrays(out), _case_arrays(ref))


def test_dask_chunk_sizes():
    from sbtv.study.runner import MAX_CHUNK, chunk_size

    assert chunk_size(5, 2) == 1 and chunk_size(0, 4) == 1
    assert chunk_size(10_000, 2) == MAX_CHUNK and chunk_size(100, 2) == 12


@pytest.mark.slow
def test_dask_chunks_equal_serial_and_a_killing_case_fails_alone(serial_result, tmp_path,
                                                                  monkeypatch):
    """Cases travel to Dask in chunks (several per task); the results equal a serial run's,
    and a case that kills its worker fails its chunk's task, whose cases are then sent one
    by one, a failed one once more alone: only that case is recorded failed (without the
    run alone, an innocent case queued beside the culprit used up its retries and was
    recorded failed too, seen under a parallel test run)."""
    pytest.importorskip("distributed")
    import dask
    import distributed  # noqa: F401  (its configuration defaults)

    from sbtv.study import runner
    from sbtv.study.compute import FAULT_ENV

    st, ref, _ = serial_result
    monkeypatch.setattr(runner, "CHUNKS_PER_WORKER", 1)  # 5 cases, 2 workers: chunks of 2
    assert runner.chunk_size(len(st.cases), 2) == 2
    out = tmp_path / "chunks.h5"
    run_study(st, out, executor="dask", workers=2, quiet=True)
    _same(_case_arrays(out), _case_arrays(ref))
    bad = st.cases[1].case_id
    monkeypatch.setenv(FAULT_ENV, bad)  # the forked workers inherit it
    killed = tmp_path / "killed.h5"
    # no retries: each kill fails every task queued on the worker, innocent ones included,
    # and the runner alone tells them apart (each failed case runs once more alone); fewer
    # kills, fewer worker restarts (a run of the default 3 retries hung once in a
    # fresh-clone CI run with every worker gone, which the runner now ends after
    # NO_WORKERS_TIMEOUT instead of waiting for ever)
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        summary = run_study(st, killed, executor="dask", workers=2, quiet=True)
    res = open_results(killed)
    assert summary.failed == 1 and res.cases[bad].attrs["status"] == "failed"
    assert "Dask worker failure" in res.cases[bad].attrs["error"]
    good = {cid: c for cid, c in res.cases.items() if cid != bad}
    assert len(good) == len(st.cases) - 1
    assert {c.attrs["status"] for c in good.values()} <= {"ok", "warning"}


def test_a_dask_cluster_without_workers_ends_the_run_instead_of_waiting(monkeypatch):
    """Every worker of the cluster gone and none restarted: the run ends with a clean error
    after NO_WORKERS_TIMEOUT instead of waiting for ever (a test run hung so once)."""
    from sbtv.study import runner
    from sbtv.study.schema import Case

    class Client:
        def submit(self, fn, arg, key, pure):
            return object()

        def scheduler_info(self):
            return {"workers": {}}

    def never(futs, timeout, return_when):
        raise TimeoutError

    monkeypatch.setattr(runner, "NO_WORKERS_TIMEOUT", 0.05)
    cases = [Case(f"c{k}", f"c{k}", "grid", {}) for k in range(3)]
    gen = runner._dask_chunks(Client(), never, cases, 2)
    t0 = time.monotonic()
    with pytest.raises(SbtvError, match="no worker for 0.05 s"):
        while time.monotonic() - t0 < 5:
            next(gen)


def test_a_study_without_derived_tables_does_not_read_its_cases_back(tmp_path, monkeypatch):
    """The run reads the committed cases back only for its sensitivity and uncertainty
    tables (10^4 parts take ~50 s to read): a plain grid study completes without reading
    them, and its results hold every case and the grid index."""
    from sbtv.store.case import CaseResult
    from sbtv.study import runner
    from sbtv.study.schema import case_id

    study = load_study(write_study(tmp_path, tiny_study("plain", "50.0, 60.0")))
    assert not study.sensitivity_cases and not study.uncertainty_cases
    monkeypatch.setattr(runner, "run_case", lambda inputs: CaseResult(
        case_id(inputs), "ok", scalars={"performance_index": 1.0}))

    def no_read(*args, **kwargs):
        raise AssertionError("the run read its cases back")

    monkeypatch.setattr(runner, "open_results", no_read)
    out = tmp_path / "p.h5"
    runner.run_study(study, out, executor="serial", quiet=True)
    res = open_results(out, tables=False)
    assert set(res.cases) == {c.case_id for c in study.cases}
