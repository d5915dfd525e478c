"""Checks of the paper-layout shell-joint truth generator (fast: coarse meshes, one small
structure; < 60 s).

(i)   peer check: the all-beam OpenSees truth equals flexjoint.solve of the written beam models
      (both variants, rigid joint and the control's springs; 1e-6 relative, observed ~1e-12);
(ii)  the shell truth: reciprocity (Maxwell) and global equilibrium of the reactions, the
      joint readings' definitions, the spot-welded region softer than the continuous seam;
(iii) the written files: load in flexjoint, rows, sigma rule, noise, manifest and truth.json;
      the control cases' exact readings reproduced by flexjoint from model.json (none,
      load_scale, member stiffness).

The data-set checks use $SHELL_PAPER_DATA (default /work/shell-paper-data) and are skipped when
it is absent.
"""

import csv
import importlib.util
import json
import os
import sys

import flexjoint as fj
import numpy as np
import openseespy.opensees as ops
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))


def _load_generator():
    """This folder's generate.py under its own module name (other folders have a generate.py)."""
    spec = importlib.util.spec_from_file_location("shell_paper_generate", os.path.join(HERE, "generate.py"))
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


g = _load_generator()
DATA = os.environ.get("SHELL_PAPER_DATA", "/work/shell-paper-data")
STRUCTS = g.all_structures()


def _fj_readings(S, variant, F, labels, springs=None, section_scale=None):
    """flexjoint.solve of the beam model at the reading labels; springs None: joint removed
    (rigid node); section_scale (element, factor): that element's E, G scaled."""
    loaded = g.loaded_dofs(S)
    mj = g.model_json(S, "x", variant, g.cases_json(loaded, F))
    if springs is None:
        mj["joints"], mj["sensors"] = [], {}
    else:
        mj["joints"][0]["parameters"] = [float(v) for v in springs]
    if section_scale is not None:
        eid, f = section_scale
        el = next(e for e in mj["elements"] if e["id"] == eid)
        sec = dict(next(s for s in mj["sections"] if s["id"] == el["section"]))
        sec.update(id=sec["id"] + "-scaled", E=f * sec["E"], G=f * sec["G"])
        mj["sections"].append(sec)
        el["section"] = sec["id"]
    m = fj.Model.from_json(json.dumps(mj))
    U = fj.solve(m)["displacements"]
    rows = []
    for lab in labels:
        lj = g.label_json(lab, variant, S)
        br = lj.get("branch") if springs is not None else None
        rows.append(m.dof_index(lj["node"], lj["dof"], br))
    return U[rows]


def _rel(a, b):
    return float(np.abs(a - b).max() / np.abs(b).max())


@pytest.mark.parametrize("name", list(STRUCTS))
def test_all_beam_opensees_equals_flexjoint(name):
    S = STRUCTS[name]
    si = g.STRUCTURE_ORDER.index(name)
    _, F = g.make_cases(S, np.random.default_rng([7, si]), 4)
    labels = g.layouts(S)["paper_away"] + g.layouts(S)["rig"]
    ks = g.true_springs(S, 7, si)
    Rb = g.unit_responses(S, "beam")
    Rs = g.unit_responses(S, "beam", springs=ks)
    Re = g.unit_responses(S, "beam", springs=ks, e_scale=(S["E_member"], g.E_FACTOR))
    for variant in ("iface", "coarse"):
        assert _rel(g.readings_matrix(S, Rb, labels) @ F, _fj_readings(S, variant, F, labels)) < 1e-6
        assert _rel(g.readings_matrix(S, Rs, labels) @ F, _fj_readings(S, variant, F, labels, ks)) < 1e-6
        assert _rel(g.readings_matrix(S, Re, labels) @ F,
                    _fj_readings(S, variant, F, labels, ks, (S["E_member"], g.E_FACTOR))) < 1e-6


