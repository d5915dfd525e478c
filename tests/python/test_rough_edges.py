"""The rough edges a new user hit (issue 26, item 4), one test each; every one of them fails on
the code before that issue."""

import json
import os
import subprocess
import sys

import flexjoint as fj
import numpy as np
import pytest

DOFS = ("ux", "uy", "uz", "rx", "ry", "rz")


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "flexjoint.cli", *map(str, args)], check=False, capture_output=True,
                          text=True, cwd=cwd)


def test_the_full_joint_on_the_bundled_car():
    """The car's `away` and `joint` sensor sets read the joint's centre, which a full joint
    removes; unused, they no longer stop the conversion (a set is checked when it is used), and
    readings of the branches' far nodes identify the full joint (docs/joint-models.md)."""
    car = fj.example("car")
    full = fj.with_joint_model(car, "full")
    centre = json.loads(car.to_json())["joints"][0]["node"]
    far = [lab for lab in car.sensor_set("away") if lab[0] != centre]
    meas = fj.simulate(full, far, noise=0.05, seed=1)
    res = fj.identify(full, meas)
    assert res["converged"] and len(res["names"]) == 78
    assert res["chi2"] / res["dof"] == pytest.approx(1.0, abs=0.3)
    with pytest.raises(fj.ModelError, match="sensor set 'away': node 12 is the centre of the full joint 'J1'"):
        fj.simulate(full, "away")


def test_the_full_joint_on_the_bundled_cube(tmp_path):
    """The cube's bundled loads act at the joint (inside a full joint's region): its full-joint
    path is the `away` load layout (docs/joint-models.md), with sensors on the other nodes; from
    the command line too (its `away` and `joint` sets are in the exported model, unused)."""
    cube = fj.example("cube").with_load_layout("away", cases=20, seed=1)
    full = fj.with_joint_model(cube, "full")
    far = [(n, None, d) for n in (2, 3, 4, 5, 6, 8) for d in DOFS]
    meas = fj.simulate(full, far, noise=0.05, seed=1)
    res = fj.identify(full, meas)
    assert res["converged"] and len(res["names"]) == 78
    model = tmp_path / "cube_away.json"
    model.write_text(cube.to_json(), encoding="utf-8")
    fj.write_csv(meas, tmp_path / "meas.csv")
    r = _cli("identify", model, tmp_path / "meas.csv", "--joint-model", "full", "--out", tmp_path / "full.json")
    assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / "full.json").read_text())["joints"]["J7"]["model"] == "full"


def test_an_unknown_node_names_the_readings_file_and_its_line(tmp_path):
    cube = fj.example("cube")
    path = tmp_path / "meas.csv"
    fj.write_csv(fj.simulate(cube, "joint", cases=2, seed=1), path)
    lines = path.read_text(encoding="utf-8").split("\n")
    lines.insert(1, "# a comment line, skipped")
    lines[6] = lines[6].replace(",7,", ",999,", 1)
    path.write_text("\n".join(lines), encoding="utf-8")
    (tmp_path / "meas.cov.csv").unlink()  # written for the readings before the edit
    meas = fj.read_csv(path)
    for call in (lambda: fj.identify(cube, meas), lambda: fj.diagnose(cube, meas, draws=100)):
        with pytest.raises(fj.ModelError, match=rf"^{path}, line 7: reading 4: unknown node id 999"):
            call()
    r = _cli("identify", "cube", path)
    assert r.returncode != 0 and f"{path}, line 7: reading 4: unknown node id 999" in r.stderr
    assert "Traceback" not in r.stderr


def test_a_byte_order_mark_is_accepted(tmp_path):
    cube = fj.example("cube")
    meas = fj.simulate(cube, "joint", cases=2, seed=1)
    path = tmp_path / "meas.csv"
    fj.write_csv(meas, path)
    path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())  # what spreadsheet programs write
    back = fj.read_csv(path, covariance=None)
    assert back.rows == meas.rows
    assert [r[0] for r in fj._core.parse_readings("\ufeff" + meas.to_csv())] == [r[0] for r in meas.rows]


def test_initial_takes_a_scale_factor():
    cube = fj.example("cube")
    meas = fj.simulate(cube, "joint", cases=10, seed=1)
    a = fj.identify(cube, meas, initial=1.5)
    b = fj.identify(cube, meas, initial=[1.5 * k for k in cube.nominal_parameters()])
    np.testing.assert_allclose(a["values"], b["values"], rtol=1e-12)
    d = fj.deterministic(cube, meas, initial=1.5)
    e = fj.deterministic(cube, meas, initial=[1.5 * k for k in cube.nominal_parameters()])
    np.testing.assert_allclose(d["values"], e["values"], rtol=1e-12)
    for bad in (0, -1.0, float("nan"), float("inf")):
        with pytest.raises(fj.InputError, match="factor on the nominal parameters must be positive"):
            fj.identify(cube, meas, initial=bad)


def test_repr_of_measurements_is_one_line():
    meas = fj.simulate(fj.example("car"), "away", cases=20, seed=1)
    text = repr(meas)
    assert "\n" not in text and len(text) < 200
    assert text.startswith(f"Measurements({len(meas.rows)} readings, 20 load cases, ")
    assert "sensors" in text


