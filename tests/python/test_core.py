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


# --- an independent NumPy frame solver, written from the textbook (Przemieniecki, "Theory of
# Matrix Structural Analysis", 3-D Euler-Bernoulli beam element) and docs/model-format.md (axes,
# DOF order, joint DOFs), not from src/. The tests compare flexjoint's displacements with it.

E_, G_, A_, IY, IZ, J_ = 2.0e11, 8.0e10, 4.0e-4, 2.0e-8, 1.0e-8, 0.4e-8  # Iy != Iz: axis mix-ups show


def _local_stiffness(L):
    """12x12 element stiffness in local axes, DOFs [u v w tx ty tz] at end 1, then end 2."""
    k = np.zeros((12, 12))
    a, t = E_ * A_ / L, G_ * J_ / L
    for i, j, v in [(0, 0, a), (6, 6, a), (0, 6, -a), (3, 3, t), (9, 9, t), (3, 9, -t)]:
        k[i, j] = k[j, i] = v
    # bending in the local x-y plane (v, tz), about local z: I = Iz
    bz = E_ * IZ
    for i, j, v in [(1, 1, 12 * bz / L**3), (1, 5, 6 * bz / L**2), (1, 7, -12 * bz / L**3), (1, 11, 6 * bz / L**2),
                    (5, 5, 4 * bz / L), (5, 7, -6 * bz / L**2), (5, 11, 2 * bz / L),
                    (7, 7, 12 * bz / L**3), (7, 11, -6 * bz / L**2), (11, 11, 4 * bz / L)]:
        k[i, j] = k[j, i] = v
    # bending in the local x-z plane (w, ty), about local y: I = Iy (signs: ty = -dw/dx)
    by = E_ * IY
    for i, j, v in [(2, 2, 12 * by / L**3), (2, 4, -6 * by / L**2), (2, 8, -12 * by / L**3), (2, 10, -6 * by / L**2),
                    (4, 4, 4 * by / L), (4, 8, 6 * by / L**2), (4, 10, 2 * by / L),
                    (8, 8, 12 * by / L**3), (8, 10, 6 * by / L**2), (10, 10, 4 * by / L)]:
        k[i, j] = k[j, i] = v
    return k


def _rotation(x1, x2, vecxz):
    ex = (x2 - x1) / np.linalg.norm(x2 - x1)
    if vecxz is None:
        vecxz = np.array([1.0, 0, 0]) if abs(ex[2]) > 1 - 1e-9 else np.array([0, 0, 1.0])
    ey = np.cross(vecxz, ex)
    ey /= np.linalg.norm(ey)
    return np.array([ex, ey, np.cross(ex, ey)])  # rows: local axes in global components


def _numpy_solve(nodes, elements, fixed, joint, loads):
    """Displacements {(node, branch, dof): value} of a frame. ``nodes`` {id: xyz}; ``elements``
    [(id, n1, n2, vecxz)]; ``fixed`` {node: dofs}; ``joint`` None or (node, [branch element
    ids], [kx12, ky12, kz12, kx23, ...] in the pair order of docs/model-format.md); ``loads``
    [(node, branch, dof, value)]. DOFs: 6 per node; at the joint node 3 translations and 3
    rotations per branch."""
    names = ["ux", "uy", "uz", "rx", "ry", "rz"]
    index = {}
    for n in nodes:
        for d in names[:3]:
            index[(n, None, d)] = len(index)
        for b in (joint[1] if joint and joint[0] == n else [None]):
            for d in names[3:]:
                index[(n, b, d)] = len(index)
    K = np.zeros((len(index), len(index)))
    for eid, n1, n2, vecxz in elements:
        x1, x2 = np.array(nodes[n1], float), np.array(nodes[n2], float)
        R = _rotation(x1, x2, None if vecxz is None else np.array(vecxz, float))
        T = np.kron(np.eye(4), R)
        ke = T.T @ _local_stiffness(np.linalg.norm(x2 - x1)) @ T
        dofs = []
        for n in (n1, n2):
            b = eid if joint and joint[0] == n else None
            dofs += [index[(n, None, d)] for d in names[:3]] + [index[(n, b, d)] for d in names[3:]]
        K[np.ix_(dofs, dofs)] += ke
    if joint:
        n, br, k = joint
        pairs = [(i, (i + 1) % len(br)) for i in range(len(br))] if len(br) > 2 else [(0, 1)]
        for p, (a, b) in enumerate(pairs):
            for c, d in enumerate(names[3:]):
                i, j, kk = index[(n, br[a], d)], index[(n, br[b], d)], k[3 * p + c]
                K[i, i] += kk
                K[j, j] += kk
                K[i, j] -= kk
                K[j, i] -= kk
    F = np.zeros(len(index))
    for n, b, d, v in loads:
        F[index[(n, b if d in names[3:] else None, d)]] += v
    free = [i for key, i in index.items() if key[2] not in fixed.get(key[0], ())]
    U = np.zeros(len(index))
    U[free] = np.linalg.solve(K[np.ix_(free, free)], F[free])
    return {key: U[i] for key, i in index.items()}


