"""``flexjoint export --format opensees`` / ``flexjoint.interop.to_opensees``: the written script,
run with OpenSeesPy (the independent peer solver), gives flexjoint's displacements.

Every test runs the exported script in a fresh interpreter (it must be standalone), reads its
readings CSV and compares every DOF of every load case with ``Model.solve``:
``max |u_fj - u_os| <= 1e-8 * max |u_os|`` per load case (the peer test's tolerance,
tests/python/test_opensees_peer.py)."""

import json
import subprocess
import sys

import flexjoint as fj
import numpy as np
import openseespy.opensees  # noqa: F401  (imported, never skipped: a test dependency)
import pytest
from flexjoint import interop

RTOL = 1e-8


def _run_script(text, tmp_path, name="model"):
    script = tmp_path / f"{name}.py"
    script.write_text(text)
    out = tmp_path / f"{name}.csv"
    r = subprocess.run([sys.executable, str(script), str(out)], check=False, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    return fj.read_csv(str(out), covariance=None)


def _check(model, meas, parameters=None):
    """Every reading of ``meas`` (the script's output) against flexjoint's solve."""
    sol = model.solve(parameters) if parameters is not None else model.solve()
    U = np.asarray(sol["displacements"])
    labels = model.dof_labels()
    index = {lab: i for i, lab in enumerate(labels)}
    cases = model.case_names
    got = np.full(U.shape, np.nan)
    for case, node, branch, dof, value, _sigma in meas.rows:
        got[index[(node, branch, dof)], cases.index(case)] = value
    assert not np.isnan(got).any(), "the script did not write every DOF of every case"
    worst = 0.0
    for k, case in enumerate(cases):
        scale = np.max(np.abs(got[:, k]))
        assert scale > 0.0, f"{case}: OpenSees did not move"
        err = np.max(np.abs(U[:, k] - got[:, k]))
        assert err <= RTOL * scale, f"{case}: max |u_fj - u_os| = {err:.3e}, relative {err / scale:.3e}"
        worst = max(worst, err / scale)
    return worst


def _cube_distinct():
    d = json.loads(fj.example("cube").to_json())
    # Nine distinct springs, so that a mix-up of branch or pair order fails.
    d["joints"][0]["parameters"] = [1e4 * (0.5 + 0.3 * i) for i in range(9)]
    return d


def test_cube_script_matches_flexjoint(tmp_path):
    m = fj.Model.from_json(json.dumps(_cube_distinct()))
    _check(m, _run_script(interop.to_opensees(m), tmp_path))


def test_car_script_matches_flexjoint(tmp_path):
    m = fj.example("car")
    _check(m, _run_script(interop.to_opensees(m), tmp_path, "car"))


def test_cli_export_with_identified_result(tmp_path):
    """--result: the script carries the identified parameters (not the model's nominal ones)."""
    cube = fj.example("cube")
    meas = fj.simulate(cube, "joint", noise=0.05, seed=3, cases=10)
    res = fj.identify(cube, meas)
    doc = fj.result_json(cube, res)
    rpath = tmp_path / "result.json"
    rpath.write_text(json.dumps(doc))
    values = np.asarray(res["values"], dtype=float)
    assert np.max(np.abs(values / cube.nominal_parameters()[0] - 1.0)) > 1e-3  # differs from nominal
    out = tmp_path / "cube_os.py"
    r = subprocess.run([sys.executable, "-m", "flexjoint.cli", "export", "cube", "--result", str(rpath),
                        "--format", "opensees", "--out", str(out)], check=False, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert f"wrote {out}" in r.stderr
    _check(cube, _run_script(out.read_text(), tmp_path, "cube_os"), parameters=[values])


def test_offsets_kt_and_support_springs(tmp_path):
    """Rigid offsets (-jntOffset), translational joint springs (kt) and ground springs."""
    d = _cube_distinct()
    jt = d["joints"][0]
    jt["offsets"] = [[0.01, -0.02, 0.005], [0.0, 0.015, -0.01], [-0.012, 0.0, 0.02]]
    jt["kt"] = [[2e7, 3e7, 4e7], [5e7, 6e7, 7e7], [8e7, 9e7, 1e8]]
    d["supports"].append({"node": d["nodes"][-1]["id"], "springs": [{"dof": "uz", "k": 3e5},
                                                                     {"dof": "rx", "k": 2e4}]})
    m = fj.Model.from_json(json.dumps(d))
    _check(m, _run_script(interop.to_opensees(m), tmp_path))


def test_rigid_zone(tmp_path):
    m = fj.with_joint_model(fj.Model.from_json(json.dumps(_cube_distinct())), "rigid-zone")
    _check(m, _run_script(interop.to_opensees(m), tmp_path))


def test_hostile_model_name(tmp_path):
    """A model name or section id with quotes, a docstring end and a line break cannot break the script."""
    d = _cube_distinct()
    d["name"] = 'a"""b\'\'\'c\nimport os; os._exit(3)'
    d["sections"][0]["id"] = "s\nimport os; os._exit(4)"
    for e in d["elements"]:
        e["section"] = d["sections"][0]["id"]
    m = fj.Model.from_json(json.dumps(d))
    _check(m, _run_script(interop.to_opensees(m), tmp_path))


def test_refused_features_are_named_errors(tmp_path):
    coupled = fj.with_joint_model(fj.example("cube"), "coupled")
    with pytest.raises(fj.JointError, match="coupled joint model"):
        interop.to_opensees(coupled)
    d = _cube_distinct()
    d["sections"][0]["Iyz"] = 1e-10
    with pytest.raises(fj.ModelError, match="Iyz"):
        interop.to_opensees(fj.Model.from_json(json.dumps(d)))
    d = _cube_distinct()
    d["sections"][0]["Asy"] = d["sections"][0]["Asz"] = 2e-4
    with pytest.raises(fj.ModelError, match="jntOffset"):
        interop.to_opensees(fj.with_joint_model(fj.Model.from_json(json.dumps(d)), "rigid-zone"))
    path = tmp_path / "coupled.json"
    path.write_text(coupled.to_json())
    out = tmp_path / "x.py"
    r = subprocess.run([sys.executable, "-m", "flexjoint.cli", "export", str(path), "--format", "opensees",
                        "--out", str(out)], check=False, capture_output=True, text=True)
    assert r.returncode == 2 and "JointError" in r.stderr and "Traceback" not in r.stderr
    assert not out.exists()
    r = subprocess.run([sys.executable, "-m", "flexjoint.cli", "export", str(path), "--out", str(path)],
                       check=False, capture_output=True, text=True)
    assert r.returncode == 2 and "refusing to overwrite" in r.stderr


def test_timoshenko_default_orientation_and_joint_support(tmp_path):
    """ElasticTimoshenkoBeam for sections with Asy and Asz (Iy != Iz and Asy != Asz, so a swap of
    the planes fails), the format's default orientation (key removed), and a support at the
    joint node (a fixed and a sprung rotation act on every branch)."""
    d = _cube_distinct()
    for s in d["sections"]:
        s["Iz"] = 2.0 * s["Iy"]
        s["Asy"], s["Asz"] = 0.5 * s["A"], 0.7 * s["A"]
    for e in d["elements"]:
        e.pop("orientation", None)
    d["supports"].append({"node": d["joints"][0]["node"], "fixed": ["rz"], "springs": [{"dof": "rx", "k": 1e4}]})
    m = fj.Model.from_json(json.dumps(d))
    _check(m, _run_script(interop.to_opensees(m), tmp_path))


def test_cli_export_with_a_rigid_zone_result(tmp_path):
    """--result of identify --joint-model rigid-zone: the zones and springs go into the script
    (OpenSees equals flexjoint's solve of the model with that result), and the zone lengths are
    the result's."""
    meas = tmp_path / "m.csv"
    res = tmp_path / "zone.json"
    out = tmp_path / "zone_os.py"
    cli = [sys.executable, "-m", "flexjoint.cli"]
    for args in (["simulate", "cube", "--noise", "0.02", "--seed", "1", "--cases", "20", "--sensors", "all",
                  "--out", str(meas)],
                 ["identify", "cube", str(meas), "--joint-model", "rigid-zone", "--out", str(res)],
                 ["export", "cube", "--result", str(res), "--format", "opensees", "--out", str(out)]):
        r = subprocess.run(cli + args, check=False, capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
    m = interop.with_result(fj.example("cube"), str(res))
    doc = json.loads(res.read_text())["joints"]["J7"]["parameters"]
    jt = json.loads(m.to_json())["joints"][0]
    assert jt["zone"] == [doc[f"zone{b}"]["value"] for b in jt["branches"]]
    assert jt["parameters"] == [doc[nm]["value"] for nm in m.joint_parameter_names(0)]
    _check(m, _run_script(out.read_text(), tmp_path, "zone_os"))


def test_cli_export_json_with_result(tmp_path):
    """export --result (JSON): the model file carries the result's parameters, read by name."""
    cube = fj.example("cube")
    res = fj.identify(cube, fj.simulate(cube, "joint", noise=0.05, seed=4, cases=10))
    rpath = tmp_path / "r.json"
    rpath.write_text(json.dumps(fj.result_json(cube, res)))
    out = tmp_path / "m.json"
    r = subprocess.run([sys.executable, "-m", "flexjoint.cli", "export", "cube", "--result", str(rpath), "--out",
                        str(out)], check=False, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert fj.load(str(out)).nominal_parameters()[0].tolist() == np.asarray(res["values"], dtype=float).tolist()
