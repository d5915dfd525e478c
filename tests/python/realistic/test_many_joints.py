"""Many flexible joints (issue 22): `fj.with_joints` makes every welded node of the car a joint,
and identify's MAP fit with a prior handles more springs than readings. The expected counts are
computed here from the model's JSON; the MAP estimate is checked against SciPy's minimum of the
readings' chi2 plus the prior rows (independent finite differences through `fj.solve`). The
coverage over 100 redraws is a benchmark (benches/python/many_joints.py, docs/benchmarks.md)."""

import importlib.util
import json
import sys
from collections import Counter
from pathlib import Path

import flexjoint as fj
import numpy as np
import pytest

_spec = importlib.util.spec_from_file_location("realistic_generate", Path(__file__).with_name("generate.py"))
gen = importlib.util.module_from_spec(_spec)
sys.modules.setdefault("realistic_generate", gen)
_spec.loader.exec_module(gen)

ROTATIONS = {"rx", "ry", "rz"}


def _eligible(d: dict) -> list[int]:
    """Nodes joining three or more members, not supported, not a joint, no rotation load/sensor."""
    members = Counter(n for e in d["elements"] for n in e["nodes"])
    supported = {s["node"] for s in d["supports"]}
    joints = {j["node"] for j in d["joints"]}
    rotated = {ld["node"] for c in d["load_cases"] for ld in c["loads"] if ld["dof"] in ROTATIONS}
    rotated |= {s["node"] for v in d["sensors"].values() for s in v if s["dof"] in ROTATIONS}
    return sorted(n for n, c in members.items() if c >= 3 and n not in supported | joints | rotated)


