"""Progress of long work (issue 26, item 3): `fj.diagnose(progress=...)` reports its stages from
the core (its refits and held-out folds counted as the report counts them), `fj.identify` its
driver's first run and restarts (counted as the result counts them), `fj.design` its stages and
passes (counted as the plan's notes count them); an exception in the callback is raised, and the
command line shows progress on stderr only (plain lines when stderr is not a terminal), never on
stdout. (The terminal's bar: tests/python/test_progress_tty.py.)"""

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


def _stiff_truth_readings():
    """Readings of a cube whose first spring is 1e4 x nominal: the fit runs it far from its start,
    so the driver restarts."""
    params = [k.copy() for k in CUBE.nominal_parameters()]
    params[0][0] *= 1e4
    return fj.simulate(CUBE, "away", parameters=params, noise=0.3, seed=1)


def test_identify_reports_its_first_run_and_each_restart():
    meas = _stiff_truth_readings()
    for restarts in (1, 2):
        calls = []
        r = fj.identify(CUBE, meas, restarts=restarts, progress=lambda *a, seen=calls: seen.append(a))
        assert calls[:2] == [("trust-region driver", 0, 1), ("trust-region driver", 1, 1)]
        rs = calls[2:]
        assert rs and all(c[0] == "restarts" for c in rs)
        n = rs[0][2]
        # one unit per restart point found (at most `restarts`, each tried or skipped), in order
        assert [c[1] for c in rs] == list(range(n + 1)) and all(c[2] == n for c in rs)
        assert r["restarts"] <= n <= restarts and r["restarts"] > 0
        # the progress does not change the estimate
        plain = fj.identify(CUBE, meas, restarts=restarts)
        assert list(plain["values"]) == list(r["values"]) and plain["chi2"] == r["chi2"]
    calls = []
    r = fj.identify(CUBE, meas, restarts=0, progress=lambda *a: calls.append(a))
    assert r["restarts"] == 0 and [c[0] for c in calls] == ["trust-region driver"] * 2


def test_identify_and_design_raise_a_failing_callback_and_refuse_a_bad_one():
    meas = _stiff_truth_readings()

    def boom(stage, done, total):
        raise RuntimeError(f"stop at {stage}")

    with pytest.raises(RuntimeError, match="stop at trust-region driver"):
        fj.identify(CUBE, meas, progress=boom)
    with pytest.raises(RuntimeError, match="stop at candidate rows"):
        fj.design(CUBE, 6, 0, 3, progress=boom)
    for f in (lambda p: fj.identify(CUBE, meas, progress=p), lambda p: fj.design(CUBE, 6, 0, 3, progress=p)):
        with pytest.raises(fj.InputError, match="progress: expected None, True or a callable"):
            f(3)


def test_the_zone_fit_reports_its_iterations_and_raises_a_failing_callback():
    """The rigid-zone fit (issue 26's leftover): its driver's iterations done of the budget, at the
    start, after each run of 100 and as all done at the end (converged or not), counted as the
    result counts them; through fj.identify as well; a failing callback is raised."""
    from flexjoint import _core

    truth = fj.with_joint_model(fj.example("cube"), "rigid-zone", zone=[[0.02, 0.03, 0.015]])
    meas = fj.simulate(truth, "all", seed=1, noise=0.02)
    start = fj.with_joint_model(fj.example("cube"), "rigid-zone")
    for budget, call in ((1000, lambda p: fj.identify_zone(start, meas, progress=p)),
                         (150, lambda p: fj.identify(start, meas, max_iterations=150, progress=p))):
        calls: list = []
        r = call(lambda *a, calls=calls: calls.append(a))
        assert {c[0] for c in calls} == {_core.ZONE_PROGRESS_STAGE}
        done = [c[1] for c in calls]
        assert calls[0] == (_core.ZONE_PROGRESS_STAGE, 0, budget) and calls[-1][1:] == (budget, budget)
        assert all(c[2] == budget for c in calls) and done == sorted(done)
        # one report per completed run of 100 before the last
        assert done[1:-1] == list(range(100, 100 * len(done[1:-1]) + 1, 100))
        assert r["iterations"] <= budget and len(done) == 2 + (r["iterations"] - 1) // 100
    calls = []
    short = fj.identify_zone(start, meas, max_iterations=3, progress=lambda *a: calls.append(a))
    assert not short["converged"] and calls == [(_core.ZONE_PROGRESS_STAGE, 0, 3), (_core.ZONE_PROGRESS_STAGE, 3, 3)]

    def boom(stage, done, total):
        raise RuntimeError(f"stop at {stage}")

    with pytest.raises(RuntimeError, match="stop at rigid-zone fit iterations"):
        fj.identify_zone(start, meas, progress=boom)
    with pytest.raises(fj.InputError, match="progress: expected None, True or a callable"):
        fj.identify_zone(start, meas, progress=3)


