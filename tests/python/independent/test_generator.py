"""Checks of the independent generator (generate.py beside this file).

(a) peer check: OpenSees truth responses equal flexjoint's ``fj.solve`` of the same truth model
    (nominal geometry, true springs, plus every effect flexjoint can express) to 1e-8 relative;
(b) every hidden effect changes the readings; the effects flexjoint cannot express (translational
    joint springs, offsets, weak weld) tend continuously to the clean model as their size -> 0;
(c) every generated model.json loads with fj.load and every meas.csv reads with fj.read_csv.
"""

import copy
import json
import os
import sys

import flexjoint as fj
import numpy as np
import openseespy.opensees  # noqa: F401  (a test dependency: a missing peer fails, never skips)
import pytest

sys.path.insert(0, os.path.dirname(__file__))
import generate as gen

RTOL = 1e-8
STRUCTS = ["cube", "ladder", "portal"]
PEER_FAMILIES = ["none", "joint_coupling", "shear_deformation", "support_flexibility", "member_stiffness_error",
                 "second_flexible_joint", "load_scale", "load_error", "node_offset", "load_eccentricity"]


def spec(structure, families, index=3, layout="rich"):
    return {"id": "t", "index": index, "structure": structure, "families": families, "noise": 0.05,
            "layout": layout}


def peer_error(phys):
    """max over cases of max|u_fj - u_os| / max|u_os| at every flexjoint DOF."""
    m = fj.Model.from_json(json.dumps(gen.phys_to_fj(phys)))
    U = np.asarray(fj.solve(m)["displacements"])
    _, Y = gen.solve_opensees(phys, [tuple(lab) for lab in m.dof_labels()])
    scale = np.max(np.abs(Y), axis=0)
    assert np.all(scale > 0)
    return float(np.max(np.max(np.abs(U - Y), axis=0) / scale))


@pytest.mark.parametrize("structure", STRUCTS)
def test_none_case_matches_flexjoint(structure):
    case = gen.build_case(spec(structure, ["none"]), 1)
    err = peer_error(case["phys"])
    print(f"{structure}: none, OpenSees vs fj.solve relative {err:.2e}")
    assert err <= RTOL
    assert case["truth"]["noncentrality"] < 1e-6


@pytest.mark.parametrize("structure", STRUCTS)
@pytest.mark.parametrize("family", PEER_FAMILIES[1:])
def test_expressible_effects_match_flexjoint(structure, family):
    case = gen.build_case(spec(structure, [family]), 1)
    assert peer_error(case["phys"]) <= RTOL


ALL_KINDS = gen.FAMILIES + gen.OOL_KINDS


@pytest.mark.parametrize("structure", STRUCTS)
@pytest.mark.parametrize("family", ALL_KINDS)
def test_every_effect_changes_the_readings(structure, family):
    clean = gen.build_case(spec(structure, ["none"], index=5), 1)
    eff = gen.build_case(spec(structure, [family], index=5), 1)
    r0 = np.array([r[4] for r in clean["exact_rows"]])
    r1 = np.array([r[4] for r in eff["exact_rows"]])
    assert r0.shape == r1.shape
    change = np.max(np.abs(r1 - r0)) / np.max(np.abs(r0))
    assert change > 1e-6, f"{family} on {structure} changed the readings by only {change:.2e}"


@pytest.mark.parametrize("structure", STRUCTS)
@pytest.mark.parametrize("family", ["joint_offset", "joint_translational_flexibility", "weak_weld"])
def test_inexpressible_effects_vanish_continuously(structure, family):
    case = gen.build_case(spec(structure, ["none"]), 1)
    phys0 = case["phys"]
    _, Y0 = gen.solve_opensees(phys0)
    d, meta = gen.STRUCTURES[structure]()
    p = gen.draw_effect(family, np.random.default_rng(0), {"nominal": d, "meta": meta, "phys0": phys0})
    diffs = []
    for s in (1.0, 1e-3):
        phys = copy.deepcopy(phys0)
        gen.apply_effect(phys, p, s)
        _, Y = gen.solve_opensees(phys)
        diffs.append(np.max(np.abs(Y - Y0)) / np.max(np.abs(Y0)))
    assert diffs[0] > 1e-4
    assert diffs[1] < 3e-3 * diffs[0]  # first order in the effect size


@pytest.mark.parametrize("set_name", ["main", "hard"])
def test_generated_files_load(tmp_path, set_name):
    truth = gen.generate(str(tmp_path), set_name, 1, verbose=False)
    on_disk = json.loads((tmp_path / "truth.json").read_text())["cases"]
    assert set(on_disk) == set(truth)
    assert len(truth) == (30 if set_name == "main" else 40)
    for cid, t in truth.items():
        m = fj.load(str(tmp_path / cid / "model.json"))
        meas = fj.read_csv(str(tmp_path / cid / "meas.csv"))
        assert len(meas.rows) == t["n_readings"]
        assert all(r[5] is not None and r[5] > 0 for r in meas.rows)
        assert len(m.case_names) == t["loads"]["n_cases"]
        text = (tmp_path / cid / "model.json").read_text()
        assert t["family"] not in text or t["family"] == "none"
        if t["family"] == "none":
            assert t["noncentrality"] < 1e-6
