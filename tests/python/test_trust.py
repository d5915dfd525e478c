"""Trust (issue 10) from Python and the command line: files are written atomically and never over
an input, the readings/covariance pair cannot silently mismatch, compare reads results by name,
and overflow is a named error, never NaN or Infinity in a file."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time

import flexjoint as fj
import numpy as np
import pytest
from flexjoint._files import atomic_write, write_json
from flexjoint.errors import FileFormatError, InputError, NumericalError


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "flexjoint.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=300, cwd=cwd, check=False)


# ---- atomic writes -----------------------------------------------------------------------------


def test_concurrent_writers_always_leave_valid_json(tmp_path):
    """20 threads and 20 processes write the same RESULT.json 20 times each while a reader
    polls it: the reader never sees an empty, partial or invalid file."""
    path = tmp_path / "result.json"
    write_json(path, {"writer": -1, "data": [0.0]})
    stop = threading.Event()
    seen, bad = [0], []

    def reader():
        while not stop.is_set():
            try:
                doc = json.loads(path.read_text())
                assert len(doc["data"]) == 2000 or doc["writer"] == -1
                seen[0] += 1
            except (ValueError, AssertionError, KeyError) as e:
                bad.append(repr(e)[:100])

    def writer(w):
        for i in range(20):
            write_json(path, {"writer": w, "i": i, "data": [float(w + i)] * 2000})

    r = threading.Thread(target=reader)
    r.start()
    threads = [threading.Thread(target=writer, args=(w,)) for w in range(20)]
    code = textwrap.dedent(f"""
        from flexjoint._files import write_json
        import sys
        w = int(sys.argv[1])
        for i in range(20):
            write_json({str(path)!r}, {{"writer": w, "i": i, "data": [float(w + i)] * 2000}})
    """)
    procs = [subprocess.Popen([sys.executable, "-c", code, str(100 + w)]) for w in range(20)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(p.wait(timeout=120) == 0 for p in procs)
    stop.set()
    r.join()
    assert not bad, bad[:5]
    assert seen[0] > 0
    doc = json.loads(path.read_text())
    assert doc["i"] == 19  # the last write of some writer
    assert not [f for f in os.listdir(tmp_path) if f.endswith(".tmp")]  # no temporary left behind


def test_a_killed_writer_leaves_the_old_file_intact(tmp_path):
    path = tmp_path / "meas.csv"
    atomic_write(path, "old content\n")
    code = textwrap.dedent(f"""
        import time
        from flexjoint._files import atomic_write

        def chunks():
            yield "new, half-written content\\n" * 1000
            time.sleep(60)  # killed here
            yield "end\\n"

        atomic_write({str(path)!r}, chunks())
    """)
    p = subprocess.Popen([sys.executable, "-c", code])
    deadline = time.time() + 60
    while not [f for f in os.listdir(tmp_path) if f.endswith(".tmp")]:
        assert time.time() < deadline and p.poll() is None, "the writer never started"
        time.sleep(0.02)
    time.sleep(0.2)  # the first chunk is in the temporary file
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert path.read_text() == "old content\n"


def test_a_pair_half_replaced_is_refused_not_mixed(tmp_path, monkeypatch):
    """simulate writes the covariance sidecar, then the readings: a writer that dies between
    the two leaves new sidecar + old readings, which read_csv refuses by the checksum."""
    cube = fj.example("cube")
    out = tmp_path / "meas.csv"
    fj.write_csv(fj.simulate(cube, seed=1, cases=3), str(out), covariance=str(tmp_path / "meas.cov.csv"))
    old = out.read_text()
    fj.read_csv(str(out))  # a good pair
    import flexjoint._files as files

    real = files.atomic_write
    calls = []

    def dies_after_first(path, data):
        if calls:
            raise KeyboardInterrupt("killed")
        calls.append(path)
        real(path, data)

    monkeypatch.setattr(files, "atomic_write", dies_after_first)
    with pytest.raises(KeyboardInterrupt):
        fj.write_csv(fj.simulate(cube, seed=2, cases=3), str(out), covariance=str(tmp_path / "meas.cov.csv"))
    monkeypatch.undo()
    assert out.read_text() == old  # the readings were not touched
    with pytest.raises(FileFormatError, match="written for other readings"):
        fj.read_csv(str(out))


def test_cli_writes_are_atomic_and_never_over_an_input(tmp_path):
    r = _cli("export", "cube", "--out", tmp_path / "cube.json")
    assert r.returncode == 0, r.stderr
    r = _cli("simulate", tmp_path / "cube.json", "--cases", 4, "--out", tmp_path / "m.csv")
    assert r.returncode == 0, r.stderr
    model = (tmp_path / "cube.json").read_bytes()
    meas = (tmp_path / "m.csv").read_bytes()
    for args in (("simulate", tmp_path / "cube.json", "--out", tmp_path / "cube.json"),
                 ("identify", tmp_path / "cube.json", tmp_path / "m.csv", "--out", tmp_path / "m.csv"),
                 ("identify", "cube", tmp_path / "m.csv", "--out", tmp_path / "m.cov.csv"),
                 ("diagnose", tmp_path / "cube.json", tmp_path / "m.csv", "--out", tmp_path / "r.json",
                  "--html", tmp_path / "cube.json"),
                 ("solve", tmp_path / "cube.json", "--out", tmp_path / "cube.json")):
        r = _cli(*args)
        assert r.returncode == 2 and "refusing to overwrite an input" in r.stderr, (args, r.stderr)
        assert "Traceback" not in r.stderr
    assert (tmp_path / "cube.json").read_bytes() == model and (tmp_path / "m.csv").read_bytes() == meas
    assert not (tmp_path / "r.json").exists()  # refused before any work
    # the sidecar names its readings by checksum
    head = (tmp_path / "m.cov.csv").read_text().splitlines()[0]
    assert head.startswith("# flexjoint covariance V_m of m.csv, readings sha256 ")


def test_an_output_path_that_cannot_be_written_is_refused_before_any_work(tmp_path):
    """A directory as --html, or an output in a directory that does not exist: a FileError naming
    the flag before the diagnosis runs (its progress lines never start), and no other output
    written (found by a new-user test: the diagnosis ran to its end, then failed, and --out's
    valid path was not written either)."""
    assert _cli("simulate", "cube", "--cases", 4, "--out", tmp_path / "m.csv").returncode == 0
    (tmp_path / "outdir").mkdir()
    for bad, flag in ((("--html", tmp_path / "outdir"), "--html"), (("--html", tmp_path / "nodir" / "r.html"), "--html"),
                      (("--adapted-model", tmp_path / "nodir" / "a.json"), "--adapted-model")):
        r = _cli("diagnose", "cube", tmp_path / "m.csv", "--draws", 200, "--out", tmp_path / "r.json", *bad)
        assert r.returncode == 2 and f"FileError: {flag}: cannot write" in r.stderr, r.stderr
        assert "diagnos" not in r.stderr.split("FileError")[0], r.stderr  # no progress line before it
        assert not (tmp_path / "r.json").exists()
    r = _cli("identify", "cube", tmp_path / "m.csv", "--out", tmp_path / "nodir" / "r.json")
    assert r.returncode == 2 and "does not exist" in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_simulate_without_reference_removes_the_stale_sidecar(tmp_path):
    assert _cli("simulate", "cube", "--cases", 3, "--out", tmp_path / "m.csv").returncode == 0
    assert (tmp_path / "m.cov.csv").exists()
    r = _cli("simulate", "cube", "--cases", 3, "--no-reference", "--out", tmp_path / "m.csv")
    assert r.returncode == 0 and "removed" in r.stderr and r.stdout == "", r.stderr
    assert not (tmp_path / "m.cov.csv").exists()
    assert fj.read_csv(str(tmp_path / "m.csv")).covariance_source is None
    # a covariance file that flexjoint did not write is left alone (and checked on read)
    (tmp_path / "m.cov.csv").write_text("1,0\n0,1\n")
    assert _cli("simulate", "cube", "--cases", 3, "--no-reference", "--out", tmp_path / "m.csv").returncode == 0
    assert (tmp_path / "m.cov.csv").exists()


# ---- overflow ------------------------------------------------------------------------------------


def test_overflowing_readings_give_a_named_error_and_no_file(tmp_path):
    meas = fj.simulate(fj.example("cube"), seed=1, cases=4, reference=False)
    rows = [list(r) for r in meas.rows]
    for big in (1e300, 1e308):
        rows[0][4] = big
        fj.write_csv(fj.Measurements([tuple(r) for r in rows]), str(tmp_path / "big.csv"))
        r = _cli("identify", "cube", tmp_path / "big.csv", "--out", tmp_path / "res.json")
        assert r.returncode == 2 and "NumericalError" in r.stderr and "reading 0" in r.stderr, r.stderr
        assert not (tmp_path / "res.json").exists()
    r = _cli("simulate", "cube", "--noise", "1e300", "--out", tmp_path / "n.csv")
    assert r.returncode == 2 and "NumericalError" in r.stderr, r.stderr
    assert not (tmp_path / "n.csv").exists()


def test_json_writer_refuses_nan_and_infinity(tmp_path):
    for bad in (float("nan"), float("inf"), -float("inf")):
        with pytest.raises(NumericalError, match=r"field chi2"):
            write_json(tmp_path / "r.json", {"chi2": bad})
        with pytest.raises(NumericalError, match=r"joints\.J7\.values\[1\]"):
            write_json(tmp_path / "r.json", {"joints": {"J7": {"values": [1.0, bad]}}})
    assert not (tmp_path / "r.json").exists()


# ---- CLI integers --------------------------------------------------------------------------------


@pytest.mark.parametrize("flag,value", [("--cases", "-1"), ("--seed", "-1"), ("--seed", str(2**64)),
                                        ("--seed", str(10**30)), ("--cases", str(2**64))])
def test_cli_negative_or_huge_integers_are_usage_errors(tmp_path, flag, value):
    r = _cli("simulate", "cube", flag, value, "--out", tmp_path / "o.csv")
    assert r.returncode == 2 and flag in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert "OverflowError" not in r.stderr


def test_api_negative_counts_and_ids_are_input_errors():
    cube = fj.example("cube")
    for kw in ({"cases": -1}, {"seed": -1}, {"seed": 2**64}):
        with pytest.raises(InputError, match=next(iter(kw))):
            fj.simulate(cube, **kw)
    with pytest.raises(InputError, match="node = -1"):
        fj.simulate(cube, [(-1, None, "ux")])


# ---- compare reads by name -----------------------------------------------------------------------


def _results(tmp_path):
    cube = fj.example("cube")
    meas = fj.simulate(cube, "away", seed=5, cases=10)
    unc = fj.result_json(cube, fj.identify(cube, meas))
    coupled = fj.with_joint_model(cube, "coupled")
    cou = fj.result_json(coupled, fj.identify(coupled, meas))
    return cube, cou, unc


def test_compare_reads_results_by_name_not_position(tmp_path):
    cube, cou, unc = _results(tmp_path)
    ref = fj.compare.joint_level(cou, unc, 3, model=cube)
    for doc in (cou, unc):
        p = doc["joints"]["J7"]["parameters"]
        doc["joints"]["J7"]["parameters"] = dict(reversed(list(p.items())))  # same names, reversed order
    rev = fj.compare.joint_level(cou, unc, 3, model=cube)
    assert rev["energy_complex"] == ref["energy_complex"] and rev["energy_simple"] == ref["energy_simple"]
    assert rev["eigenvalue"] == ref["eigenvalue"]
    # a missing and an unexpected name are named
    p = unc["joints"]["J7"]["parameters"]
    p["kq99"] = p.pop("ky23")
    with pytest.raises(FileFormatError, match=r"missing ky23; unexpected kq99"):
        fj.compare.joint_level(cou, unc, 3, model=cube)


def test_compare_cli_names_the_file_and_key(tmp_path):
    _, cou, unc = _results(tmp_path)
    (tmp_path / "c.json").write_text(json.dumps(cou))
    del unc["joints"]["J7"]["model"]
    (tmp_path / "u.json").write_text(json.dumps(unc))
    r = _cli("compare", "cube", tmp_path / "c.json", tmp_path / "u.json")
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert f"{tmp_path / 'u.json'}: joints.J7: missing key 'model'" in r.stderr, r.stderr
    (tmp_path / "u.json").write_text(json.dumps({"joints": {"J7": "x"}}))
    r = _cli("compare", "cube", tmp_path / "c.json", tmp_path / "u.json", "--level", "assembly")
    assert r.returncode == 2 and "joints.J7: expected an object" in r.stderr, r.stderr


# ---- load case names and the CSV -----------------------------------------------------------------


def test_no_reading_is_dropped_by_a_case_name(tmp_path):
    d = json.loads(fj.example("cube").to_json())
    d["load_cases"][0]["name"] = "#1"
    with pytest.raises(fj.ModelError, match="'#'"):
        fj.Model.from_json(json.dumps(d))
    d["load_cases"][0]["name"] = "x,y"
    with pytest.raises(fj.ModelError, match="comma"):
        fj.Model.from_json(json.dumps(d))
    # what a model accepts round-trips through the one CSV writer and reader, row for row
    d["load_cases"][0]["name"] = "case 1 (+x)"
    m = fj.Model.from_json(json.dumps(d))
    meas = fj.simulate(m, seed=3, cases=2)
    fj.write_csv(meas, str(tmp_path / "m.csv"), covariance=str(tmp_path / "m.cov.csv"))
    back = fj.read_csv(str(tmp_path / "m.csv"))
    assert len(back.rows) == len(meas.rows) and back.rows[0][0] == "case 1 (+x)"
    assert np.array_equal(back.V_m, meas.V_m)