def test_shell_truth_reciprocal_and_in_equilibrium():
    """Cube, n = 4: the flexibility at the loaded DOFs is symmetric (Maxwell), and the support
    reaction balances the applied loads (forces and moments about the origin)."""
    S = STRUCTS["cube"]
    R = g.unit_responses(S, "shell", 4)
    labels = [(n, None, g.DOFS[d]) for n, d in R["loaded"]]
    C = g.readings_matrix(S, R, labels)
    assert np.abs(C - C.T).max() < 1e-8 * np.abs(C).max()
    # equilibrium of one random load case
    g.build(S, "shell", 4)
    loaded, F = g.make_cases(S, np.random.default_rng(3), 1)
    ops.constraints("Transformation")
    ops.numberer("RCM")
    ops.system("SparseGEN")
    ops.algorithm("Linear")
    ops.integrator("LoadControl", 1.0)
    ops.analysis("Static")
    ops.timeSeries("Constant", 1)
    ops.pattern("Plain", 1, 1)
    tot = np.zeros(6)
    for (n, d), v in zip(loaded, F[:, 0]):
        f = [0.0] * 6
        f[d] = v
        ops.load(n, *f)
        x = np.array(S["nodes"][n], float)
        tot[:3] += f[:3]
        tot[3:] += np.array(f[3:]) + np.cross(x, f[:3])
    assert ops.analyze(1) == 0
    ops.reactions()
    r = np.array(ops.nodeReaction(1))  # node 1 at the origin, the only support
    ops.wipe()
    assert np.abs(tot + r).max() < 1e-8 * np.abs(tot).max()


def test_joint_readings_definition():
    """In the shell truth, a joint label reads the interface master of its branch: rotation =
    the master's, translation = the master's carried rigidly to the joint centre."""
    S = STRUCTS["cube"]
    R = g.unit_responses(S, "shell", 2)
    P = np.array(S["nodes"][S["joint"]["node"]])
    for b in g.branch_info(S):
        lab = [(S["joint"]["node"], b["member"], d) for d in g.DOFS]
        Y = g.readings_matrix(S, R, lab)
        raw = g.readings_matrix(S, R, [(b["iface"], None, d) for d in g.DOFS])
        np.testing.assert_array_equal(Y[3:], raw[3:])
        arm = P - b["X_iface"]
        np.testing.assert_allclose(Y[:3], raw[:3] + np.cross(raw[3:].T, arm).T, rtol=0, atol=1e-20)
        assert abs(np.linalg.norm(arm) - b["Ls"]) < 1e-12


def test_spot_welded_car_region_connected_and_reciprocal():
    """The car's spot-welded region (coarse mesh): the pillar is held by the spot ties only, and
    is held (no mechanism: finite, symmetric flexibility at the loaded ends), and more flexible
    overall than the rigid beam joint."""
    S = g.all_structures(["car"])["car"]
    spot = g.unit_responses(S, "shell", 2)
    lab = [(n, None, g.DOFS[d]) for n, d in spot["loaded"]]
    Cs = g.readings_matrix(S, spot, lab)
    Rb = g.unit_responses(S, "beam")
    Cb = g.readings_matrix(S, Rb, lab)
    assert np.all(np.isfinite(Cs))
    assert np.trace(Cs) > np.trace(Cb)
    assert np.abs(Cs - Cs.T).max() < 1e-7 * np.abs(Cs).max()


@pytest.mark.parametrize("tube", ["cube", "car"])
def test_straight_shell_tube_reproduces_beam_section(tube):
    """A straight tube with a shell region |x| <= 0.15 m (the cube's square tube, the car's
    rectangular one): the free-end flexibility (axial, two shear+bending, torsion, two bending)
    equals the Timoshenko beam's within 1 % at n = 4 (torsion of the rectangular tube: 1.5 %,
    observed -1.09 %: the rigid links stop its warping); this checks A, Iy, Iz, J (Bredt), the
    shear areas and the rigid-link coupling."""
    S0 = g.all_structures([tube])[tube]
    S = g.straight_control(S0["sections"][0])
    Rs = g.unit_responses(S, "shell", 4)
    Rb = g.unit_responses(S, "beam")
    lab = [(3, None, d) for d in g.DOFS]
    d = np.diag(g.readings_matrix(S, Rs, lab)) / np.diag(g.readings_matrix(S, Rb, lab)) - 1
    tol = np.full(6, 0.01)
    tol[3] = 0.015 if tube == "car" else 0.01
    assert np.all(np.abs(d) < tol), d


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def _check_case(d, S, variant, layout):
    m = fj.load(os.path.join(d, "model.json"))
    for f in ("exact.csv", "meas.csv", "meas_1pct.csv"):
        assert fj.read_csv(os.path.join(d, f)) is not None
    labels = g.layouts(S)[layout]
    re = _rows(os.path.join(d, "exact.csv"))
    assert len(re) == len(labels) * len(m.case_names)
    ye = np.array([float(r["value"]) for r in re])
    se = np.array([float(r["sigma"]) for r in re])
    tr = np.array([r["dof"][0] == "u" for r in re])
    for msk in (tr, ~tr):
        if msk.any():
            floor = g.SIGMA_FLOOR_REL * np.abs(ye[msk]).max()
            np.testing.assert_allclose(se[msk], np.maximum(g.NOISE * np.abs(ye[msk]), floor), rtol=1e-12)
    for f, rel in (("meas.csv", g.NOISE), ("meas_1pct.csv", g.NOISE_LOW)):
        rm = _rows(os.path.join(d, f))
        sm = np.array([float(r["sigma"]) for r in rm])
        z = (np.array([float(r["value"]) for r in rm]) - ye) / sm
        assert 0.7 < z.std() < 1.3 and abs(z.mean()) < 0.3, (f, z.std(), z.mean())
        assert sm.min() >= rel * np.abs(ye).min() * (1 - 1e-12)
    with open(os.path.join(d, "truth.json")) as f:
        truth = json.load(f)
    lens = {b["member"]: b["region_length"] for b in truth["geometry"]["branches"]}
    assert set(lens) == set(S["joint"]["branches"])
    return m, truth, ye


