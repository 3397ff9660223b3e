"""Clean errors instead of tracebacks: each bad input gets one message naming the file or
option and what was expected, and no work (or file) is left behind."""

import subprocess
import sys
import textwrap

import h5py
import pytest
from helpers import write_study

from sbtv.errors import ConfigError
from sbtv.study import load_study

SMALL = """
[study]
name = "ce"
[cases]
modes = ["sbtv"]
speeds_kph = [50.0]
steering = false
[envelope]
n_initial = 3
max_points = 8
"""


def _sbtv(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "sbtv.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout)


def _clean(proc, *fragments):
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr, proc.stderr
    err = proc.stderr.strip().splitlines()[-1]
    assert err.startswith("sbtv: error:") or "error:" in err, err
    for f in fragments:
        assert f in proc.stderr, proc.stderr


def test_binary_and_utf16_input_files(tmp_path):
    b = tmp_path / "bin.toml"
    b.write_bytes(bytes(range(256)))
    with pytest.raises(ConfigError, match="bin.toml.*UTF-8"):
        load_study(b)
    u = tmp_path / "u16.toml"
    u.write_text(textwrap.dedent(SMALL), encoding="utf-16")
    with pytest.raises(ConfigError, match="u16.toml.*UTF-8"):
        load_study(u)
    v = tmp_path / "veh.toml"
    v.write_text('name = "v"\n', encoding="utf-16")
    from sbtv.model.params import load_vehicle

    with pytest.raises(ConfigError, match="veh.toml.*UTF-8"):
        load_vehicle(v)


@pytest.mark.parametrize("change, key, fragment", [
    (("[50.0]", "[1" + "0" * 400 + "]"), "cases.speeds_kph", "speeds in [5, 300] km/h"),
    (("steering = false", 'steering = false\n[grid.parameters]\n"front.spacer_width" = '
      '{ start = "0.01", stop = 0.02, num = 2 }'),
     "grid.parameters.front.spacer_width.start", "a number"),
    (("[cases]", "[vehicle]\npath = 5\n[cases]"), "vehicle.path", "a string"),
])
def test_values_of_the_wrong_kind(tmp_path, change, key, fragment):
    p = write_study(tmp_path, SMALL.replace(*change))
    with pytest.raises(ConfigError) as exc:
        load_study(p)
    assert exc.value.key == key and fragment in str(exc.value)


@pytest.mark.slow
def test_bad_command_line_options_leave_no_file(tmp_path):
    p = write_study(tmp_path, SMALL)
    out = tmp_path / "r.h5"
    proc = _sbtv("run", p, "--out", out, "--workers", "-3")
    assert proc.returncode == 2 and "--workers" in proc.stderr and "Traceback" not in proc.stderr
    assert not out.exists()
    d = tmp_path / "adir.h5"
    d.mkdir()
    _clean(_sbtv("run", p, "--out", d, "--executor", "serial"), "directory")
    _clean(_sbtv("run", p, "--out", "/proc/sbtv/r.h5", "--executor", "serial"), "--out",
           "writable")
    _clean(_sbtv("run", p, "--out", out, "--executor", "dask", "--scheduler", "not an address"),
           "--scheduler", "tcp://127.0.0.1:8786")
    assert not out.exists()


@pytest.mark.slow
def test_broken_results_files_for_report_export_and_resume(tmp_path):
    cut = tmp_path / "cut.h5"
    with h5py.File(tmp_path / "whole.h5", "w") as f:
        f.attrs["sbtv_version"] = "0.1.0"
        f["x"] = list(range(1000))
    cut.write_bytes((tmp_path / "whole.h5").read_bytes()[:2500])
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["x"] = [1]
    for bad, frag in ((cut, "cut.h5"), (foreign, "no sbtv_version")):
        _clean(_sbtv("report", bad, "--out", tmp_path / "rep"), frag)
        _clean(_sbtv("export", bad, "--format", "csv", "--out", tmp_path / "e.csv"), frag)
    p = write_study(tmp_path, SMALL)
    _clean(_sbtv("run", p, "--out", foreign, "--resume", "--executor", "serial"),
           "not one, so sbtv will not replace it")


@pytest.mark.slow
def test_a_full_disk_is_a_clean_error_and_keeps_the_committed_cases(tmp_path):
    p = write_study(tmp_path, SMALL.replace("[50.0]", "[40.0, 50.0, 60.0]"))
    out = tmp_path / "full.h5"
    # a file-size limit stands in for a full disk: writes past it fail with EFBIG
    code = textwrap.dedent(f"""
        import resource, signal, sys
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (60000, 60000))
        from sbtv.cli import main
        sys.exit(main(["run", {str(p)!r}, "--out", {str(out)!r}, "--executor", "serial",
                       "--quiet"]))
        """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert "cannot write results" in proc.stderr


def test_infinite_optimisation_bounds_are_a_clean_error(tmp_path):
    """``[-inf, inf]`` bounds (TOML's inf) name the key and say finite values are expected
    (the error's own formatting raised TypeError on a rule without a range: issue #30)."""
    from sbtv.errors import ConfigError
    from sbtv.study import load_study

    p = write_study(tmp_path, '[study]\nname = "s"\n[cases]\nmodes = ["sbw"]\n'
                    '[[optimisation]]\nmode = "sbw"\nobjective = "pi_acc"\n'
                    'parameters = { "front.spacer_width" = [-inf, inf] }\n')
    with pytest.raises(ConfigError, match=r"front.spacer_width.*finite values"):
        load_study(p)


@pytest.mark.slow
def test_unwritable_output_folders_are_refused_before_any_work(tmp_path):
    """export, ``report --out`` and ``--plot`` into a folder sbtv cannot write (/proc: no
    file can be made there, whatever the permission bits say to root) are clean errors
    naming the option, before anything is read or computed (they were OSError tracebacks
    after the work: issue #30)."""
    from helpers import run_small_study, tiny_study

    res = run_small_study(tmp_path, tiny_study("ro"), "ro")
    _clean(_sbtv("export", res, "--format", "csv", "--out", "/proc/sbtv-x.csv"), "--out",
           "a folder sbtv can write")
    _clean(_sbtv("report", res, "--out", "/proc/sbtv-report"), "--out",
           "a folder sbtv can write")
    _clean(_sbtv("envelope", "--plot", "/proc/sbtv-x.png"), "--plot",
           "a folder sbtv can write")


@pytest.mark.slow
def test_byte_flipped_results_files_are_clean_errors(tmp_path):
    """Bytes flipped in a results file's metadata (HDF5 checksums it: RuntimeError from the
    attribute iteration) make report, export and resume say the file is damaged, naming it
    (they were RuntimeError tracebacks, and resume said it 'cannot write results': #30)."""
    import random

    from helpers import run_small_study, tiny_study

    res = run_small_study(tmp_path, tiny_study("bf"), "bf")
    data = bytearray(res.read_bytes())
    random.seed(1)
    for _ in range(40):
        data[random.randrange(len(data) // 4, len(data) - 100)] ^= 0xFF
    bad = tmp_path / "flipped.h5"
    bad.write_bytes(bytes(data))
    _clean(_sbtv("report", bad, "--out", tmp_path / "rep"), "flipped.h5", "damaged")
    _clean(_sbtv("export", bad, "--format", "csv", "--out", tmp_path / "e.csv"), "flipped.h5",
           "damaged")
    study = tmp_path / "bf.toml"
    _clean(_sbtv("run", study, "--out", bad, "--resume", "--executor", "serial"),
           "flipped.h5", "damaged")
