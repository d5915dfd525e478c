"""Simulated tests (section V; src/simulate/): the paper's relative noise, exact readings,
the floor, load layouts, and averaged branch-end rotations checked against an independent
finite-element model whose member is subdivided at the stations."""

import json
import subprocess
import sys

import flexjoint as fj
import numpy as np
import pytest
from flexjoint import errors as E

CUBE = fj.example("cube")


def test_sigma_is_five_percent_of_each_reading():
    m = fj.simulate(CUBE, "joint", noise=0.05, seed=3, cases=4, reference=False)
    sig = np.array([r[5] for r in m.rows])
    assert sig == pytest.approx(0.05 * np.abs(m.exact), rel=1e-14)
    z = (np.array([r[4] for r in m.rows]) - m.exact) / sig
    assert 0.7 < z.std() < 1.3  # 48 draws


def test_noise_zero_gives_exact_readings_weighted_at_five_percent(tmp_path):
    out = tmp_path / "exact.csv"
    subprocess.run([sys.executable, "-m", "flexjoint.cli", "simulate", "cube", "--noise", "0", "--cases", "2",
                    "--out", str(out)], check=True, capture_output=True)
    meas = fj.read_csv(str(out))
    U = CUBE.solve()["displacements"]
    for case, node, branch, dof, value, sigma in meas.rows:
        exact = U[CUBE.dof_index(node, dof, branch), CUBE.case_names.index(case)]
        assert value == pytest.approx(exact, rel=1e-12, abs=1e-300)
    direct = [r[5] for r in fj.simulate(CUBE, "joint", noise=0, cases=2, reference=False).rows]
    assert direct == pytest.approx([0.05 * abs(r[4]) for r in fj.simulate(CUBE, "joint", noise=0, cases=2,
                                                                          reference=False).rows])


def test_a_zero_reading_needs_a_floor():
    doc = json.loads(CUBE.to_json())
    for load in doc["load_cases"][1]["loads"]:
        load["value"] = 0.0
    m = fj.Model.from_json(json.dumps(doc))
    with pytest.raises(E.MeasurementError, match="case02.*sigma would be 0"):
        fj.simulate(m, "joint", cases=3)
    meas = fj.simulate(m, "joint", cases=3, floor=(1e-9, 1e-8), reference=False)
    zero = [r for r in meas.rows if r[0] == "case02"]
    assert all(r[5] == (1e-8 if r[3].startswith("r") else 1e-9) for r in zero)


def test_load_layouts_put_the_loads_where_they_say():
    for layout, nodes in (("at_joint", {7}), ("away", {6, 8, 3}), ("both", {7, 6, 8, 3})):
        doc = json.loads(CUBE.with_load_layout(layout, cases=3, seed=5).to_json())
        loads = [ld for c in doc["load_cases"] for ld in c["loads"]]
        assert {ld["node"] for ld in loads} == nodes, layout
        branch_moments = [ld for ld in loads if ld.get("branch") is not None]
        assert bool(branch_moments) == (layout != "away")
        assert all(ld["dof"].startswith("r") for ld in branch_moments)
    with pytest.raises(E.InputError, match="layout 'far'"):
        CUBE.with_load_layout("far")


def _subdivided_cube(stations: int, spacing: float):
    """The cube with branch member 6 (nodes 6-7, x from 0.2 to 0, y = 0.2, z = 0.2) split at the
    stations, so that the rotations there are FE nodal results, not interpolations."""
    doc = json.loads(CUBE.to_json())
    e6 = next(e for e in doc["elements"] if e["id"] == 6)
    ids = [7] + [900 + j for j in range(1, stations)]
    p7 = next(n["xyz"] for n in doc["nodes"] if n["id"] == 7)
    p6 = next(n["xyz"] for n in doc["nodes"] if n["id"] == 6)
    d = np.subtract(p6, p7) / np.linalg.norm(np.subtract(p6, p7))
    for j in range(1, stations):
        doc["nodes"].append({"id": 900 + j, "xyz": list(np.add(p7, j * spacing * d))})
    chain = ids + [6]
    e6["nodes"] = [chain[1], 7] if e6["nodes"][1] == 7 else [7, chain[1]]
    for j in range(1, len(chain) - 1):
        doc["elements"].append({**e6, "id": 800 + j, "nodes": [chain[j], chain[j + 1]]})
    return fj.Model.from_json(json.dumps(doc)), ids


def test_averaged_rotations_equal_the_mean_of_a_subdivided_members_nodal_rotations():
    n, h = 4, 0.01
    fine, ids = _subdivided_cube(n, h)
    U = fine.solve()["displacements"]
    labels = [(7, 6, d) for d in ("rx", "ry", "rz")]
    sim = fj.simulate(CUBE, labels, noise=0, cases=5, reference=False, averaging=(n, h))
    for (case, node, branch, dof, value, sigma), exact in zip(sim.rows, sim.exact):
        c = CUBE.case_names.index(case)
        nodal = [U[fine.dof_index(7, dof, 6), c]] + [U[fine.dof_index(i, dof), c] for i in ids[1:]]
        assert exact == pytest.approx(np.mean(nodal), rel=1e-9, abs=1e-15)
        assert value == exact
    with pytest.raises(E.InputError, match="averaged rotations along element 6"):
        fj.simulate(CUBE, labels, averaging=(30, 0.01))