def test_a_rigid_zone_result_is_labelled_as_such(tmp_path):
    r = _cli("simulate", "cube", "--noise", "0.05", "--seed", "1", "--cases", "10", "--out", "meas.csv", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    r = _cli("identify", "cube", "meas.csv", "--joint-model", "rigid-zone", "--out", "rz.json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "joint J7 (rigid-zone model)" in r.stderr and "uncoupled model" not in r.stderr
    doc = json.loads((tmp_path / "rz.json").read_text())
    assert doc["joints"]["J7"]["label"] == "rigid-zone" and doc["joints"]["J7"]["model"] == "uncoupled"
    r = _cli("identify", "cube", "meas.csv", "--joint-model", "coupled", "--out", "c.json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    r = _cli("compare", "cube", "c.json", "rz.json", "--level", "assembly", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "rigid-zone (rz.json)" in r.stderr and "uncoupled (rz.json)" not in r.stderr


def test_a_json_error_says_its_position_once(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text('{"format": "flexjoint.model/1",\n "name": "x",\n "nodes": [1, }\n', encoding="utf-8")
    with pytest.raises(fj.FileFormatError) as e:
        fj.load(str(path))
    assert str(e.value).count("line 3") == 1 and "column 12" in str(e.value)


def test_reproduce_all_writes_each_file_once(tmp_path, monkeypatch):
    """Every study's file is written once (the coverage table was named as its study, so
    `coverage.md` was written as the table and again as the study's page)."""
    import collections

    import flexjoint.reproduce._writer as writer
    from flexjoint import reproduce
    from flexjoint.reproduce import document

    seen = collections.Counter()
    real = writer.atomic_write

    def counting(path, data):
        seen[os.path.basename(str(path))] += 1
        return real(path, data)

    monkeypatch.setattr(writer, "atomic_write", counting)
    monkeypatch.setattr(document, "atomic_write", counting, raising=False)
    res = reproduce.run_all(str(tmp_path / "out"), fast=True)
    assert len(seen) > 20 and max(seen.values()) == 1, sorted(p for p, n in seen.items() if n > 1)
    files = [os.path.basename(f) for r in res["studies"].values() for f in r["files"]]
    assert len(files) == len(set(files)), sorted(f for f in files if files.count(f) > 1)


def test_a_fully_resumed_study_starts_no_cluster(tmp_path, monkeypatch):
    import distributed
    from test_study import COVERAGE, write

    spec = write(tmp_path, COVERAGE.format(n=4))
    first = fj.study(spec, scheduler="sync")

    def refuse(*a, **k):
        raise AssertionError("a Dask cluster was started (or connected to) with nothing to run")

    monkeypatch.setattr(distributed, "LocalCluster", refuse)
    monkeypatch.setattr(distributed, "Client", refuse)
    again = fj.study(spec, workers=2)
    assert again["skipped"] == again["tasks"] == 4 and again["computed"] == [] and again["rows"] == first["rows"]
    assert again["scheduler"].startswith("none")


def test_numbers_in_notes_and_errors_at_a_sensible_precision():
    """Notes and error messages print a float to five significant digits (Rust
    `flexjoint::util::num`: `1.0308e12`, `0.0123`), not Rust's every digit in plain decimals
    (`1030802499999.9999`, `0.00000000000000000001`)."""
    cube = fj.example("cube").with_load_layout("away", cases=8, seed=1)
    # a note: the design's target that no layout meets
    plan = fj.design(cube, 6, 0, 3, target=1e-20)
    note = next(n for n in plan["notes"] if "target std" in n)
    assert "target std 1e-20:" in note and "0.0000" not in note, note
    # error messages: an estimator tolerance, a joint spring, a section's property
    meas = fj.simulate(cube, "away", seed=1)
    with pytest.raises(fj.FlexjointError, match=r"step_tol = -1e-20: must be positive"):
        fj.identify(cube, meas, step_tol=-1e-20)
    d = json.loads(cube.to_json())
    d["joints"][0]["parameters"][0] = -1030802499999.9999
    with pytest.raises(fj.FlexjointError, match=r"= -1\.0308e12 must be positive and finite"):
        fj.Model.from_json(json.dumps(d)).solve()
    d = json.loads(cube.to_json())
    d["sections"][0]["E"] = -0.012345678
    with pytest.raises(fj.FlexjointError, match=r"E = -0\.012346 must be positive and finite"):
        fj.Model.from_json(json.dumps(d)).solve()
    # the command line's design summary: five significant digits too
    r = _cli("design", "cube", "--sensors", "6", "--inclinometers", "0", "--cases", "3")
    assert r.returncode == 0, r.stderr
    worst = json.loads(r.stdout)["figures"]["worst_std"]
    assert f"worst predicted std of ln k {worst:.5g} (target 0.1: missed)" in r.stderr, r.stderr
    assert f"{worst:.5g}" != repr(worst)  # the plan's number has more digits than the summary shows