def _model(nodes, elements, fixed, joint, loads):
    d = {
        "format": "flexjoint.model/1",
        "nodes": [{"id": n, "xyz": list(map(float, x))} for n, x in nodes.items()],
        "sections": [{"id": "s", "E": E_, "G": G_, "A": A_, "Iy": IY, "Iz": IZ, "J": J_}],
        "elements": [{"id": e, "nodes": [a, b], "section": "s", **({"orientation": v} if v else {})}
                     for e, a, b, v in elements],
        "supports": [{"node": n, "fixed": list(f)} for n, f in fixed.items()],
        "load_cases": [{"name": "c1", "loads": [{"node": n, **({"branch": b} if b is not None else {}), "dof": d,
                                                 "value": v} for n, b, d, v in loads]}],
    }
    if joint:
        d["joints"] = [{"id": "J", "node": joint[0], "branches": joint[1], "model": "uncoupled",
                        "parameters": list(joint[2])}]
    return fj.Model.from_json(json.dumps(d))


ALL = ("ux", "uy", "uz", "rx", "ry", "rz")
# A 3-D frame: two columns, a skewed beam with an explicit vecxz, and a cantilever; node 3 is
# where three members meet (the joint in the jointed variant).
NODES = {1: (0, 0, 0), 2: (0, 0, 1.2), 3: (0.8, 0.3, 1.2), 4: (0.8, 1.1, 1.0), 5: (0.8, 1.1, 0), 6: (1.5, 0.3, 1.4)}
ELEMENTS = [(10, 1, 2, None), (11, 2, 3, [0.3, 0.0, 1.0]), (12, 3, 4, None), (13, 4, 5, None), (14, 3, 6, [0.0, 1.0, 1.0])]
FIXED = {1: ALL, 5: ("ux", "uy", "uz")}
JOINT = (3, [11, 12, 14], [3e4, 5e4, 2e4, 7e4, 1e4, 4e4, 6e4, 9e4, 8e3])


@pytest.mark.parametrize("jointed", [False, True], ids=["rigid node", "flexible joint"])
def test_solve_matches_an_independent_numpy_assembly(jointed):
    """flexjoint's displacements at every DOF equal a NumPy assembly of textbook 12x12
    Euler-Bernoulli elements and np.linalg.solve, for a 3-D frame with and without a 3-branch
    joint (forces everywhere, moments on each branch end). Tolerance 1e-9 of the largest
    displacement (both are direct solves of a system with condition number ~1e7)."""
    joint = JOINT if jointed else None
    loads = [(6, None, "uz", -120.0), (6, None, "uy", 40.0), (4, None, "ux", 75.0), (2, None, "uy", -30.0),
             (3, 11 if jointed else None, "rx", 8.0), (3, 12 if jointed else None, "ry", -5.0),
             (3, 14 if jointed else None, "rz", 3.0)]
    ref = _numpy_solve(NODES, ELEMENTS, FIXED, joint, loads)
    m = _model(NODES, ELEMENTS, FIXED, joint, loads)
    U = fj.solve(m)["displacements"][:, 0]
    scale = max(abs(v) for v in ref.values())
    assert scale > 1e-4  # the loads move the frame
    assert len(ref) == m.n_dofs
    for (n, b, d), v in ref.items():
        assert U[m.dof_index(n, d, b)] == pytest.approx(v, abs=1e-9 * scale), (n, b, d)
    # and the strain energy, 1/2 F.U with the NumPy displacements
    work = 0.5 * sum(v * ref[(n, b if d in ALL[3:] else None, d)] for n, b, d, v in loads)
    assert fj.solve(m)["total_energy"][0] == pytest.approx(work, rel=1e-9)


