"""The joint region as a cause and honest clusters (issue 24 items 2 and 3).

Truths made here from the paper's cube with a model change the diagnosis does not see: rigid
zones on the joint's branches (the joint model is what is wrong), or every load scaled (with the
cube's one section this is, to first order, exactly a modulus error of every member: the two must
share the cluster)."""

import json

import flexjoint as fj
import pytest


def _zone_truth(fraction: float) -> fj.Model:
    cube = fj.example("cube")
    d = json.loads(cube.to_json())
    j = d["joints"][0]
    xyz = {n["id"]: n["xyz"] for n in d["nodes"]}
    ends = {e["id"]: e["nodes"] for e in d["elements"]}
    c = xyz[j["node"]]
    offs = []
    for b in j["branches"]:
        far = ends[b][1] if ends[b][0] == j["node"] else ends[b][0]
        offs.append([fraction * (xyz[far][i] - c[i]) for i in range(3)])
    j["offsets"] = offs
    return fj.Model.from_json(json.dumps(d))


@pytest.mark.parametrize("seed", [11, 12, 13])
def test_rigid_zones_in_the_truth_are_named_the_joint_region(seed):
    truth = _zone_truth(0.15)
    meas = fj.simulate(truth, "joint", noise=0.05, seed=seed, cases=10)
    rep = fj.diagnose(fj.example("cube"), meas, seed=seed, draws=500)
    v = rep["verdict"]
    assert rep["gap_detected"]
    assert v["effect"] == "joint_region" and v["location"] == "joint J7", v
    assert v["status"] in ("identified", "partly_explained")
    adopted = next(r for r in rep["refits"] if r["step"] == 0 and r["effect"] == "joint_region"
                   and r["variant"] == v["variant"])
    # The zones of the truth are 0.15 m on each 1 m branch: a zones fit recovers them.
    if v["variant"] is None:
        for p in adopted["fitted"]:
            assert p["name"].startswith("zone_b") and p["unit"] == "m"
            assert p["value"] == pytest.approx(0.15, abs=0.03), adopted["fitted"]


def test_a_load_scale_shares_the_cluster_with_a_modulus_error_of_the_one_section():
    cube = fj.example("cube")
    meas = fj.simulate(cube, "joint", noise=0.05, seed=5, cases=10, bias=0.85)
    rep = fj.diagnose(cube, meas, seed=5, draws=500)
    v = rep["verdict"]
    assert rep["gap_detected"]
    assert {"load_scale", "member_stiffness_error"} <= set(v["cluster"]), v
    why = " ".join(v["cluster_reasons"])
    assert "principal angle" in why or "within" in why, why
    page = fj.report(cube, rep)
    assert 'id="fj-cluster"' in page and "cannot tell them apart" in page


def test_collinear_correlation_is_an_option_checked_in_the_core():
    cube = fj.example("cube")
    meas = fj.simulate(cube, "joint", noise=0.05, seed=1, cases=4)
    with pytest.raises(fj.InputError, match="collinear_correlation = 1.5 must be in"):
        fj.diagnose(cube, meas, draws=200, collinear_correlation=1.5)
    assert "collinear_correlation" in fj.DIAGNOSE_OPTIONS
    assert "joint_region" in fj.EFFECT_FAMILIES


def test_the_detailed_joint_of_the_report_cases_is_the_joint_region():
    """The report cases' detailed (shell-like) joint (tests/python/blind.py, written without the
    diagnosis' code) is partly explained by a joint offset without the family, identified with it."""
    import numpy as np
    import report_cases as rc

    truth = rc.blind.make_truth(rc.NOMINAL, "detailed_joint", np.random.default_rng(1))
    meas = rc.blind.measure(rc.NOMINAL, truth, 11)
    v = fj.diagnose(rc.NOMINAL, meas, draws=300, seed=11, max_steps=1)["verdict"]
    assert v["effect"] == "joint_region" and v["status"] == "identified", v


def test_a_branch_member_named_keeps_the_joint_region_in_the_cluster():
    """A modulus error of a joint's branch element: the full joint of the region reproduces it
    exactly, so whichever the verdict names, the other is in the cluster with its reason."""
    cube = fj.example("cube")
    d = json.loads(cube.to_json())
    sec = next(e["section"] for e in d["elements"] if e["id"] == 6)
    own = dict(next(s for s in d["sections"] if s["id"] == sec), id="weak")
    own["E"] *= 0.8
    d["sections"].append(own)
    next(e for e in d["elements"] if e["id"] == 6)["section"] = "weak"
    truth = fj.Model.from_json(json.dumps(d))
    meas = fj.simulate(truth, "joint", noise=0.05, seed=21, cases=10)
    v = fj.diagnose(cube, meas, seed=21, draws=500)["verdict"]
    assert {"member_stiffness_error", "joint_region"} <= set(v["cluster"]), v
    assert any(r.startswith(("joint_region: ", "member_stiffness_error: ")) for r in v["cluster_reasons"]), v


def test_the_full_joint_variant_is_still_refused_where_ten_cases_cannot_determine_it():
    """The diagnosis' full joint of the region with 10 load cases (fewer than the 12 a three-branch
    full joint needs): its refit is refused by name, as before ``identify``'s
    ``refuse_undetermined=False`` learned to report a full joint (the diagnosis keeps the refusal
    for full joints, src/diagnose/refit.rs), and the rigid-zone variants answer."""
    truth = _zone_truth(0.15)
    meas = fj.simulate(truth, "joint", noise=0.05, seed=11, cases=10)
    rep = fj.diagnose(fj.example("cube"), meas, seed=11, draws=200)
    full = [r for r in rep["refits"] if r["variant"] == "the full joint of the region"]
    assert full and all(r["status"] == "failed" and "cannot determine" in r["reason"] for r in full), full
    assert rep["verdict"]["effect"] == "joint_region", rep["verdict"]
