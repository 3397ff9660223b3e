"""A full disk ends a run with the clean message and a non-zero exit, nothing else
(issue #30, 11). On a 512 kB tmpfs (where the machine lets the test mount one): the run that
fills it mid-way, and a run that cannot even write its lock's pid.

Before: the clean message, then ~60 h5py ``__dealloc__`` tracebacks and a segmentation
fault (rc 139); ENOSPC on the lock's pid an OSError traceback.
"""

import subprocess
import sys

import pytest
from helpers import write_study

STUDY = """[study]
name = "fill"
[cases]
modes = ["sbw", "sbtv"]
speeds_kph = [40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0, 110.0]
steering = false
[envelope]
n_initial = 3
max_points = 8
"""


@pytest.fixture
def tiny(tmp_path):
    mnt = tmp_path / "tiny"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=512k", "tmpfs", str(mnt)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here ({r.stderr.strip()})")
    yield mnt
    subprocess.run(["umount", str(mnt)], capture_output=True)


def _run(study, out):
    return subprocess.run([sys.executable, "-m", "sbtv.cli", "run", str(study), "--out",
                           str(out), "--executor", "serial", "--quiet"],
                          capture_output=True, text=True, timeout=300)


def _clean_full(proc):
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    assert "Traceback" not in proc.stderr and "Exception ignored" not in proc.stderr
    assert "cannot write results" in proc.stderr
    assert "No space left on device" in proc.stderr


@pytest.mark.slow
def test_a_disk_filling_mid_run_ends_cleanly(tmp_path, tiny):
    proc = _run(write_study(tmp_path, STUDY), tiny / "fill.h5")
    _clean_full(proc)
    assert "the cases committed before are kept" in proc.stderr


def test_no_room_for_the_locks_pid_is_a_clean_error(tmp_path, tiny):
    filler = tiny / "filler"
    with open(filler, "wb", buffering=0) as f:  # fill the file system to its last byte
        try:
            while True:
                f.write(b"\0" * 4096)
        except OSError:
            pass
    proc = _run(write_study(tmp_path, STUDY), tiny / "fill.h5")
    _clean_full(proc)
    assert "lock" in proc.stderr


MERGE_FILLS = """
import os, sys
from sbtv import cli
from sbtv.store import hdf5
real = hdf5.merge_parts
def filling(path):  # the disk fills after the merge's space check would have passed
    st = os.statvfs(os.path.dirname(path))
    with open(os.path.join(os.path.dirname(path), "filler"), "wb") as f:
        f.write(b"\\0" * max(0, st.f_bavail * st.f_frsize - int(sys.argv[1])))
    hdf5.MERGE_SPACE_FACTOR = 0.0
    return real(path)
hdf5.merge_parts = filling
sys.exit(cli.main(["run", sys.argv[2], "--out", sys.argv[3], "--executor", "serial",
                   "--quiet"]))
"""


@pytest.mark.parametrize("left", [8_000, 70_000])
@pytest.mark.slow
def test_a_disk_filling_during_the_merge_ends_cleanly_and_resume_merges(tmp_path, tiny, left):
    """The space check passed, then the disk filled while HDF5 wrote the merged file: the
    clean message naming the full disk, rc 2, the parts kept; with room again, --resume
    merges every case. Before, the message was HDF5's multi-line error record (file
    descriptors, buffer addresses), and in one probe (two cases, 70 kB left) an internal
    'Slist already enabled?' that did not say the disk was full."""
    study = write_study(tmp_path, STUDY.replace(
        "40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0, 110.0", "40.0, 50.0"))
    out = tiny / "m.h5"
    proc = subprocess.run([sys.executable, "-c", MERGE_FILLS, str(left), str(study), str(out)],
                          capture_output=True, text=True, timeout=300)
    _clean_full(proc)
    assert "cannot write results (No space left on device, " in proc.stderr
    assert "filename =" not in proc.stderr and "errno =" not in proc.stderr
    assert not out.exists() and len(list((tiny / "m.h5.parts" / "cases").iterdir())) == 4
    assert not [p for p in tiny.iterdir() if p.name.endswith(".tmp")]
    (tiny / "filler").unlink()
    again = subprocess.run([sys.executable, "-m", "sbtv.cli", "run", str(study), "--out",
                            str(out), "--resume", "--executor", "serial", "--quiet"],
                           capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr[-2000:]
    from sbtv.store import open_results

    assert len(open_results(out).cases) == 4 and not (tiny / "m.h5.parts").exists()