def test_joint_springs_against_the_cantilever_closed_form():
    """A straight cantilever of two members (a + b) along x, clamped at node 1, with a 2-branch
    joint between them at x = a: a tip force P adds the spring's rotation P b / k to the beam's
    P L^3 / (3 E I), i.e. a tip deflection P L^3/(3 E I) + P b^2 / k; a tip torque T twists by
    T L / (G J) + T / k_x. Each plane is its own spring: uz uses I = Iy and k_y, uy uses Iz
    and k_z."""
    a, b = 0.7, 0.5
    L = a + b
    nodes = {1: (0, 0, 0), 2: (a, 0, 0), 3: (L, 0, 0)}
    elements = [(1, 1, 2, None), (2, 2, 3, None)]
    kx, ky, kz = 3.0e3, 5.0e3, 2.0e3
    P, T = 50.0, 4.0
    loads = [(3, None, "uz", -P), (3, None, "uy", P), (3, None, "rx", T)]
    m = _model(nodes, elements, {1: ALL}, (2, [1, 2], [kx, ky, kz]), loads)
    U = fj.solve(m)["displacements"][:, 0]
    assert U[m.dof_index(3, "uz")] == pytest.approx(-(P * L**3 / (3 * E_ * IY) + P * b**2 / ky), rel=1e-10)
    assert U[m.dof_index(3, "uy")] == pytest.approx(P * L**3 / (3 * E_ * IZ) + P * b**2 / kz, rel=1e-10)
    assert U[m.dof_index(3, "rx")] == pytest.approx(T * L / (G_ * J_) + T / kx, rel=1e-10)
    # the spring's share is not negligible: without it the closed form would fail
    assert P * b**2 / ky > 0.1 * P * L**3 / (3 * E_ * IY)
    # the joint's relative rotation about y is the joint moment over k_y: P b / k_y
    dth = U[m.dof_index(2, "ry", 2)] - U[m.dof_index(2, "ry", 1)]
    assert dth == pytest.approx(P * b / ky, rel=1e-10)


def test_energies_and_reactions_of_a_solve():
    """Energies add up (elements + joint = total) and the reactions balance the applied forces."""
    m = fj.example("cube")
    sol = fj.solve(m)
    F = m.loads()
    parts = sol["element_energy"].sum(axis=0) + sol["joint_energy"].sum(axis=0)
    assert np.allclose(parts, sol["total_energy"], rtol=1e-9)
    labels = m.dof_labels()
    for name in ["ux", "uy", "uz"]:
        rows = [g for g, lab in enumerate(labels) if lab[2] == name]
        assert abs(F[rows].sum(axis=0) + sol["reactions"][rows].sum(axis=0)).max() < 1e-9 * abs(F).max()


def test_joint_G_reassemble_K_J():
    """K_J = sum k_i G_i against the uncoupled model's definition (docs/model-format.md):
    spring k_cab couples rotation component c of branches a and b, pairs 12, 23, 31."""
    m = fj.example("cube")
    G = m.joint_G(0)
    k = np.linspace(1e3, 9e3, 9)
    assert G.shape == (9, 9, 9)
    KJ = np.zeros((9, 9))
    for p, (a, b) in enumerate([(0, 1), (1, 2), (2, 0)]):
        for c in range(3):
            i, j = 3 * a + c, 3 * b + c
            KJ[np.ix_([i, j], [i, j])] += k[3 * p + c] * np.array([[1, -1], [-1, 1]])
    assert np.allclose(np.tensordot(k, G, axes=1), KJ, rtol=0, atol=1e-12 * k.max())
    assert np.allclose(m.joint_stiffness(0, k), KJ, rtol=0, atol=1e-12 * k.max())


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
    assert set(info["joints"][0]) == {"id", "node", "branches", "model", "parameters", "names"}
    assert info == fj.info(fj.example("car"))  # the same document as the Python call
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