def _passes(calls, stage):
    return [c for c in calls if c[0] == stage]


def test_design_reports_its_stages_and_passes():
    calls = []
    # a target a larger budget meets: the search for the smallest budget bisects
    plan = fj.design(CUBE, 6, 0, 3, target=100, progress=lambda *a: calls.append(a))
    assert not plan["target_met"] and plan["smallest_budget"] is not None
    order = [c[0] for i, c in enumerate(calls) if i == 0 or calls[i - 1][0] != c[0]]
    assert order == ["candidate rows", "greedy and exchange passes", "smallest budget search"]
    assert _passes(calls, "candidate rows") == [("candidate rows", 0, 1), ("candidate rows", 1, 1)]
    passes = _passes(calls, "greedy and exchange passes")
    total = passes[0][2]
    # greedy cases, greedy channels, their exchange, then each alternation that moved something;
    # the last (settled) alternation ends the stage at its bound
    rounds = int(plan["notes"][0].split("; ")[1].split()[0])
    assert [c[1] for c in passes] == [*range(3 + rounds), total] and all(c[2] == total for c in passes)
    search = _passes(calls, "smallest budget search")
    # the largest budget, then each bisection step, one unit per layout optimized
    assert search[-1][1] == search[-1][2] and len(search) >= 4
    assert [c[1] for c in search[:-1]] == list(range(len(search) - 1))
    calls = []
    plan = fj.design(CUBE, 6, 0, 3, goal="discriminate", progress=lambda *a: calls.append(a))
    order = [c[0] for i, c in enumerate(calls) if i == 0 or calls[i - 1][0] != c[0]]
    assert order[:4] == ["candidate rows", "greedy and exchange passes", "effect columns",
                         "discrimination exchange passes"]
    ex = _passes(calls, "discrimination exchange passes")
    assert ex[0][1] == 0 and ex[-1][1] == ex[-1][2] and [c[1] for c in ex[:-1]] == list(range(len(ex) - 1))


def test_cli_identify_and_design_show_progress_on_stderr_only(tmp_path):
    model = tmp_path / "cube.json"
    model.write_text(CUBE.to_json(), encoding="utf-8")
    fj.write_csv(_stiff_truth_readings(), tmp_path / "meas.csv")
    for argv, first, last in (
            (["identify", str(model), str(tmp_path / "meas.csv")], "identify: trust-region driver: 0/1",
             "identify: restarts: 2/2"),
            (["design", str(model), "--sensors", "6", "--inclinometers", "0", "--cases", "3"],
             "design: candidate rows: 0/1", "design: greedy and exchange passes: 53/53")):
        r = subprocess.run([sys.executable, "-m", "flexjoint.cli", *argv], check=False, capture_output=True,
                           text=True)
        assert r.returncode == 0, r.stderr
        json.loads(r.stdout)  # stdout is the result and nothing else
        lines = r.stderr.splitlines()
        assert first in lines and last in lines, r.stderr
        assert "\r" not in r.stderr


def test_the_full_joint_fit_reports_its_iterations():
    """The full joint's compliance fit (issue 22's leftover): its driver's iterations done of the
    budget, at the start, every 10 accepted iterations and as all done at the end, counted as
    the result counts them; a failing callback is raised."""
    from flexjoint import _core

    cube = fj.example("cube")
    d = json.loads(cube.to_json())
    d["load_cases"] = json.loads(cube.with_load_layout("away", cases=20).to_json())["load_cases"]
    d["sensors"] = {"far": [{"node": n, "dof": c} for n in (2, 3, 4, 5, 6, 8) for c in
                            ("ux", "uy", "uz", "rx", "ry", "rz")]}
    full = fj.with_joint_model(fj.Model.from_json(json.dumps(d)), "full")
    exact = fj.simulate(full, sensors="far", noise=0.0)
    stage = _core.FULL_JOINT_PROGRESS_STAGE
    for budget in (300, 15):
        calls: list = []
        r = fj.identify(full, exact, initial=1.5, max_iterations=budget, progress=lambda *a, c=calls: c.append(a))
        assert {c[0] for c in calls} == {stage} and all(c[2] == budget for c in calls)
        done = [c[1] for c in calls]
        assert done[0] == 0 and done[-1] == budget and done == sorted(done)
        # one report per 10 iterations done before the end
        assert done[1:-1] == list(range(10, 10 * len(done[1:-1]) + 1, 10))
        assert len(done[1:-1]) == r["iterations"] // 10
    assert r["iterations"] == 15 and not r["converged"]  # the budget ran out: reported as all done

    def boom(stage, done, total):
        raise RuntimeError(f"stop at {stage}")

    with pytest.raises(RuntimeError, match="stop at full-joint fit iterations"):
        fj.identify(full, exact, initial=1.5, progress=boom)
