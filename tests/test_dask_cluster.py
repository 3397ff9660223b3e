"""A real distributed run: a Dask scheduler and two workers started as separate processes
(`dask scheduler`, `dask worker`), a study run against them with --scheduler, one worker
killed mid-run; the study completes and its results equal a serial run's."""

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import write_study

from sbtv.store import open_results
from sbtv.study import load_study
from sbtv.study.runner import run_study

DASK = (str(Path(sys.executable).with_name("dask"))
        if Path(sys.executable).with_name("dask").is_file() else shutil.which("dask"))
"""The dask command of the interpreter running the tests (the venv's, which is not on PATH
when the venv's python is called directly, as the README's command does), else PATH's."""
pytestmark = pytest.mark.skipif(DASK is None, reason="no dask command")

STUDY = """
[study]
name = "cluster"
[cases]
modes = ["sbw", "sbtv"]
speeds_kph = [40.0, 60.0, 80.0]
steering = false
[envelope]
n_initial = 3
max_points = 8
"""


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start(cmd, env):
    return subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)  # its own group: killed with its children


def _kill(proc):
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait()


@pytest.mark.slow
def test_a_real_cluster_survives_a_killed_worker(tmp_path):
    p = write_study(tmp_path, STUDY)
    study = load_study(p)
    ref = tmp_path / "serial.h5"
    run_study(study, ref, executor="serial", quiet=True)
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
           "MKL_NUM_THREADS": "1"}
    sched = _start([DASK, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                    "--no-dashboard"], env)
    workers = [_start([DASK, "worker", addr, "--nthreads", "1", "--nworkers", "1",
                       "--no-dashboard", "--name", f"w{k}"], env) for k in range(2)]
    try:
        from distributed import Client

        with Client(addr, timeout=30) as c:
            c.wait_for_workers(2, timeout=60)
        out = tmp_path / "cluster.h5"
        run = subprocess.Popen([sys.executable, "-m", "sbtv.cli", "run", str(p), "--out",
                                str(out), "--executor", "dask", "--scheduler", addr,
                                "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               env={**env, "PYTHONUNBUFFERED": "1"}, text=True)
        deadline = time.time() + 180
        while time.time() < deadline:          # the first committed case, then kill a worker
            line = run.stdout.readline()
            if ": ok" in line or ": failed" in line:
                break
        assert len(open_results(out).cases) < len(study.cases)  # killed mid-run
        _kill(workers[0])
        rest = run.communicate(timeout=300)[0]
        assert run.returncode == 0, rest
        a, b = open_results(out), open_results(ref)
        assert set(a.cases) == set(b.cases)
        for cid in a.cases:
            assert a.cases[cid].attrs["status"] == "ok"
            assert a.cases[cid].attrs["performance_index"] == b.cases[cid].attrs[
                "performance_index"]
            np.testing.assert_array_equal(a.cases[cid].envelope["ay"],
                                          b.cases[cid].envelope["ay"])
    finally:
        for w in workers:
            _kill(w)
        _kill(sched)
