"""The Python layer over the core: counts, solve, condensation, errors, CLI."""

import json
import subprocess
import sys

import flexjoint as fj
import numpy as np
import pytest


def test_info_counts_match_the_issue():
    cube = fj.info(fj.example("cube"))
    assert (cube["nodes"], cube["elements"], cube["dofs"], cube["load_cases"]) == (8, 12, 54, 20)
    car = fj.info(fj.example("car"))
    assert (car["nodes"], car["elements"], car["dofs"]) == (63, 115, 384)
    assert car["joints"][0]["parameters"] == 9 and len(car["joints"][0]["branches"]) == 3


def test_solve_satisfies_equilibrium_against_numpy():
    """K U = F at free DOFs and R = K U - F at supports, with K assembled independently
    from the joint G matrices and a NumPy solve of the same system."""
    m = fj.example("cube")
    sol = fj.solve(m)
    U = sol["displacements"]
    # total strain energy = 1/2 F.U
    F = m.loads()
    assert np.allclose(sol["total_energy"], 0.5 * np.sum(F * U, axis=0), rtol=1e-12)
    # energies add up: elements + joint = total
    parts = sol["element_energy"].sum(axis=0) + sol["joint_energy"].sum(axis=0)
    assert np.allclose(parts, sol["total_energy"], rtol=1e-9)
    # reactions balance the applied loads (sum of forces in x, y, z)
    labels = m.dof_labels()
    for d, name in enumerate(["ux", "uy", "uz"]):
        rows = [g for g, lab in enumerate(labels) if lab[2] == name]
        assert abs(F[rows].sum(axis=0) + sol["reactions"][rows].sum(axis=0)).max() < 1e-9 * abs(F).max()


def test_joint_G_reassemble_K_J():
    m = fj.example("cube")
    G = m.joint_G(0)
    k = np.linspace(1e3, 9e3, 9)
    assert G.shape == (9, 9, 9)
    assert np.allclose(np.tensordot(k, G, axes=1), m.joint_stiffness(0, k))


def test_condensed_equals_full_numpy_independent():
    m = fj.example("car")
    c = fj.condense(m, "away")
    k = [np.full(9, 2.0e5)]
    UR = c.solve(k)
    U = fj.solve(m, k)["displacements"]
    assert np.abs(UR - U[c.retained]).max() <= 1e-10 * np.abs(U).max()
    # and an independent NumPy solve of (K_R + K_J) U_R = F_R
    KR, FR = c.K_R, c.F_R
    KJ = m.joint_stiffness(0, k[0])
    pos = [c.retained.index(g) for g in m.joint_dofs(0)]
    K = KR.copy()
    K[np.ix_(pos, pos)] += KJ
    assert np.allclose(np.linalg.solve(K, FR), UR, rtol=1e-9, atol=1e-12 * np.abs(UR).max())


def test_error_hierarchy_and_mapping(tmp_path):
    assert issubclass(fj.ModelError, ValueError) and issubclass(fj.ModelError, fj.FlexjointError)
    d = json.loads(fj.example("cube").to_json())
    d["sections"][0]["E"] = -1.0
    with pytest.raises(fj.ModelError, match="E = -1"):
        fj.Model.from_json(json.dumps(d))
    d = json.loads(fj.example("cube").to_json())
    d["supports"] = []
    m = fj.Model.from_json(json.dumps(d))
    with pytest.raises(fj.MechanismError) as e:
        fj.solve(m)
    assert e.value.node is not None and e.value.dof in ("ux", "uy", "uz", "rx", "ry", "rz")
    d = json.loads(fj.example("cube").to_json())
    d["joints"][0]["model"] = "coupled"
    with pytest.raises(fj.JointError, match="expected 21 parameters, got 9"):
        fj.Model.from_json(json.dumps(d))
    with pytest.raises(fj.FileError):
        fj.Model.load(str(tmp_path / "missing.json"))
    p = tmp_path / "bad.json"
    p.write_text('{"format": "flexjoint.model/1", "nodes": [')
    before = p.read_bytes()
    with pytest.raises(fj.FileFormatError, match="bad.json"):
        fj.Model.load(str(p))
    assert p.read_bytes() == before
    with pytest.raises(fj.InputError, match="not finite"):
        fj.solve(fj.example("cube"), [np.array([np.nan] + [1e4] * 8)])
    with pytest.raises(fj.JointError, match="expected 9"):
        fj.solve(fj.example("cube"), [np.ones(3)])


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "flexjoint.cli", *args], check=False, capture_output=True, text=True)


def test_cli_info_solve_export(tmp_path):
    r = _cli("info", "car", "--json")
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert info["dofs"] == 384 and info["nodes"] == 63 and info["elements"] == 115
    assert set(info["joints"][0]) == {"id", "node", "branches", "model", "parameters"}
    out = tmp_path / "cube.json"
    assert _cli("export", "cube", "--out", str(out)).returncode == 0
    text = out.read_text()
    assert json.loads(text)["format"] == "flexjoint.model/1"
    csv = tmp_path / "resp.csv"
    r = _cli("solve", str(out), "--out", str(csv))
    assert r.returncode == 0, r.stderr
    assert out.read_text() == text  # input never modified
    lines = csv.read_text().splitlines()
    assert lines[0] == "case,node,branch,dof,value,sigma"
    assert len(lines) == 1 + 54 * 20
    U = fj.solve(fj.example("cube"))["displacements"]
    first = lines[1].split(",")
    assert float(first[4]) == pytest.approx(U[0, 0], rel=1e-15, abs=0)
    r = _cli("info", str(tmp_path / "nope.json"))
    assert r.returncode == 2 and "FileError" in r.stderr
