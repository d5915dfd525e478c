"""Translations read at a full joint's branch ends (issue 24 item 1; docs/joint-models.md, "The
paper's layout on a full joint"): the branch's arm is rigid, so its end at the centre moves as
u_b = u_far + a_b x theta_far. Checked here against that kinematics computed in NumPy from the
far node's solved displacements, and end to end: simulate and identify on the paper's layout
(every DOF at every branch end, loads there) of the cube's joint as a full joint."""

import json

import flexjoint as fj
import numpy as np
import pytest

DOFS = ["ux", "uy", "uz", "rx", "ry", "rz"]


def _cube_full(cases: int, seed: int) -> tuple[fj.Model, dict]:
    """The cube with loads at its joint's branch ends only, and its joint as a full joint."""
    d = json.loads(fj.example("cube").to_json())
    j = d["joints"][0]
    rng = np.random.default_rng(seed)
    d["load_cases"] = [
        {"name": f"c{c}", "loads": [
            {"node": j["node"], "branch": b, "dof": dof,
             "value": float(rng.uniform(-1, 1) * (10.0 if dof.startswith("r") else 100.0))}
            for b in j["branches"] for dof in DOFS]}
        for c in range(cases)]
    d["joints"][0]["zone"] = [0.02, 0.03, 0.015]
    return fj.with_joint_model(fj.Model.from_json(json.dumps(d)), "full"), d


def _far(d: dict, node: int, branch: int) -> int:
    e = next(e for e in d["elements"] if e["id"] == branch)
    return e["nodes"][1] if e["nodes"][0] == node else e["nodes"][0]


def test_a_branch_end_translation_is_the_far_node_moved_rigidly():
    model, d = _cube_full(3, 1)
    j = d["joints"][0]
    xyz = {n["id"]: np.array(n["xyz"]) for n in d["nodes"]}
    U = model.solve()["displacements"]
    labels = [(j["node"], b, dof) for b in j["branches"] for dof in DOFS[:3]]
    meas = fj.simulate(model, labels, noise=0.0)
    got = {(case, branch, dof): value for case, _, branch, dof, value, _ in meas.rows}
    case_names = [c["name"] for c in d["load_cases"]]
    for c, name in enumerate(case_names):
        for b in j["branches"]:
            far = _far(d, j["node"], b)
            u = np.array([U[model.dof_index(far, dof), c] for dof in DOFS[:3]])
            th = np.array([U[model.dof_index(far, dof), c] for dof in DOFS[3:]])
            want = u + np.cross(xyz[far] - xyz[j["node"]], th)
            for t, dof in enumerate(DOFS[:3]):
                assert got[(name, b, dof)] == pytest.approx(want[t], rel=1e-9, abs=1e-12 * np.abs(want).max())


@pytest.mark.parametrize("seed", [3, 4])
def test_the_paper_layout_alone_recovers_a_full_joint(seed, tmp_path):
    """Exact readings of every DOF at every branch end (through the readings CSV), nothing else:
    the fit from the nominal region recovers the truth (every entry halved). With 5 % noise the
    cube's region has directions the readings cannot tell from rigid at any layout (the far
    nodes' DOFs as well): identify names them (IdentifiabilityError), as it does without
    branch-end translations."""
    model, d = _cube_full(20, seed)
    truth = 0.5 * np.asarray(model.nominal_parameters()[0])
    labels = [(d["joints"][0]["node"], b, dof) for b in d["joints"][0]["branches"] for dof in DOFS]
    meas = fj.simulate(model, labels, parameters=[truth], noise=0.0)
    path = tmp_path / "m.csv"
    fj.write_csv(meas, str(path))
    back = fj.read_csv(str(path))
    assert sum(1 for r in back.rows if r[2] is not None and not r[3].startswith("r")) == 9 * 20
    est = fj.identify(model, back)
    assert est["converged"], est["notes"]
    assert est["chi2"] / est["dof"] < 1e-12
    scale = np.sqrt(np.abs(np.outer(np.diag(_full(truth)), np.diag(_full(truth)))))
    err = np.abs(_full(np.asarray(est["values"])) - _full(truth)) / scale
    assert err.max() < 1e-6, err.max()


def _full(k: np.ndarray) -> np.ndarray:
    """The symmetric matrix of an upper-triangle parameter vector (row by row)."""
    m = int((np.sqrt(8 * k.size + 1) - 1) / 2)
    K = np.zeros((m, m))
    K[np.triu_indices(m)] = k
    return K + np.triu(K, 1).T
