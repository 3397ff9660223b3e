"""The results store: a commit costs one case, committed cases survive any interruption, an
old file is replaced only by a complete new one, only sbtv results files are replaced, and
--resume is exact (a changed study is refused, failed cases are retried)."""

import os

import h5py
import pytest
from helpers import write_study

from sbtv.errors import ConfigError
from sbtv.store.case import CaseResult
from sbtv.store.hdf5 import ResultsWriter, open_results, parts_dir
from sbtv.study import load_study

STUDY = """
[study]
name = "st"
[cases]
modes = ["sbtv"]
speeds_kph = [40.0, 50.0, 60.0]
steering = false
"""


def _ok(case, label):
    return CaseResult(case.case_id, "ok", scalars={"performance_index": float(len(label))},
                      envelope={"ax": [0.0, 1.0], "ay": [5.0, 4.0]})


def _boom(case):
    return CaseResult.failure(case.case_id, "boom")


@pytest.fixture()
def study(tmp_path):
    return load_study(write_study(tmp_path, STUDY))


def test_a_commit_writes_one_part_and_leaves_the_others_alone(study, tmp_path):
    out = tmp_path / "r.h5"
    with ResultsWriter(out, study) as w:
        w.write_case(study.cases[0], _ok(study.cases[0], "a"))
        first = parts_dir(out) / "cases" / f"{study.cases[0].case_id}.h5"
        stamp = (first.stat().st_ino, first.stat().st_mtime_ns)
        w.write_case(study.cases[1], _ok(study.cases[1], "bb"))
        assert (first.stat().st_ino, first.stat().st_mtime_ns) == stamp  # not rewritten
        assert not out.exists()                    # the results file only at the end
        assert len(open_results(out).cases) == 2   # but every committed case is readable
        w.finalize()
    assert not parts_dir(out).exists()
    res = open_results(out)
    assert len(res.cases) == 2 and "interrupted" not in res.attrs
    with h5py.File(out, "r") as f:                  # one self-contained file
        assert set(f["cases"]) == {c.case_id for c in study.cases[:2]}
        # written once: no free-space tracking, whose in-memory list grew with every case
        # the merge copied (docs: the store at scale)
        strategy = f.id.get_create_plist().get_file_space_strategy()[0]
        assert strategy == h5py.h5f.FSPACE_STRATEGY_NONE


def test_overwrite_keeps_the_old_file_until_the_new_one_is_complete(study, tmp_path):
    out = tmp_path / "r.h5"
    with ResultsWriter(out, study) as w:
        for c in study.cases:
            w.write_case(c, _ok(c, c.label))
        w.finalize()
    before = out.read_bytes()
    with ResultsWriter(out, study, overwrite=True) as w:
        w.write_case(study.cases[0], _boom(study.cases[0]))
        # interrupted here: the old file is untouched and still whole
        assert out.read_bytes() == before
    res = open_results(out)                         # reads as the new, partial run
    assert len(res.cases) == 1 and res.attrs["interrupted"]
    with ResultsWriter(out, study, resume=True) as w:   # the resume completes the new run
        assert w.done == set()                      # the failed case is computed again
        for c in study.cases:
            w.write_case(c, _ok(c, c.label))
        w.finalize()
    assert {c.attrs["status"] for c in open_results(out).cases.values()} == {"ok"}


def test_only_sbtv_results_files_are_replaced(study, tmp_path):
    notes = tmp_path / "notes.h5"
    notes.write_text("my notes")
    with pytest.raises(ConfigError, match="not one, so sbtv will not replace it"):
        ResultsWriter(notes, study, overwrite=True)
    assert notes.read_text() == "my notes"
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["x"] = [1, 2, 3]
    with pytest.raises(ConfigError, match="not one"):
        ResultsWriter(foreign, study, overwrite=True)
    d = tmp_path / "adir.h5"
    d.mkdir()
    with pytest.raises(ConfigError, match="directory or a special file"):
        ResultsWriter(d, study, overwrite=True)
    with pytest.raises(ConfigError, match="--out"):
        ResultsWriter("/proc/sbtv/nope.h5", study)


