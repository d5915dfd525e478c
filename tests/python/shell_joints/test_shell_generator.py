"""Checks of the shell-joint truth generator (fast: coarse meshes only, < 60 s).

(i)   the all-beam OpenSees version equals flexjoint.solve of model.json with a rigid joint
      (joint removed: 1e-10; springs 1e12: 1e-6);
(ii)  mesh convergence: the shell tube reproduces the beam section (straight control), the
      stored convergence table of the generated data meets the threshold and was produced by
      this code (coarsest level recomputed);
(iii) the written files load with flexjoint and follow the stated sensor and sigma rules.

The data-set checks use $SHELL_DATA (default /work/shell-data) and are skipped when it is absent.
"""

import csv
import importlib.util
import json
import os
import sys

import flexjoint as fj
import numpy as np
import openseespy.opensees  # noqa: F401  (a missing peer fails loudly)
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))


def _load_generator():
    """This folder's generate.py under its own module name: tests/python/independent has a
    generate.py too, and a plain `import generate` would get whichever was imported first."""
    spec = importlib.util.spec_from_file_location("shell_joints_generate", os.path.join(HERE, "generate.py"))
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


g = _load_generator()

DATA = os.environ.get("SHELL_DATA", "/work/shell-data")
STRUCTS = g.structures()


def _fj_responses(struct, cases, k):
    """flexjoint.solve of model.json with every joint spring = k (k None: the joint removed,
    node 1 an ordinary rigid node)."""
    mj = g.model_json("x", struct, cases)
    if k is None:
        mj["joints"] = []
    else:
        mj["joints"][0]["parameters"] = [k] * len(mj["joints"][0]["parameters"])
    m = fj.Model.from_json(json.dumps(mj))
    U = fj.solve(m)["displacements"]
    rows = [m.dof_index(n, d) for n, d in g.sensor_labels(struct)]
    return U[rows]


# Springs of 1e12 N m/rad: their compliance is ~1e-7 of the members' and the solve keeps ~8
# digits. (1e14 loses accuracy to conditioning: 1.4e-6 on the cube corner; 1e16: 3e-4.)
@pytest.mark.parametrize("k, tol", [(None, 1e-10), (1e12, 1e-6)])
@pytest.mark.parametrize("name", list(STRUCTS))
def test_all_beam_opensees_equals_flexjoint_rigid(name, k, tol):
    struct = STRUCTS[name]
    cases = g.make_loads(struct, np.random.default_rng([7, 1]), 5, 500.0, 50.0)
    Gb, _, _ = g.unit_responses(struct, "beam")
    Y_ops = Gb @ g.load_matrix(struct, cases)
    Y_fj = _fj_responses(struct, cases, k)
    labels = g.sensor_labels(struct)
    for kind, msk in g._kinds(labels).items():
        err = np.abs(Y_ops[msk] - Y_fj[msk]).max() / np.abs(Y_fj[msk]).max()
        assert err < tol, (name, kind, err)


def test_straight_shell_tube_reproduces_beam_section():
    """Straight tube with a shell region |x| <= 0.15 m: the free-end flexibility (axial,
    shear+bending, torsion) equals the Timoshenko beam within 1 %; this checks A, I, J, As
    and the rigid-link coupling. Coarse meshes, n = 4 and 8."""
    tube = STRUCTS["knee"]["arms"][0]["tube"]
    ctl = g.straight_control(tube, 0.15, 0.6)
    Gb, _, _ = g.unit_responses(ctl, "beam")
    prev = None
    for n in (4, 8):
        G, _, _ = g.unit_responses(ctl, "shell", n)
        d = np.diag(G[-6:]) / np.diag(Gb[-6:]) - 1
        assert np.abs(d).max() < 0.01, (n, d)
        if prev is not None:
            assert np.linalg.norm(G - prev) / np.linalg.norm(G) < g.CONV_TOL
        prev = G


