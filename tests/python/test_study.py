"""Studies (docs/studies.md): the SPEC's named errors, rows equal to the direct computation,
resume after an interrupt and after a torn last row, refusals, the command line, the package
without Dask (the Dask runs: test_study_dask.py)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import flexjoint as fj
import numpy as np
import pytest
from flexjoint.studies import load_spec

COVERAGE = """\
kind = "coverage"
output = "rows.jsonl"
seeds = {{ start = 1, count = {n} }}

[model]
source = "cube"

[simulate]
noise = 0.05
cases = 6
"""


def write(tmp_path, text, name="spec.toml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def lines(path):
    with open(path, "rb") as f:
        return f.read().split(b"\n")


def rows_by_key(rows):
    return {r["key"]: r for r in rows}


# ---- the SPEC's errors name the key and the file ----

@pytest.mark.parametrize("text, where, words", [
    ('kind = "coverage"\noutput = "a.jsonl"\nseeds = [1]\nnoize = 1\n[model]\nsource = "cube"\n', "noize",
     ["unknown key 'noize'"]),
    ('kind = "coverage"\noutput = "a.jsonl"\nseeds = [1]\n[model]\nsource = "cube"\n[simulate]\nnoize = 0.1\n',
     "simulate.noize", ["unknown key 'noize' in [simulate]", "noise"]),
    ('kind = "coverage"\noutput = "a.jsonl"\nseeds = [1]\n[model]\nsource = "cube"\n[simulate]\nnoise = "high"\n',
     "simulate.noise", ["simulate.noise = 'high'", "a number"]),
    ('kind = "coverage"\noutput = "a.jsonl"\nseeds = [1]\n[model]\nsource = "cube"\n[simulate]\ncases = true\n',
     "simulate.cases", ["simulate.cases = True", "an integer"]),
    ('kind = "montecarlo"\noutput = "a.jsonl"\nseeds = [1]\n', "kind", ["montecarlo", "coverage, sweep, diagnosis"]),
    ('kind = "coverage"\noutput = "a.jsonl"\nseeds = [1, 2, 1]\n[model]\nsource = "cube"\n', "seeds",
     ["1 twice"]),
    ('kind = "coverage"\noutput = "a.jsonl"\nseeds = [1, -2]\n[model]\nsource = "cube"\n', "seeds[1]", ["-2"]),
    ('kind = "coverage"\noutput = "a.jsonl"\nseeds = {count = 0}\n[model]\nsource = "cube"\n', "seeds",
     ["count must be at least 1"]),
    ('kind = "coverage"\noutput = "a.json"\nseeds = [1]\n[model]\nsource = "cube"\n', "output", ["'.jsonl'"]),
    ('kind = "coverage"\noutput = "a.jsonl"\nseeds = [1]\n[model]\nsource = "nonesuch"\n', "model.source",
     ["nonesuch", "neither a bundled example"]),
    ('kind = "coverage"\noutput = "a.jsonl"\nseeds = [1]\n', "model.source", ["[model] source is required"]),
    ('kind = "sweep"\noutput = "a.jsonl"\nseeds = [1]\n[model]\nsource = "cube"\n[sweep]\nnoice = [0.1]\n',
     "sweep.noice", ["unknown key 'noice' in [sweep]"]),
    ('kind = "sweep"\noutput = "a.jsonl"\nseeds = [1]\n[model]\nsource = "cube"\n[sweep]\nnoise = [0.1, "x"]\n',
     "sweep.noise[1]", ["'x'"]),
    ('kind = "sweep"\noutput = "a.jsonl"\nseeds = [1]\n[model]\nsource = "cube"\n', "sweep", ["[sweep] table"]),
    ('kind = "coverage"\noutput = "a.jsonl"\nseeds = [1]\n[model]\nsource = "cube"\n[diagnosis]\ndraws = 5\n',
     "diagnosis", ["[diagnosis] does not apply to kind = 'coverage'"]),
    ('kind = "diagnosis"\noutput = "a.jsonl"\n[diagnosis]\ncases = "nowhere"\n', "diagnosis.cases",
     ["not a directory"]),
    ('kind = "diagnosis"\noutput = "a.jsonl"\n[diagnosis]\ncases = "."\noptions = {max_refits = "4"}\n',
     "diagnosis.options.max_refits", ["'4'"]),
])
def test_spec_errors_name_the_key(tmp_path, text, where, words):
    path = write(tmp_path, text)
    with pytest.raises(fj.StudyError) as e:
        load_spec(path)
    assert e.value.where == where
    assert isinstance(e.value, fj.InputError)
    msg = str(e.value)
    assert path in msg
    for w in words:
        assert w in msg


def test_spec_toml_syntax_is_a_file_format_error(tmp_path):
    path = write(tmp_path, 'kind = "coverage"\nseeds = [1,,]\noutput = "a.jsonl"\n')
    with pytest.raises(fj.FileFormatError, match=r"spec.toml': not valid TOML.*line"):
        load_spec(path)


def test_tasks_and_keys_of_a_sweep(tmp_path):
    s = load_spec(write(tmp_path, 'kind = "sweep"\noutput = "a.jsonl"\nseeds = [3, 4]\n[model]\nsource = "cube"\n'
                                  '[sweep]\nnoise = [0.01, 0.05]\ncases = [4, 8, 12]\n'))
    assert len(s.tasks) == 2 * 3 * 2
    assert len(set(s.keys)) == len(s.keys)
    assert s.tasks[0] == {"noise": 0.01, "cases": 4, "seed": 3}
    assert json.loads(s.keys[0]) == s.tasks[0]


# ---- the row of a task is the direct computation ----

def test_coverage_row_is_simulate_then_identify(tmp_path):
    res = fj.study(write(tmp_path, COVERAGE.format(n=2)), scheduler="sync")
    cube = fj.example("cube")
    truth = np.concatenate(cube.nominal_parameters())
    for row in res["rows"]:
        direct = fj.identify(cube, fj.simulate(cube, "joint", noise=0.05, seed=row["task"]["seed"], cases=6))
        r = row["result"]
        assert r["values"] == [float(v) for v in direct["values"]]
        assert r["std"] == [float(v) for v in direct["std"]]
        z = (np.array(r["values"]) - truth) / np.array(r["std"])
        assert np.array_equal(np.array(r["z"]), z)
        assert r["covered"] == [bool(abs(x) <= 1.959964) for x in z]
    pt = res["summary"]["points"][0]
    cov = np.array([row["result"]["covered"] for row in res["rows"]], dtype=float)
    assert pt["intervals"] == cov.size and pt["coverage"] == pytest.approx(cov.mean())


def test_task_refused_by_the_core_is_a_study_error(tmp_path):
    path = write(tmp_path, COVERAGE.format(n=2).replace("noise = 0.05", "noise = -1.0"))
    with pytest.raises(fj.StudyError, match=r"refused for its settings: InputError") as e:
        fj.study(path, scheduler="sync")
    assert '"seed":1' in e.value.where


def test_resume_after_interrupt_recomputes_nothing(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    text = COVERAGE.format(n=8)
    seq = fj.study(write(tmp_path / "a", text), scheduler="sync")
    path = write(tmp_path / "b", text)

    def interrupt_after_three(row, seen=[]):  # noqa: B006 - a counter across calls
        seen.append(row["key"])
        if len(seen) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        fj.study(path, scheduler="sync", progress=interrupt_after_three)
    out = str(tmp_path / "b" / "rows.jsonl")
    before = lines(out)
    assert len(before) == 1 + 3 + 1
    res = fj.study(path, scheduler="sync")
    assert res["skipped"] == 3
    assert res["computed"] == [r["key"] for r in seq["rows"][3:]]  # exactly the missing tasks
    after = lines(out)
    assert after[:4] == before[:4]  # the rows written before are untouched
    assert res["rows"] == seq["rows"]
    again = fj.study(path, scheduler="sync")
    assert again["computed"] == [] and again["skipped"] == 8 and lines(out) == after


def test_resume_after_a_killed_driver_drops_the_torn_row(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    text = COVERAGE.format(n=5)
    seq = fj.study(write(tmp_path / "a", text), scheduler="sync")
    path = write(tmp_path / "b", text)
    proc = subprocess.run([sys.executable, "-m", "flexjoint.cli", "study", path, "--scheduler", "sync"],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["computed"] == 5
    out = tmp_path / "b" / "rows.jsonl"
    full = out.read_bytes()
    # What a driver killed mid-append leaves: two complete rows, then part of the third.
    parts = full.split(b"\n")
    torn = b"\n".join(parts[:3]) + b"\n" + parts[3][: len(parts[3]) // 2]
    out.write_bytes(torn)
    assert "torn last row" in fj.read_study(out)["notes"][0]
    res = fj.study(path, scheduler="sync")
    assert res["skipped"] == 2 and len(res["computed"]) == 3
    assert any("torn last row" in n for n in res["notes"])
    assert out.read_bytes() == full  # the same bytes as the uninterrupted run's
    assert res["rows"] == seq["rows"]


def test_results_of_another_spec_are_refused(tmp_path):
    path = write(tmp_path, COVERAGE.format(n=2))
    fj.study(path, scheduler="sync")
    out = tmp_path / "rows.jsonl"
    before = out.read_bytes()
    path2 = write(tmp_path, COVERAGE.format(n=2).replace("cases = 6", "cases = 7"), "spec2.toml")
    with pytest.raises(fj.StudyError, match=r"written for another study \(differs in: settings\)") as e:
        fj.study(path2, scheduler="sync")
    assert e.value.where == "output" and out.read_bytes() == before
    out.write_text("not a study\n")
    with pytest.raises(fj.StudyError, match="not a flexjoint study results file"):
        fj.study(path, scheduler="sync")


def test_damaged_row_in_the_middle_is_named(tmp_path):
    path = write(tmp_path, COVERAGE.format(n=3))
    fj.study(path, scheduler="sync")
    out = tmp_path / "rows.jsonl"
    ls = out.read_bytes().split(b"\n")
    ls[2] = ls[2][:10]
    out.write_bytes(b"\n".join(ls))
    with pytest.raises(fj.FileFormatError, match=r"rows.jsonl, line 3: not a JSON line"):
        fj.study(path, scheduler="sync")


def test_diagnosis_study_over_a_directory(tmp_path):
    cube = fj.example("cube")
    for i in range(2):
        d = tmp_path / "cases" / f"c{i}"
        d.mkdir(parents=True)
        (d / "model.json").write_text(cube.to_json())
        fj.write_csv(fj.simulate(cube, "away", noise=0.05, seed=10 + i, cases=8, bias=1.0 + 0.1 * i),
                     str(d / "meas.csv"))
    spec = write(tmp_path, 'kind = "diagnosis"\noutput = "diag.jsonl"\nseeds = [0]\n'
                           '[diagnosis]\ncases = "cases"\ndraws = 100\nloo = false\n')
    res = fj.study(spec, scheduler="sync")
    assert [r["task"] for r in res["rows"]] == [{"case": "c0", "seed": 0}, {"case": "c1", "seed": 0}]
    for row in res["rows"]:
        d = tmp_path / "cases" / row["task"]["case"]
        rep = fj.diagnose(fj.load(str(d / "model.json")), fj.read_csv(str(d / "meas.csv")), draws=100, loo=False,
                          seed=0)
        assert row["result"]["verdict"]["effect"] == rep["verdict"]["effect"]
        assert row["result"]["chi2"] == rep["chi2"] and row["result"]["gap_detected"] == rep["gap_detected"]
    assert res["summary"]["rows"] == 2 and sum(res["summary"]["verdicts"].values()) == 2
    # A case with a damaged readings file is a row of its own; the study goes on.
    (tmp_path / "cases" / "c2").mkdir()
    (tmp_path / "cases" / "c2" / "model.json").write_text(cube.to_json())
    (tmp_path / "cases" / "c2" / "meas.csv").write_text("case,node,branch,dof,value,sigma\n1,999,,ux,1.0,0.1\n")
    spec2 = write(tmp_path, Path(spec).read_text().replace("diag.jsonl", "diag2.jsonl"), "spec2.toml")
    res2 = fj.study(spec2, scheduler="sync")
    assert res2["rows"][:2] == res["rows"]
    err = res2["rows"][2]["result"]["error"]  # the readings file and its line named (issue 26)
    assert err.startswith("ModelError: ") and err.endswith("c2/meas.csv, line 2: reading 0: unknown node id 999")
    assert res2["summary"]["errors"] == 1


# ---- the command line, and the package without Dask ----

def test_cli_study_and_its_errors(tmp_path):
    path = write(tmp_path, COVERAGE.format(n=2))
    p = subprocess.run([sys.executable, "-m", "flexjoint.cli", "study", path, "--scheduler", "sync"],
                       capture_output=True, text=True, check=False)
    assert p.returncode == 0, p.stderr
    doc = json.loads(p.stdout)
    assert doc["tasks"] == 2 and doc["computed"] == 2 and doc["summary"]["points"][0]["replicates"] == 2
    bad = write(tmp_path, COVERAGE.format(n=2) + "colour = 1\n", "bad.toml")
    p = subprocess.run([sys.executable, "-m", "flexjoint.cli", "study", bad], capture_output=True, text=True, check=False)
    assert p.returncode == 2 and "StudyError" in p.stderr and "unknown key 'colour'" in p.stderr
    assert "Traceback" not in p.stderr


def test_without_dask(tmp_path):
    """flexjoint imports and runs a sync study with dask unimportable; a Dask study is a named error."""
    code = f"""
import sys
from pathlib import Path
sys.modules["distributed"] = None  # makes `import distributed` raise ImportError
sys.modules["dask"] = None
import flexjoint as fj
r = fj.study({write(tmp_path, COVERAGE.format(n=1))!r}, scheduler="sync")
assert len(r["computed"]) == 1
try:
    fj.study({str(tmp_path / "spec.toml")!r})
except fj.MissingDependencyError as e:
    assert isinstance(e, ImportError)
    print(e)
"""
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert p.returncode == 0, p.stderr
    assert 'pip install "flexjoint[dask]"' in p.stdout