def test_resume_refuses_a_changed_study_and_retries_failed_cases(study, tmp_path):
    out = tmp_path / "r.h5"
    with ResultsWriter(out, study) as w:
        w.write_case(study.cases[0], _ok(study.cases[0], "a"))
        w.write_case(study.cases[1], _boom(study.cases[1]))
    changed = load_study(write_study(tmp_path, STUDY.replace("60.0", "70.0"), "c.toml"))
    with pytest.raises(ConfigError, match=r"--resume.*1 cases new or changed, 1 gone"):
        ResultsWriter(out, changed, resume=True)
    with ResultsWriter(out, study, resume=True) as w:
        assert w.done == {study.cases[0].case_id}   # the failed case is not "done"
    assert os.path.isdir(parts_dir(out))


def test_a_truncated_or_foreign_file_is_a_clean_error(tmp_path, study):
    out = tmp_path / "r.h5"
    with ResultsWriter(out, study) as w:
        w.write_case(study.cases[0], _ok(study.cases[0], "a"))
        w.finalize()
    cut = tmp_path / "cut.h5"
    cut.write_bytes(out.read_bytes()[:3000])
    with pytest.raises(ConfigError, match="cut.h5.*(cannot be read|not HDF5)"):
        open_results(cut)
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["x"] = [1]
    with pytest.raises(ConfigError, match="no sbtv_version"):
        open_results(foreign)


def test_resuming_a_complete_file_replaces_its_failed_case_and_keeps_the_rest(study, tmp_path):
    out = tmp_path / "r.h5"
    with ResultsWriter(out, study) as w:
        w.write_case(study.cases[0], _ok(study.cases[0], "a"))
        w.write_case(study.cases[1], _boom(study.cases[1]))
        w.write_case(study.cases[2], _ok(study.cases[2], "ccc"))
        w.finalize()                                 # a complete file with a failed case
    with ResultsWriter(out, study, resume=True) as w:
        assert w.done == {study.cases[0].case_id, study.cases[2].case_id}
        w.write_case(study.cases[1], _ok(study.cases[1], "bb"))    # the retry
        w.finalize()
    assert not parts_dir(out).exists()
    res = open_results(out)
    assert {cid: c.attrs["status"] for cid, c in res.cases.items()} == {
        c.case_id: "ok" for c in study.cases}
    assert res.cases[study.cases[0].case_id].attrs["performance_index"] == 1.0
    assert res.cases[study.cases[1].case_id].attrs["performance_index"] == 2.0
    with h5py.File(out, "r") as f:
        assert f.attrs["study_name"] == "st" and "parts_base" not in f.attrs


def test_a_flipped_byte_is_an_error_naming_the_dataset(tmp_path):
    """Datasets carry Fletcher-32 checksums and object headers are checksummed: a byte
    flipped in a stored a_y is refused by the reader, the report and the export with the
    dataset's name, never shown as a wrong number."""
    import shutil

    import h5py
    from helpers import run_small_study, tiny_study

    from sbtv.errors import ConfigError
    from sbtv.report import build_report, export

    good = run_small_study(tmp_path, tiny_study("flip"), "flip")
    bad = tmp_path / "bad.h5"
    shutil.copy(good, bad)
    with h5py.File(bad, "r") as f:
        cid = next(iter(f["cases"]))
        ds = f["cases"][cid]["envelope"]["ay"]
        assert ds.fletcher32
        offset = ds.id.get_chunk_info(0).byte_offset
        name = ds.name
    raw = bytearray(bad.read_bytes())
    raw[offset + 3] ^= 0x40
    bad.write_bytes(bytes(raw))
    with pytest.raises(ConfigError, match=f"{name}.*intact dataset"):
        open_results(bad)
    with pytest.raises(ConfigError, match=f"{name}.*intact dataset"):
        export(bad, "csv", tmp_path / "e.csv")
    with pytest.raises(ConfigError, match=f"{name}.*intact dataset"):
        build_report(bad, tmp_path / "r")
    assert open_results(good).cases  # the intact file reads