def test_shell_truth_is_reciprocal():
    """Maxwell: the free-end flexibility of the shell truth is symmetric, and differs from the
    rigid beam joint's. (Not necessarily more flexible in every direction: the corner box is
    stiffer than the centre-line beams it replaces in some directions.)"""
    struct = STRUCTS["cubecorner"]
    G, loaded, _ = g.unit_responses(struct, "shell", 4)
    Gb, _, _ = g.unit_responses(struct, "beam")
    labels = g.sensor_labels(struct)
    rows = [labels.index((n, g.DOFS[d])) for n, d in loaded]
    C, Cb = G[rows], Gb[rows]
    assert np.abs(C - C.T).max() < 1e-8 * np.abs(C).max()
    assert np.linalg.norm(C - Cb) > 0.1 * np.linalg.norm(Cb)


def _data_or_skip():
    if not os.path.exists(os.path.join(DATA, "convergence.json")):
        pytest.skip(f"no generated data in {DATA}")
    with open(os.path.join(DATA, "convergence.json")) as f:
        return json.load(f)


def test_data_mesh_convergence_below_threshold():
    conv = _data_or_skip()
    assert set(conv) == set(STRUCTS)
    for name, c in conv.items():
        crit = [row["criterion"] for row in c["table"]]
        assert crit[-1] < c["threshold"] <= 0.01, (name, crit)
        assert c["converged_level"] is not None
        with open(os.path.join(DATA, name, "truth.json")) as f:
            truth = json.load(f)
        assert truth["mesh_chosen"]["n_across"] == c["levels"][-1]


def test_data_coarsest_level_reproduces():
    """Recompute the coarsest mesh of the knee with the stored loads: same response norms."""
    conv = _data_or_skip()
    c = conv["knee"]
    n = c["levels"][0]
    with open(os.path.join(DATA, "knee", "model.json")) as f:
        cases = json.load(f)["load_cases"]
    struct = STRUCTS["knee"]
    G, _, _ = g.unit_responses(struct, "shell", n)
    Y = G @ g.load_matrix(struct, cases)
    for kind, msk in g._kinds(g.sensor_labels(struct)).items():
        ref = c["meshes"][str(n)]["response_norms"][kind]
        assert abs(np.linalg.norm(Y[msk]) - ref) <= 1e-9 * ref


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def _check_dir(d, struct):
    m = fj.load(os.path.join(d, "model.json"))
    exact = fj.read_csv(os.path.join(d, "exact.csv"))
    meas = fj.read_csv(os.path.join(d, "meas.csv"))
    assert exact is not None and meas is not None
    labels = g.sensor_labels(struct)
    assert len(m.case_names) >= 12
    assert 1 not in {n for n, _ in labels}  # never the joint node
    re, rm = _rows(os.path.join(d, "exact.csv")), _rows(os.path.join(d, "meas.csv"))
    assert len(re) == len(rm) == len(labels) * len(m.case_names)
    for kind_is_tr in (True, False):
        ye = np.array([float(r["value"]) for r in re if (r["dof"][0] == "u") == kind_is_tr])
        se = np.array([float(r["sigma"]) for r in re if (r["dof"][0] == "u") == kind_is_tr])
        floor = g.SIGMA_FLOOR_REL * np.abs(ye).max()
        np.testing.assert_allclose(se, np.maximum(g.NOISE * np.abs(ye), floor), rtol=1e-12)
    sm = np.array([float(r["sigma"]) for r in rm])
    assert np.array_equal(sm, np.array([float(r["sigma"]) for r in re]))
    z = (np.array([float(r["value"]) for r in rm]) - np.array([float(r["value"]) for r in re])) / sm
    assert 0.8 < z.std() < 1.2 and abs(z.mean()) < 0.2


def test_files_load_all_beam(tmp_path):
    g.generate(str(tmp_path), seed=3, all_beam=True, verbose=False)
    for name, struct in STRUCTS.items():
        _check_dir(str(tmp_path / name), struct)


def test_data_files_load():
    _data_or_skip()
    for name, struct in STRUCTS.items():
        _check_dir(os.path.join(DATA, name), struct)
