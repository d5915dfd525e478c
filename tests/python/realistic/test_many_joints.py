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


def test_map_with_more_springs_than_readings_is_scipys_map():
    """Ten welded nodes made joints beside J1 (99 springs) on a torsion rig of 66 readings: without
    a prior a named error, with prior factor 2 the certified MAP estimate that SciPy finds too."""
    from scipy.optimize import least_squares

    case = gen.draw(11, rig="torsion")
    nodes = _eligible(json.loads(case.nominal.to_json()))
    members = Counter(n for e in json.loads(case.nominal.to_json())["elements"] for n in e["nodes"])
    three = [n for n in nodes if members[n] == 3][:10]
    m = fj.with_joints(case.nominal, three)
    sizes = [len(v) for v in m.nominal_parameters()]
    p = sum(sizes)
    rows = case.readings.rows
    assert p == 99 and len(rows) == 66 < p
    with pytest.raises(fj.MeasurementError, match="more readings than parameters"):
        fj.identify(m, case.readings)
    F = 2.0
    r = fj.identify(m, case.readings, prior={"factor": F})
    assert r["converged"] and r["stop_reason"] == "first-order", r["notes"]
    assert any("fixed-point step skipped" in n for n in r["notes"])
    assert 0 <= r["dof"] < len(rows)

    dof_index = np.array([m.dof_index(row[1], row[3]) for row in rows])
    case_names = [c["name"] for c in json.loads(m.to_json())["load_cases"]]
    case_index = np.array([case_names.index(row[0]) for row in rows])
    y = np.array([row[4] for row in rows])
    s = np.array([row[5] for row in rows])
    x0 = np.log(np.concatenate([np.asarray(v, float) for v in m.nominal_parameters()]))
    split = np.cumsum(sizes)[:-1]

    def resid(x):
        U = fj.solve(m, np.split(np.exp(x), split))["displacements"]
        return np.concatenate([(y - U[dof_index, case_index]) / s, (x0 - x) / np.log(F)])

    ref = least_squares(resid, x0, method="trf", jac="2-point", diff_step=1e-7, xtol=1e-12, ftol=1e-12, gtol=1e-10)
    objective = float(np.sum(ref.fun**2))
    ours = float(np.sum(resid(np.log(r["values"])) ** 2))
    # The same minimum of the MAP objective (ours no higher), and the same point where the
    # posterior is narrow; a direction the posterior leaves wide may differ by a fraction of it.
    assert ours <= objective + 1e-3, (ours, objective)
    sd = np.asarray(r["std"], dtype=float) / np.asarray(r["values"])
    dx = np.abs(np.log(r["values"]) - ref.x)
    assert np.all(dx <= 0.05 * sd + 1e-3), float(np.max(dx / sd))
