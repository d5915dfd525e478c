"""region_length (issue 24 item 1): a joint's region ending at a given distance on every branch,
and the paper's layout (rotations and loads at the joint's branch ends) on a full joint.

Independent references: splitting a prismatic beam element at an interior node leaves a
nodally loaded frame's nodal displacements unchanged (the cubic element is exact there), so the
split model must identify exactly as the original; and a rotation at a full joint's branch end
is its far node's (the arm is rigid)."""

import json
import subprocess
import sys

import flexjoint as fj
import numpy as np
import pytest


def _cli(*argv):
    r = subprocess.run([sys.executable, "-m", "flexjoint.cli", *argv], check=False, capture_output=True, text=True,
                       timeout=600)
    return r


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_split_cube_identifies_as_the_cube(seed):
    cube = fj.example("cube")
    meas = fj.simulate(cube, "joint", noise=0.05, seed=seed, cases=6)
    a = fj.identify(cube, meas)
    b = fj.identify(cube.with_region_length(0.1), meas)
    np.testing.assert_allclose(b["values"], a["values"], rtol=1e-7)
    assert b["chi2"] == pytest.approx(a["chi2"], rel=1e-8)


def test_cli_identify_with_a_region_length(tmp_path):
    meas = tmp_path / "meas.csv"
    assert _cli("simulate", "cube", "--noise", "0.05", "--seed", "4", "--out", str(meas)).returncode == 0
    plain = _cli("identify", "cube", str(meas), "--out", str(tmp_path / "a.json"))
    split = _cli("identify", "cube", str(meas), "--region-length", "0.1", "--out", str(tmp_path / "b.json"))
    assert plain.returncode == 0 and split.returncode == 0, split.stderr
    assert "region ends 0.1 m" in split.stderr
    a, b = (json.loads((tmp_path / f).read_text()) for f in ("a.json", "b.json"))
    assert b["chi2"] == pytest.approx(a["chi2"], rel=1e-8)
    # Too long for the cube's 1 m members: a named error on the command line, no traceback.
    bad = _cli("identify", "cube", str(meas), "--region-length", "1.5", "--out", str(tmp_path / "c.json"))
    assert bad.returncode != 0 and "Traceback" not in bad.stderr
    assert "shorter than the branch element" in bad.stderr


def test_bad_region_lengths_from_python_are_named():
    cube = fj.example("cube")
    with pytest.raises(fj.ModelError, match="must be positive"):
        cube.with_region_length(-0.1)
    with pytest.raises(fj.ModelError, match="2 region lengths for 3 branches"):
        cube.with_region_length([0.1, 0.2])
    with pytest.raises(fj.InputError, match="length must be a number"):
        cube.with_region_length("long")
    with pytest.raises(fj.ModelError, match="unknown joint id J9"):
        cube.with_region_length(0.1, joint="J9")


def _far_layout(model: fj.Model) -> fj.Model:
    """The cube with loads on the far ends of the joint's branch members only."""
    return model.with_load_layout("away", cases=6, seed=2)


def test_full_joint_reads_rotations_at_the_branch_ends_as_the_far_nodes():
    full = fj.with_joint_model(_far_layout(fj.example("cube")), "full", region_length=0.1)
    d = json.loads(full.to_json())
    j = d["joints"][0]
    assert j["model"] == "full"
    ends = {e["id"]: e["nodes"] for e in d["elements"]}
    far = {b: (ends[b][1] if ends[b][0] == j["node"] else ends[b][0]) for b in j["branches"]}
    at_end = [(j["node"], b, r) for b in j["branches"] for r in ("rx", "ry", "rz")]
    at_far = [(far[b], None, r) for b in j["branches"] for r in ("rx", "ry", "rz")]
    a = fj.simulate(full, at_end, noise=0.0)
    b = fj.simulate(full, at_far, noise=0.0)
    assert len(a.rows) == len(b.rows) == 6 * 9
    np.testing.assert_array_equal([r[4] for r in a.rows], [r[4] for r in b.rows])
    # A translation there is the far node's moved rigidly, u_far + a x theta_far (NumPy here).
    b0 = j["branches"][0]
    xyz = {n["id"]: np.array(n["xyz"]) for n in d["nodes"]}
    u_end = fj.simulate(full, [(j["node"], b0, t) for t in ("ux", "uy", "uz")], noise=0.0).rows
    u_far = fj.simulate(full, [(far[b0], None, t) for t in ("ux", "uy", "uz", "rx", "ry", "rz")], noise=0.0).rows
    arm = xyz[far[b0]] - xyz[j["node"]]
    for c in range(6):
        far_c = np.array([r[4] for r in u_far[6 * c:6 * c + 6]])
        want = far_c[:3] + np.cross(arm, far_c[3:])
        got = np.array([r[4] for r in u_end[3 * c:3 * c + 3]])
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12 * np.abs(want).max())