@pytest.fixture(scope="module")
def small_set(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("shell_paper"))
    manifest = g.generate(out, seed=11, names=["cube"], levels=(2, 4), n_seeds=1, verbose=False)
    return out, manifest


def test_files_load_and_follow_rules(small_set):
    out, manifest = small_set
    S = STRUCTS["cube"]
    with open(os.path.join(out, "manifest.json")) as f:
        man = json.load(f)
    assert len(man["cases"]) == len(manifest) == 14
    labels = {c["primary"] for c in man["cases"]}
    assert labels == {"joint_region", "none", "member_stiffness_error@element 1", "load_scale"}
    for c in man["cases"]:
        _check_case(os.path.join(out, c["case"]), S, c["variant"], c["layout"])


def test_control_cases_reproduced_by_flexjoint(small_set):
    """The control truths' exact readings are flexjoint's solve of model.json with the true
    springs (and the added effect): the written files carry what the manifest says."""
    out, manifest = small_set
    S = STRUCTS["cube"]
    for c in manifest:
        if not c["case"].split("/")[1].startswith("control-none") and \
                not c["case"].split("/")[1].startswith("control-beam"):
            continue
        d = os.path.join(out, c["case"])
        _m, truth, ye = _check_case(d, S, c["variant"], c["layout"])
        with open(os.path.join(d, "model.json")) as f:
            mj = json.load(f)
        loaded = g.loaded_dofs(S)
        F = np.array([[next(ld["value"] for ld in case["loads"] if (ld["node"], ld["dof"]) == (n, g.DOFS[k]))
                       for case in mj["load_cases"]] for n, k in loaded])
        eff = truth.get("added_effect", {})
        sc = (eff["member_scaled"], eff["factor_E_and_G"]) if "member_scaled" in eff else None
        Y = _fj_readings(S, c["variant"], F * truth["load_scale_truth_over_model"],
                         g.layouts(S)[c["layout"]], truth["true_springs"], sc)
        assert _rel(ye, Y.T.ravel()) < 1e-6, c["case"]


def test_shell_differs_from_beam(small_set):
    out, _ = small_set
    with open(os.path.join(out, "convergence.json")) as f:
        conv = json.load(f)["cube"]
    assert conv["shell_vs_beam_gap"]["vs_rigid_beam"]["rotations"]["norm"] > 0.05


def _data_or_skip():
    p = os.path.join(DATA, "manifest.json")
    if not os.path.exists(p):
        pytest.skip(f"no generated data in {DATA}")
    with open(p) as f:
        man = json.load(f)
    with open(os.path.join(DATA, "convergence.json")) as f:
        return man, json.load(f)


def test_data_set_converged_and_loads():
    man, conv = _data_or_skip()
    for name, c in conv.items():
        assert c["converged"] and c["table"][-1]["criterion"] < c["threshold"] <= 0.01, name
        assert c["data_mesh"] == c["levels"][-1]
    done = {c["structure"] for c in man["cases"]}
    assert {"cube", "ladder", "twostorey"} <= done
    for c in man["cases"][:: max(1, len(man["cases"]) // 25)]:  # a sample: every file loads
        d = os.path.join(DATA, c["case"])
        fj.load(os.path.join(d, "model.json"))
        fj.read_csv(os.path.join(d, "meas.csv"))