def test_a_result_is_committed_only_under_the_case_it_was_computed_for(study, tmp_path):
    """The typed CaseResult carries its case's identity: the writer refuses another case's
    result (it would read back as that case's) and anything but a CaseResult."""
    with ResultsWriter(tmp_path / "r.h5", study) as w:
        with pytest.raises(ValueError, match="cannot be committed as case"):
            w.write_case(study.cases[1], _ok(study.cases[0], "a"))
        with pytest.raises(TypeError, match="CaseResult"):
            w.write_case(study.cases[0], {"status": "ok"})
        assert not (parts_dir(tmp_path / "r.h5") / "cases").exists() or not any(
            (parts_dir(tmp_path / "r.h5") / "cases").iterdir())


def test_a_case_result_states_what_it_is():
    import math

    from sbtv.store.case import RATING_KEYS

    with pytest.raises(ValueError, match="status 'done'"):
        CaseResult("c0ffee", "done")
    with pytest.raises(ValueError, match="its reason"):
        CaseResult("c0ffee", "failed")
    with pytest.raises(ValueError, match="case's id"):
        CaseResult("", "ok")
    # a failed case given some ratings still has every rating, the others NaN
    r = CaseResult("c0ffee", "failed", error="x", scalars={"ay_max": math.nan})
    assert set(r.scalars) == set(RATING_KEYS) and not r.converged
    assert [n for n, _ in CaseResult("c0ffee", "ok", steering={"a": [1]}).tables()] == [
        "steering"]


def test_run_case_returns_its_identity_even_when_it_fails(study):
    """A case that raises inside (here: a vehicle file that is gone) is a failed
    CaseResult with its traceback, its id the hash of its inputs."""
    from sbtv.study.compute import run_case
    from sbtv.study.schema import case_id

    inputs = dict(study.cases[0].inputs, vehicle="/nonexistent/vehicle.toml")
    res = run_case(inputs)
    assert res.case_id == case_id(inputs) and res.status == "failed"
    assert "Traceback" in res.error and all(v != v for v in res.scalars.values())


def test_reading_only_named_columns_of_the_point_tables(study, tmp_path):
    """``open_results(path, tables=("success",))`` reads just those columns of each case's
    point tables (what the run's summary counts failed points from), the same values as
    the whole read, with every attribute; a column a table lacks is left out. In the
    merged file and in the parts an interrupted run leaves."""
    out = tmp_path / "r.h5"
    env = {"ax": [0.0, 1.0, 2.0], "ay": [5.0, 4.0, 0.0], "success": [True, False, True]}
    steer = {"ay": [1.0, 2.0], "success": [True, True]}
    with ResultsWriter(out, study) as w:
        for case, label in zip(study.cases[:2], ("a", "bb"), strict=True):
            w.write_case(case, CaseResult(case.case_id, "ok",
                                          scalars={"performance_index": float(len(label))},
                                          envelope=env, steering=steer))
        for done in (False, True):
            if done:
                w.finalize()
            full = open_results(out)
            some = open_results(out, tables=("success", "not_a_column"))
            assert set(some.cases) == set(full.cases) and len(some.cases) == 2
            for cid, rec in some.cases.items():
                assert repr(rec.attrs) == repr(full.cases[cid].attrs)  # NaN == NaN here
                assert set(rec.envelope) == {"success"} and set(rec.steering) == {"success"}
                assert rec.envelope["success"].tolist() == [True, False, True]
                assert (rec.steering["success"].tolist()
                        == full.cases[cid].steering["success"].tolist())
    # one name without its tuple would read no column at all: refused, saying how to write it
    with pytest.raises(TypeError, match=r"not the string 'success' \(write \('success',\)\)"):
        open_results(out, tables="success")