def test_with_joints_all_puts_an_uncoupled_joint_at_every_welded_node():
    case = gen.draw(11, rig="torsion")
    d = json.loads(case.nominal.to_json())
    nodes = _eligible(d)
    m = fj.with_joints(case.nominal)
    out = json.loads(m.to_json())
    added = out["joints"][len(d["joints"]):]
    assert [j["node"] for j in added] == nodes
    for j in added:
        nb = len(j["branches"])
        expect = sorted(e["id"] for e in d["elements"] if j["node"] in e["nodes"])
        assert j["branches"] == expect and j["model"] == "uncoupled" and j["id"] == f"J{j['node']}"
        assert j["parameters"] == [115000.0] * (3 * nb * (nb - 1) // 2)
    # The load cases and sensors are the rig's: only translations at the new joints.
    assert m.sensor_set("rig") == case.nominal.sensor_set("rig")


def test_with_joints_names_what_it_cannot_do():
    car = fj.example("car")
    with pytest.raises(fj.JointError, match="already carries joint 'J1'"):
        fj.with_joints(car, [12])
    with pytest.raises(fj.JointError, match="carries a moment in load case"):
        fj.with_joints(car, [11])
    with pytest.raises(fj.InputError, match="unknown node id 424242"):
        fj.with_joints(car, [424242])
    with pytest.raises(fj.InputError, match="must be positive"):
        fj.with_joints(car, "all", stiffness=0.0)
    with pytest.raises(fj.InputError, match="nodes"):
        fj.with_joints(car, "some")


def _ten_joints():
    """Ten welded nodes of three members made joints beside J1 (99 springs), a torsion rig of 66
    readings."""
    case = gen.draw(11, rig="torsion")
    nodes = _eligible(json.loads(case.nominal.to_json()))
    members = Counter(n for e in json.loads(case.nominal.to_json())["elements"] for n in e["nodes"])
    three = [n for n in nodes if members[n] == 3][:10]
    return case, fj.with_joints(case.nominal, three)


def _scipy_map(m, rows, sigma_ln):
    """SciPy's minimum of the readings' chi2 plus the prior rows (ln k_nom - ln k)/sigma_ln (one
    sigma per spring), by finite differences through `fj.solve`; returns the objective there and
    the objective as a function of ln k."""
    from scipy.optimize import least_squares

    sizes = [len(v) for v in m.nominal_parameters()]
    dof_index = np.array([m.dof_index(row[1], row[3]) for row in rows])
    case_names = [c["name"] for c in json.loads(m.to_json())["load_cases"]]
    case_index = np.array([case_names.index(row[0]) for row in rows])
    y = np.array([row[4] for row in rows])
    s = np.array([row[5] for row in rows])
    x0 = np.log(np.concatenate([np.asarray(v, float) for v in m.nominal_parameters()]))
    split = np.cumsum(sizes)[:-1]

    def resid(x):
        U = fj.solve(m, np.split(np.exp(x), split))["displacements"]
        return np.concatenate([(y - U[dof_index, case_index]) / s, (x0 - x) / sigma_ln])

    ref = least_squares(resid, x0, method="trf", jac="2-point", diff_step=1e-7, xtol=1e-12, ftol=1e-12, gtol=1e-10)
    return ref, lambda x: float(np.sum(resid(x) ** 2))


def test_map_with_more_springs_than_readings_is_scipys_map():
    """Ten welded nodes made joints beside J1 (99 springs) on a torsion rig of 66 readings: without
    a prior a named error, with prior factor 2 the certified MAP estimate that SciPy finds too."""
    case, m = _ten_joints()
    p = sum(len(v) for v in m.nominal_parameters())
    rows = case.readings.rows
    assert p == 99 and len(rows) == 66 < p
    with pytest.raises(fj.MeasurementError, match="more readings than parameters"):
        fj.identify(m, case.readings)
    F = 2.0
    r = fj.identify(m, case.readings, prior={"factor": F})
    assert r["converged"] and r["stop_reason"] == "first-order", r["notes"]
    assert any("fixed-point step skipped" in n for n in r["notes"])
    assert 0 <= r["dof"] < len(rows)
    ref, objective_at = _scipy_map(m, rows, np.log(F))
    objective = float(np.sum(ref.fun**2))
    ours = objective_at(np.log(r["values"]))
    # The same minimum of the MAP objective (ours no higher), and the same point where the
    # posterior is narrow; a direction the posterior leaves wide may differ by a fraction of it.
    assert ours <= objective + 1e-3, (ours, objective)
    sd = np.asarray(r["std"], dtype=float) / np.asarray(r["values"])
    dx = np.abs(np.log(r["values"]) - ref.x)
    assert np.all(dx <= 0.05 * sd + 1e-3), float(np.max(dx / sd))


def test_own_prior_factors_among_many_joints_are_scipys_map():
    """The same 99 springs with own factors: J1's springs 1.5, a second joint's 3, a third's 1.2
    but for one of its springs at 4 (its own factor over its joint's), the other eight joints the
    default 2. The certified MAP estimate is SciPy's with each spring's sigma set by that rule,
    written here from the names (own name, else joint id, else the default); every posterior std
    is at most its prior sigma (the stacked information only adds to the prior's)."""
    case, m = _ten_joints()
    rows = case.readings.rows
    names = fj.identify(m, case.readings, prior={"factor": 2.0}, max_iterations=0)["names"]
    joints = list(dict.fromkeys(n.split(".", 1)[0] for n in names))
    assert len(joints) == 11
    one = next(n for n in names if n.startswith(joints[3] + "."))
    factors = {"J1": 1.5, joints[2]: 3.0, joints[3]: 1.2, one: 4.0}
    r = fj.identify(m, case.readings, prior={"factor": 2.0, "factors": factors})
    assert r["converged"] and r["stop_reason"] == "first-order", r["notes"]
    sig = np.log([factors.get(n, factors.get(n.split(".", 1)[0], 2.0)) for n in names])
    assert sorted(set(np.round(sig, 12))) == sorted(set(np.round(np.log([1.2, 1.5, 2.0, 3.0, 4.0]), 12)))
    ref, objective_at = _scipy_map(m, rows, sig)
    ours, objective = objective_at(np.log(r["values"])), float(np.sum(ref.fun**2))
    assert ours <= objective + 1e-3, (ours, objective)
    sd = np.asarray(r["std"], dtype=float) / np.asarray(r["values"])
    dx = np.abs(np.log(r["values"]) - ref.x)
    assert np.all(dx <= 0.05 * sd + 1e-3), float(np.max(dx / sd))
    # the posterior std of the springs the prior holds tightly is below their prior sigma
    assert np.all(sd <= sig * (1 + 1e-9))
