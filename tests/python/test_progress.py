"""Progress of long work (issue 26, item 3): `fj.diagnose(progress=...)` reports its stages from
the core (its refits and held-out folds counted as the report counts them), an exception in the
callback is raised, and the command line shows progress on stderr only (plain lines when stderr
is not a terminal), never on stdout. (The terminal's tqdm bar is not tested here.)"""

import json
import subprocess
import sys

import flexjoint as fj
import pytest

CUBE = fj.example("cube").with_load_layout("away", cases=8, seed=1)


def _truth():
    d = json.loads(CUBE.to_json())
    for s in d["sections"]:
        s["E"] *= 0.8
    return fj.Model.from_json(json.dumps(d))


def test_diagnose_reports_its_stages_and_counts():
    meas = fj.simulate(_truth(), "away", seed=2)
    calls = []
    rep = fj.diagnose(CUBE, meas, draws=200, seed=1, max_steps=1, progress=lambda *a: calls.append(a))
    assert rep["gap_detected"] and rep["shrinkage"]["steps"]
    stages = [c[0] for c in calls]
    assert stages[:4] == ["baseline fit", "baseline fit", "screening", "screening"]
    refits = [c for c in calls if c[0] == "exact refits, step 1"]
    n = sum(r["step"] == 0 for r in rep["refits"])
    assert refits[0] == ("exact refits, step 1", 0, n) and sorted(c[1] for c in refits) == list(range(n + 1))
    folds = [c for c in calls if c[0] == "held-out folds"]
    assert folds and all(c[2] == len(CUBE.case_names) for c in folds)
    assert max(c[1] for c in folds) == len(CUBE.case_names)


def test_a_failing_callback_is_raised_and_a_bad_one_refused():
    meas = fj.simulate(CUBE, "joint", seed=1)

    def boom(stage, done, total):
        raise RuntimeError(f"stop at {stage}")

    with pytest.raises(RuntimeError, match="stop at baseline fit"):
        fj.diagnose(CUBE, meas, draws=200, progress=boom)
    with pytest.raises(fj.InputError, match="progress: expected None, True or a callable"):
        fj.diagnose(CUBE, meas, draws=200, progress="yes")


def _files(tmp_path):
    model = tmp_path / "cube.json"
    model.write_text(CUBE.to_json(), encoding="utf-8")
    fj.write_csv(fj.simulate(_truth(), "away", seed=2), tmp_path / "meas.csv")
    return ["diagnose", str(model), str(tmp_path / "meas.csv"), "--draws", "200", "--option", "max_refits=3"]


def test_cli_progress_is_plain_lines_on_stderr_and_nothing_on_stdout(tmp_path):
    r = subprocess.run([sys.executable, "-m", "flexjoint.cli", *_files(tmp_path)], check=False,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    json.loads(r.stdout)  # stdout is the report and nothing else
    lines = r.stderr.splitlines()
    assert "diagnose: baseline fit: 0/1" in lines and "diagnose: screening: 1/1" in lines
    done = [ln for ln in lines if ln.startswith("diagnose: exact refits, step 1: ")]
    n = done[0].rsplit("/", 1)[1]
    assert done[0].endswith(f": 0/{n}") and done[-1].endswith(f": {n}/{n}") and int(n) > 0
    assert "\r" not in r.stderr
