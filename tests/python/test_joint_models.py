"""The rigid-zone joint model (issue 14, docs/joint-models.md) end to end: recovery on the cube
through the command line, and the fit to an independently generated shell-modelled T-joint
(tests/python/shell_joints/generate.py, coarse mesh) beside the paper's uncoupled model."""

import json
import os
import subprocess
import sys

import flexjoint as fj
import numpy as np
import pytest

HERE = os.path.dirname(__file__)
ZONE = [0.02, 0.03, 0.015]


def _cli(*argv):
    r = subprocess.run([sys.executable, "-m", "flexjoint.cli", *argv], check=False, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    return r


def test_cli_identify_rigid_zone_recovers_the_zone_of_the_cube(tmp_path):
    truth = fj.with_joint_model(fj.example("cube"), "rigid-zone", zone=[ZONE])
    (tmp_path / "truth.json").write_text(truth.to_json())
    _cli("simulate", str(tmp_path / "truth.json"), "--noise", "0", "--sensors", "all", "--out",
         str(tmp_path / "meas.csv"))
    _cli("identify", "cube", str(tmp_path / "meas.csv"), "--joint-model", "rigid-zone", "--out",
         str(tmp_path / "result.json"))
    res = json.loads((tmp_path / "result.json").read_text())
    p = res["joints"]["J7"]["parameters"]
    for b, z in zip((6, 7, 11), ZONE):
        assert p[f"zone{b}"]["value"] == pytest.approx(z, rel=1e-5)
    assert p["kx12"]["value"] == pytest.approx(1e4, rel=1e-5)
    assert res["chi2"] < 1e-6


@pytest.fixture(scope="module")
def tjoint(tmp_path_factory):
    out = tmp_path_factory.mktemp("shell")
    subprocess.run([sys.executable, os.path.join(HERE, "shell_joints", "generate.py"), "--out", str(out),
                    "--structures", "tjoint", "--levels", "4,8", "--seed", "1"], check=True, capture_output=True,
                   timeout=900)
    return out / "tjoint"


@pytest.fixture(scope="module")
def knee(tmp_path_factory):
    out = tmp_path_factory.mktemp("shell_knee")
    subprocess.run([sys.executable, os.path.join(HERE, "shell_joints", "generate.py"), "--out", str(out),
                    "--structures", "knee", "--levels", "4,8", "--seed", "1"], check=True, capture_output=True,
                   timeout=900)
    return out / "knee"


def _split(meas, cases):
    keep = [i for i, r in enumerate(meas.rows) if r[0] in cases]
    return fj.Measurements([meas.rows[i] for i in keep], None if meas.V_m is None else meas.V_m[np.ix_(keep, keep)])


def _extended(model, springs, offsets=True, kt=True):
    """The rigid-zone model with the springs of ``springs`` (uncoupled or coupled), from 0.25 L."""
    return fj.with_joint_model(fj.with_joint_model(model, springs), "rigid-zone"), {"offsets": offsets, "kt": kt}


def test_the_extended_rigid_zone_fits_the_shell_knee_to_the_noise_level(knee):
    """The independently generated shell knee (coarse mesh n = 8, 16 load cases of which 12 are
    fitted): the paper's models are not identifiable from these data (a named error naming the
    combination), the coupled matrix with a rigid zone and full offset vectors fits the noise-free
    readings to chi2/dof < 0.01 (the model error is a tenth of the noise), the noisy ones to
    chi2/dof within 4 standard deviations of the chi-square distribution of 1, and predicts the 4
    held-out load cases to the noise level."""
    model = fj.load(str(knee / "model.json"))
    fit = model.case_names[:12]
    exact, meas = _split(fj.read_csv(str(knee / "exact.csv")), fit), fj.read_csv(str(knee / "meas.csv"))
    for kind in ("uncoupled", "coupled"):
        # The 12 cases do not determine the paper's models on the knee: the trust-region driver
        # (issue 22) answers with a spring held at a bound or a combination not determined, or
        # without a certified minimum, where earlier releases refused at the end of the fit.
        r = fj.identify(fj.with_joint_model(model, kind), exact)
        assert r["at_bound"] or r["not_determined"] or not r["converged"], (kind, r["notes"])
    m, ext = _extended(model, "coupled", kt=False)
    # Translational springs of the knee's two branches are in series through the joint centre,
    # which nothing else holds: only their series combination is determined, and the check says so.
    with pytest.raises(fj.IdentifiabilityError, match=r"combination .*J1\.kt11x.*J1\.kt21x|combination .*J1\.kt21x.*J1\.kt11x"):
        fj.identify(m, exact, offsets=True, kt=True)
    r0 = fj.identify(m, exact, **ext)
    assert r0["chi2"] / r0["dof"] < 0.01
    # the zone fit's default iteration limit (1000, identify::zone::MAX_ITERATIONS) lets this fit
    # converge; it needs more than the plain estimator's 100 (314 on this mesh)
    assert r0["converged"] and r0["iterations"] > 100, (r0["iterations"], r0["notes"])
    r = fj.identify(m, _split(meas, fit), **ext)
    assert abs(r["chi2"] / r["dof"] - 1) < 4 * np.sqrt(2 / r["dof"]), r["chi2"] / r["dof"]
    held = _split(meas, model.case_names[12:])
    U = fj.solve(r["model"])["displacements"]
    mm = r["model"]
    z = [(row[4] - U[mm.dof_index(row[1], row[3], row[2]), mm.case_names.index(row[0])]) / row[5] for row in held.rows]
    assert np.sqrt(np.mean(np.square(z))) < 1.15


def test_each_extension_lowers_the_shell_t_joints_noise_free_misfit(tjoint):
    """The shell T-joint (n = 8), noise-free readings of 12 load cases: the paper's uncoupled model
    misfits by chi2/dof > 10 (23 at the trust-region driver's end; the damped Gauss-Newton of
    earlier releases stalled above 100, and the shares below were over 90 % and 99 % of that);
    the rigid zone removes 60 % of it, full offset vectors 80 %, and the coupled matrix with offsets
    and translational springs 95 %. It does not reach the
    noise level on this joint (chi2/dof 1.13 here, 1.12 on the n = 16 data: docs/joint-models.md),
    and the test says so: below 1.5, not below 1."""
    model = fj.load(str(tjoint / "model.json"))
    exact = _split(fj.read_csv(str(tjoint / "exact.csv")), model.case_names[:12])
    u = fj.identify(model, exact)
    nf = {}
    for name, springs, ext in (("zone", "uncoupled", {}), ("offsets", "uncoupled", {"offsets": True}),
                               ("all", "coupled", {"offsets": True, "kt": True})):
        m = fj.with_joint_model(fj.with_joint_model(model, springs), "rigid-zone")
        r = fj.identify(m, exact, **ext)
        nf[name] = r["chi2"] / r["dof"]
    base = u["chi2"] / u["dof"]
    assert base > 10
    assert nf["zone"] < 0.5 * base
    assert nf["offsets"] < 0.6 * nf["zone"]
    assert nf["all"] < 0.06 * base and nf["all"] < 1.5, nf


def test_cli_identify_offsets_and_kt_recovers_them(tmp_path):
    """`--zone-offsets --zone-kt`: full offset vectors (off the member axes) and translational springs
    recovered from exact readings of a cube that has them (20 load cases at and away from the joint).
    The command line starts at zones of 0.25 L = 0.05 m: the truth's axial offsets are near it (from
    zones of 0.05 m against a truth at 0.02-0.03 m the fit ends in a local minimum with a spring on its
    bound, named in its notes; tests/rigid_zone.rs recovers that truth from 0.01 m)."""
    cube = fj.example("cube").with_load_layout("both", cases=20, seed=1)
    d = json.loads(cube.to_json())
    offsets = [[0.004, -0.045, 0.003], [-0.055, 0.005, -0.002], [0.002, -0.003, -0.05]]
    sec = d["sections"][0]
    ea = sec["E"] * sec["A"] / 0.2
    kt = [[2 * ea, 0.5 * ea, ea], [ea, 3 * ea, 0.7 * ea], [0.4 * ea, ea, 2.5 * ea]]
    d["joints"][0]["offsets"], d["joints"][0]["kt"] = offsets, kt
    (tmp_path / "truth.json").write_text(json.dumps(d))
    (tmp_path / "cube.json").write_text(cube.to_json())
    _cli("simulate", str(tmp_path / "truth.json"), "--noise", "0", "--sensors", "away", "--out",
         str(tmp_path / "meas.csv"))
    _cli("identify", str(tmp_path / "cube.json"), str(tmp_path / "meas.csv"), "--joint-model", "rigid-zone",
         "--zone-offsets", "--zone-kt", "--out", str(tmp_path / "result.json"))
    res = json.loads((tmp_path / "result.json").read_text())
    assert res["converged"] and res["chi2"] < 1e-8
    p = res["joints"]["J7"]["parameters"]
    for b, k in zip((6, 7, 11), kt):
        for c, axis in enumerate("xyz"):
            assert p[f"kt{b}{axis}"]["value"] == pytest.approx(k[c], rel=1e-5)
    # the offsets in RESULT.json are in the member's axes (u along it from the joint, v and w its local
    # y and z): along the axis they are the truth's projections
    xyz = {n["id"]: np.array(n["xyz"]) for n in d["nodes"]}
    ends = {e["id"]: e["nodes"] for e in d["elements"]}
    for b, e in zip((6, 7, 11), offsets):
        a, o = ends[b] if ends[b][0] == 7 else ends[b][::-1]
        u = (xyz[o] - xyz[a]) / np.linalg.norm(xyz[o] - xyz[a])
        assert p[f"offset{b}u"]["value"] == pytest.approx(float(np.dot(e, u)), rel=1e-5)
        sq = sum(p[f"offset{b}{c}"]["value"] ** 2 for c in "uvw")
        assert sq == pytest.approx(float(np.dot(e, e)), rel=1e-5)


def test_offsets_need_a_zone_or_offsets_to_start_from():
    cube = fj.example("cube")
    meas = fj.simulate(cube, "joint", noise=0.05, seed=1)
    with pytest.raises(fj.FlexjointError, match="offsets"):
        fj.identify(cube, meas, offsets=True, kt=True)


def test_the_rigid_zone_estimator_refuses_to_report_an_undetermined_design(tmp_path):
    """``refuse_undetermined=False`` (``--report-undetermined``) and a prior apply to identify's
    driver (and the first to full joints) only: with a rigid zone (identify_zone, which always
    refuses a design it cannot determine) each is a named InputError from the core (Rust
    ``identify::zone`` refuses them; tests/rigid_zone.rs), and the command line says so on stderr
    with exit code 2 and no traceback; the default on the same data still fits. The start and
    schedule options identify_zone does not take are refused too (they were dropped silently)."""
    zone = fj.with_joint_model(fj.example("cube"), "rigid-zone")
    meas = fj.simulate(zone, "all", noise=0.05, seed=1)
    with pytest.raises(fj.InputError, match=r"refuse_undetermined = false: must be true with a rigid zone"):
        fj.identify(zone, meas, refuse_undetermined=False)
    with pytest.raises(fj.InputError, match=r"prior = factor 2: must be absent with a rigid zone"):
        fj.identify(zone, meas, prior={"factor": 2.0})
    # the options identify_zone would drop: refused by name, not ignored
    for kw in ({"initial": 2.0}, {"schedule": "newton"}, {"restarts": 3}, {"damped": False}, {"step_tol": 1e-9},
               {"fixed_point_steps": 5}):
        with pytest.raises(fj.InputError, match=rf"{next(iter(kw))}: the rigid-zone estimator .* takes none"):
            fj.identify(zone, meas, **kw)
    assert fj.identify(zone, meas, refuse_undetermined=True)["converged"]
    (tmp_path / "zone.json").write_text(zone.to_json())
    fj.write_csv(meas, str(tmp_path / "meas.csv"))
    r = subprocess.run([sys.executable, "-m", "flexjoint.cli", "identify", str(tmp_path / "zone.json"),
                        str(tmp_path / "meas.csv"), "--report-undetermined"],
                       check=False, capture_output=True, text=True, timeout=600)
    assert r.returncode == 2 and "rigid-zone estimator" in r.stderr and "Traceback" not in r.stderr, r.stderr
    # --initial other than 1 is refused (the default start is the zone fit's own), the defaults run
    r = subprocess.run([sys.executable, "-m", "flexjoint.cli", "identify", str(tmp_path / "zone.json"),
                        str(tmp_path / "meas.csv"), "--initial", "2"], check=False, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 2 and "initial: the rigid-zone estimator" in r.stderr, r.stderr
    _cli("identify", str(tmp_path / "zone.json"), str(tmp_path / "meas.csv"))


def test_rigid_zone_explains_most_of_the_shell_t_joints_misfit(tjoint):
    model = fj.load(str(tjoint / "model.json"))
    meas = fj.read_csv(str(tjoint / "meas.csv"))
    truth = json.loads((tjoint / "truth.json").read_text())
    u = fj.identify(model, meas)
    z = fj.identify(fj.with_joint_model(model, "rigid-zone"), meas)
    # the paper's model misfits (chi2/dof far above 1: about 20 at its maximum-likelihood point,
    # which the trust-region driver reaches; the damped Gauss-Newton of earlier releases stalled
    # above 50); the zone removes most of it
    assert u["chi2"] / u["dof"] > 10
    # about half (0.48) against the maximum-likelihood uncoupled fit (under 0.2 of the stalled one)
    assert z["chi2"] < 0.6 * u["chi2"]
    # the effective zone of the through member reaches well into the shell region
    shell = {f"J1.zone{a['joint_branch_element']}": a["shell_length_from_centre"] for a in truth["arms"]}
    values = dict(zip(z["names"], z["values"]))
    chord = next(n for n in shell if n.endswith("zone11"))
    assert 0.5 * shell[chord] < values[chord] <= shell[chord]
    assert all(0 <= values[n] <= shell[n] for n in shell)
    assert np.isfinite(z["chi2"])


def test_compare_a_rigid_zone_result_with_the_paper_models(tmp_path):
    """compare takes any two of the three joint models at assembly level; at joint level a zone
    result is a named error (its members change too). The energies are those of the models with
    the result's springs and zone lengths written in, computed here from their flexibilities."""
    truth = fj.with_joint_model(fj.example("cube"), "rigid-zone", zone=[ZONE])
    meas = fj.simulate(truth, truth.sensor_set("joint") + truth.sensor_set("away"), noise=0.0)
    cube = fj.example("cube")
    zone_doc = fj.result_json(fj.with_joint_model(cube, "rigid-zone"),
                              fj.identify(fj.with_joint_model(cube, "rigid-zone"), meas))
    unc_doc = fj.result_json(cube, fj.identify(cube, meas))
    zpath, upath = tmp_path / "zone.json", tmp_path / "unc.json"
    zpath.write_text(json.dumps(zone_doc))
    upath.write_text(json.dumps(unc_doc))
    zones = fj.compare.read_zones(zone_doc, cube)
    assert zones["J7"] == pytest.approx(ZONE, rel=1e-5)
    out = fj.compare.assembly_level(cube, zone_doc, unc_doc)
    springs = [np.array([zone_doc["joints"]["J7"]["parameters"][n]["value"] for n in cube.joint_parameter_names(0)])]
    mz = fj.with_joint_model(fj.with_joint_model(cube, "uncoupled", springs), "rigid-zone", zone=[zones["J7"]])
    mu = fj.with_joint_model(cube, "uncoupled", [np.array([unc_doc["joints"]["J7"]["parameters"][n]["value"]
                                                          for n in cube.joint_parameter_names(0)])])
    dofs = fj.compare.loaded_dofs(cube, "far-ends")
    f = np.array(out["load"])
    assert out["energy_complex"] == pytest.approx(0.5 * f @ mz.flexibility(dofs) @ f, rel=1e-10)
    assert out["energy_simple"] == pytest.approx(0.5 * f @ mu.flexibility(dofs) @ f, rel=1e-10)
    # The zone's springs without the zone: a rigid zone only stiffens (C_zone <= C_springs).
    no_zone = {**zone_doc, "joints": {"J7": {**zone_doc["joints"]["J7"], "parameters": {
        k: v for k, v in zone_doc["joints"]["J7"]["parameters"].items() if not k.startswith("zone")}}}}
    soft = fj.compare.assembly_level(cube, no_zone, zone_doc)
    assert soft["eigenvalue"] > 0 and soft["energy_complex"] > soft["energy_simple"]
    _cli("compare", "cube", str(zpath), str(upath), "--level", "assembly", "--out", str(tmp_path / "c.json"))
    assert json.loads((tmp_path / "c.json").read_text())["energy_complex"] == pytest.approx(out["energy_complex"])
    bad = subprocess.run([sys.executable, "-m", "flexjoint.cli", "compare", "cube", str(zpath), str(upath),
                          "--level", "joint"], check=False, capture_output=True, text=True, timeout=600)
    assert bad.returncode != 0 and "assembly level" in bad.stderr and "Traceback" not in bad.stderr
    with pytest.raises(fj.FileFormatError, match="zone11"):
        fj.compare.read_zones({"joints": {"J7": {**zone_doc["joints"]["J7"], "parameters": {
            k: v for k, v in zone_doc["joints"]["J7"]["parameters"].items() if k != "zone11"}}}}, cube)


def test_diagnosis_with_a_rigid_zone_baseline():
    """A cube whose joint has a rigid zone and whose member 5 is 30% softer (E and G). Against
    the paper's joint model the diagnosis names the joint region (its `joint_region` family:
    zones on the three branches with the coupled model; before it the refits preferred the
    coupled joint, then added a branch offset); against the rigid-zone baseline (zones
    identified first, then held) it finds the member."""
    cube = fj.example("cube")
    d = json.loads(fj.with_joint_model(cube, "rigid-zone", zone=[ZONE]).to_json())
    weak = {**d["sections"][0], "id": "weak", "E": 0.7 * d["sections"][0]["E"], "G": 0.7 * d["sections"][0]["G"]}
    d["sections"].append(weak)
    d["elements"][4]["section"] = "weak"
    truth = fj.Model.from_json(json.dumps(d), "zone + weak member")
    sensors = cube.sensor_set("joint") + cube.sensor_set("away")
    for seed in (1, 2):
        meas = fj.simulate(truth, sensors, cases=20, seed=seed)
        rep = fj.diagnose(cube, meas, draws=500, seed=seed, loo=False, baseline="rigid-zone")
        assert rep["baseline"]["joint_model"] == "rigid-zone"
        assert set(rep["baseline"]["zone_fit"]["zones_m"]) == {"J7.zone6", "J7.zone7", "J7.zone11"}
        assert "held fixed" in rep["notes"][0]
        v = rep["verdict"]
        assert (v["effect"], v["location"]) == ("member_stiffness_error", "element 5"), v
    plain = fj.diagnose(cube, meas, draws=500, seed=2, loo=False)
    v = plain["verdict"]
    assert plain["gap_detected"] and v["effect"] == "joint_region", v
    assert v["location"] == "joint J7" and 7 in v["localized_near"], v
    assert v["adopted"][0].startswith("joint_region at joint J7"), v
    with pytest.raises(fj.InputError, match="baseline"):
        fj.diagnose(cube, meas, draws=200, baseline="shell")


def test_rigid_zone_fit_flags_poorly_determined_parameters():
    """The zone fit flags parameters in a weak direction of its information matrix by the plain
    estimate's criterion: flagged with three load cases away from the joint, none with twenty
    at and away from it; the flagged ones have the largest relative std."""
    def fit(layout, cases, sensors):
        cube = fj.example("cube").with_load_layout(layout, cases=cases, seed=1)
        meas = fj.simulate(fj.with_joint_model(cube, "rigid-zone", zone=[ZONE]), sensors, seed=1)
        return fj.identify(fj.with_joint_model(cube, "rigid-zone"), meas)

    poor = fit("away", 3, "joint")
    assert poor["poorly_determined"]
    assert any(n.startswith("poorly determined") for n in poor["notes"])
    rel = {n: s / abs(v) for n, v, s in zip(poor["names"], poor["values"], poor["std"]) if ".zone" not in n}
    flagged = [rel[n] for n in poor["poorly_determined"] if n in rel]
    assert min(flagged) > max(v for n, v in rel.items() if n not in poor["poorly_determined"])
    assert fit("both", 20, "away")["poorly_determined"] == []


def test_cli_identify_rigid_zone_with_a_coupled_joint(tmp_path):
    """`--joint-model rigid-zone-coupled`: the coupled joint matrix and the zone together, recovered
    from exact readings of a truth that has both (the coupled truth's off-diagonal terms nonzero)."""
    cube = fj.example("cube")
    coupled = fj.with_joint_model(cube, "coupled")
    k = np.array(coupled.nominal_parameters()[0], dtype=float)
    names = coupled.joint_parameter_names(0)
    k_true = k.copy()
    for i, n in enumerate(names):  # a coupling term: the cross term between two branch pairs' x
        if n not in ("k11", "k22", "k33", "k44", "k55", "k66") and abs(k[i]) < 1e-9:
            k_true[i] = 0.1 * float(np.median(np.abs(k[k != 0])))
            break
    truth = fj.with_joint_model(fj.with_joint_model(cube, "coupled", [k_true]), "rigid-zone", zone=[ZONE])
    (tmp_path / "truth.json").write_text(truth.to_json())
    _cli("simulate", str(tmp_path / "truth.json"), "--noise", "0", "--sensors", "all", "--out",
         str(tmp_path / "meas.csv"))
    _cli("identify", "cube", str(tmp_path / "meas.csv"), "--joint-model", "rigid-zone-coupled", "--out",
         str(tmp_path / "result.json"))
    res = json.loads((tmp_path / "result.json").read_text())
    j = res["joints"]["J7"]
    assert j["model"] == "coupled"
    for b, z in zip((6, 7, 11), ZONE):
        assert j["parameters"][f"zone{b}"]["value"] == pytest.approx(z, rel=1e-5)
    got = np.array([j["parameters"][n]["value"] for n in names])
    assert np.allclose(got, k_true, rtol=1e-5, atol=1e-6 * np.abs(k_true).max())
    assert res["chi2"] < 1e-6


def test_converged_rigid_zone_fits_of_the_shell_t_joint_are_at_a_minimum(tjoint):
    """`converged` is checked by an independent optimizer (tests/python/zone_minimum.py: the same
    weighted residual from the model file and fj.solve alone, scipy.optimize.least_squares with the
    estimator's bounds and a finite-difference Jacobian) started from the answer: on every fit of the
    shell T-joint (n = 8, noise-free and noisy readings) that reports convergence, it lowers chi2 by at
    most 1e-6 of itself and moves no parameter by more than 0.05 of its std. The zone and the zone with
    offsets must converge; the check itself is shown to fail on a fit stopped after two iterations."""
    from zone_minimum import check_minimum

    model = fj.load(str(tjoint / "model.json"))
    fit = model.case_names[:12]
    seen = []
    for src in ("exact.csv", "meas.csv"):
        meas = _split(fj.read_csv(str(tjoint / src)), fit)
        for name, springs, ext in (("zone", "uncoupled", {}), ("offsets", "uncoupled", {"offsets": True}),
                                   ("kt", "uncoupled", {"kt": True}), ("coupled", "coupled", {}),
                                   ("all", "coupled", {"offsets": True, "kt": True})):
            m = fj.with_joint_model(fj.with_joint_model(model, springs), "rigid-zone")
            r = fj.identify(m, meas, **ext)
            if name in ("zone", "offsets"):
                assert r["converged"], (src, name, r["notes"])
            if r["converged"]:
                c = check_minimum(r, meas)
                assert c["chi2_start"] == pytest.approx(r["chi2"], rel=1e-8)
                assert c["relative_reduction"] < 1e-6 and c["max_move_in_std"] < 0.05, (src, name, c)
                seen.append(name)
        early = fj.identify(fj.with_joint_model(model, "rigid-zone"), meas, max_iterations=2)
        assert not early["converged"]
        c = check_minimum(early, meas)
        assert c["relative_reduction"] > 1e-3, c
    assert {"zone", "offsets"} <= set(seen)


def _nan_free(obj, where="result") -> list[str]:
    """The places in a result (dicts, lists, arrays, floats) that hold NaN or infinity."""
    if isinstance(obj, float | np.floating):
        return [] if np.isfinite(obj) else [where]
    if isinstance(obj, np.ndarray):
        return [] if obj.dtype.kind not in "fc" or np.isfinite(obj).all() else [where]
    if isinstance(obj, dict):
        return [p for k, v in obj.items() for p in _nan_free(v, f"{where}.{k}")]
    if isinstance(obj, list | tuple):
        return [p for i, v in enumerate(obj) for p in _nan_free(v, f"{where}[{i}]")]
    return []


def test_rigid_zone_notes_match_the_result():
    """issue 25 item 14: the springs alone, at the initial zones (0.25 L), run J7.ky31 to its lower
    bound; the zone fit then gives it a value and a std. The result's notes no longer say it ran
    to its bound with its std withheld: that note is the start's, and says so; every note on a
    bound names a parameter of at_bound; the result holds no NaN."""
    cube = fj.example("cube")
    truth = fj.with_joint_model(cube, "rigid-zone", zone=[[0.02, 0.03, 0.025]])
    meas = fj.simulate(truth, "all", noise=0.05, seed=1)
    model = fj.with_joint_model(cube, "rigid-zone")
    r = fj.identify(model, meas)
    i = r["names"].index("J7.ky31")
    assert "J7.ky31" not in r["at_bound"] and r["std"][i] > 0
    own = [n for n in r["notes"] if not n.startswith("start (the springs alone")]
    for n in own:
        if "bound" in n or "withheld" in n:
            assert n.split(" ")[0] in r["at_bound"], n
    assert not [n for n in own if "J7.ky31" in n]
    start = [n for n in r["notes"] if n.startswith("start (the springs alone") and "J7.ky31" in n]
    assert len(start) == 1 and "this fit starts from those values" in start[0], r["notes"]
    assert fj.result_json(model, r)["joints"]["J7"]["parameters"]["ky31"]["std"] == pytest.approx(r["std"][i])
    assert _nan_free(r) == []


def test_a_rigid_spring_stops_on_its_upper_bound():
    """A truth whose spring kx12 is practically rigid (1e12 N m/rad): the rigid-zone fit runs it to
    the upper bound, 1e4 x the largest E I / L of the joint's branch members (computed here from the
    model file), holds it there, names it in at_bound (std withheld) and converges; the independent
    optimizer (zone_minimum.py, with the same bound) does not move the answer. Not claimed: that the
    other springs are unbiased. With these readings (absolute sigma floor 1e-9 on readings that are
    near 0) the bound is seen in the data: kx23 comes out 16 % high, chi2/dof 35
    (docs/joint-models.md)."""
    from zone_minimum import ZoneResidual, check_minimum

    cube = fj.example("cube").with_load_layout("both", cases=20, seed=1)
    truth = fj.with_joint_model(cube, "rigid-zone", zone=[ZONE])
    d = json.loads(truth.to_json())
    d["joints"][0]["parameters"][0] = 1e12
    truth = fj.Model.from_json(json.dumps(d), "rigid kx12")
    meas = fj.simulate(truth, "all", noise=0.05, seed=2, floor=(1e-9, 1e-9))
    r = fj.identify(fj.with_joint_model(cube, "rigid-zone"), meas)
    xyz = {n["id"]: np.array(n["xyz"]) for n in d["nodes"]}
    els = {e["id"]: e for e in d["elements"]}
    sec = d["sections"][0]
    ref = max(sec["E"] * max(sec["Iy"], sec["Iz"]) / np.linalg.norm(xyz[els[b]["nodes"][1]] - xyz[els[b]["nodes"][0]])
              for b in d["joints"][0]["branches"])
    assert r["values"][0] == pytest.approx(1e4 * ref, rel=1e-12)
    assert "J7.kx12" in r["at_bound"] and r["std"][0] is None  # withheld: None, never NaN (issue 25 item 14)
    assert all(x is None for x in r["covariance"][0]) and _nan_free(r) == []
    assert r["converged"], r["notes"]
    assert ZoneResidual(r, meas).hi[0] == pytest.approx(np.log(1e4 * ref))
    c = check_minimum(r, meas)
    assert c["relative_reduction"] < 1e-6 and c["max_move_in_std"] < 0.05, c


def test_a_zone_to_the_interface_and_one_6n_joint_matrix_fit_the_shell_joints_exactly(knee, tjoint):
    """The physics the rigid-zone models miss (docs/joint-models.md, "What the shell region is"):
    the generator ties shells to beams by rigid links at each interface, so the shell region,
    condensed, is one symmetric 6(n-1) x 6(n-1) compliance on the free interfaces. Fitted by linear
    least squares (tests/python/full_joint_check.py: OpenSeesPy for the rigid-region beam model,
    NumPy for the fit; none of flexjoint's code) to the noise-free readings of 12 load cases it
    leaves round-off (chi2/dof < 1e-10), an unconstrained fit comes out symmetric (Betti) and
    positive definite, the design has full rank, and the noisy fit (unconstrained, and kept
    positive definite) and the held-out cases, counted with the estimate's own std, are at the
    noise level (chi2 within 4 standard deviations of the chi-square distribution)."""
    import full_joint_check as fjc

    gen = fjc._generator()
    for d in (knee, tjoint):
        # the knee also with unit loads at its free arm's interface and mid-point (the shell truth
        # solved again): the far-end C predicts them to round-off, so such loads add nothing
        r = fjc.check(gen, str(d.parent), d.name, 12, other_loads=d is knee)
        if d is knee:
            assert r["noise_free"]["other_load_points_misfit_rel"] < 1e-9, r["noise_free"]
        nf, noisy = r["noise_free"], r["noisy"]
        assert r["clamped_arm_difference_rel"] < 1e-8, r
        assert nf["rank"] == nf["design_columns"] == r["parameters"]
        assert nf["chi2_dof"] < 1e-10, nf
        assert nf["unconstrained_asymmetry"] < 1e-8 and nf["C_eigenvalues_min_max"][0] > 0, nf
        # the rigid region alone is far off: the region's flexibility is what C carries
        assert r["rigid_region_chi2_dof_noise_free"] > 100, r
        assert abs(noisy["chi2_dof"] - 1) < 4 * np.sqrt(2 / noisy["dof"]), noisy
        # kept positive definite (C = L L^T) it is still at the noise level
        assert abs(noisy["spd"]["chi2_dof"] - 1) < 4 * np.sqrt(2 / noisy["dof"]), noisy["spd"]
        n_held = r["held_out_cases"] * len(gen.sensor_labels(gen.structures()[d.name]))
        assert abs(noisy["held_out_rms_with_parameter_std"] ** 2 - 1) < 4 * np.sqrt(2 / n_held), noisy


def test_more_load_cases_make_the_cubes_coupled_zone_identifiable_but_not_noise_level(tmp_path):
    """Load design on the shell cube corner (n = 8, `--cases 32`; the first 16 cases are those of the
    default data): the generator loads the two free far ends only, so 12 cases already span every
    interface wrench, but with 12 the coupled matrix with a rigid zone is refused by the
    identifiability check (noisy readings); with 24 the same fit is identified and converges, and
    removes most of the uncoupled zone's misfit, but its chi2/dof stays far above the noise (noise-
    free too: a model error, docs/joint-models.md, "Load design")."""
    subprocess.run([sys.executable, os.path.join(HERE, "shell_joints", "generate.py"), "--out", str(tmp_path),
                    "--structures", "cubecorner", "--levels", "4,8", "--cases", "32", "--seed", "1"], check=True,
                   capture_output=True, timeout=900)
    d = tmp_path / "cubecorner"
    model = fj.load(str(d / "model.json"))
    meas, exact = fj.read_csv(str(d / "meas.csv")), fj.read_csv(str(d / "exact.csv"))
    m = fj.with_joint_model(fj.with_joint_model(model, "coupled"), "rigid-zone")
    with pytest.raises(fj.IdentifiabilityError, match="cannot determine the combination"):
        fj.identify(m, _split(meas, model.case_names[:12]))
    r = fj.identify(m, _split(meas, model.case_names[:24]))
    r0 = fj.identify(m, _split(exact, model.case_names[:24]))
    u = fj.identify(fj.with_joint_model(model, "rigid-zone"), _split(meas, model.case_names[:24]))
    assert r["converged"] and r0["converged"], (r["notes"], r0["notes"])
    assert r["chi2"] < 0.01 * u["chi2"]
    assert r["chi2"] / r["dof"] > 1 + 10 * np.sqrt(2 / r["dof"]), r["chi2"] / r["dof"]
    assert r0["chi2"] / r0["dof"] > 1, r0["chi2"] / r0["dof"]


def test_the_knees_coupled_zone_fit_reaches_the_minimum_that_the_compliance_finds(knee):
    """Why the zone fit represents a coupled matrix by its compliance (docs/joint-models.md,
    "Iterations"): from the estimator's point after 5 iterations, MINPACK's Levenberg-Marquardt
    (scipy, its own column scaling, the independent check's residual) in the coupled matrix's
    entries does not reach the estimator's converged chi2 in 600 evaluations (a crawl that is the
    parametrization's, not the damping's), while in the entries of its compliance C = K^-1 it gets
    there in at most 100. The estimator, in the compliance's Cholesky factor, ends at that chi2 or
    below (before this stop, in K_c's entries, it ended 8e-8 of chi2 above it)."""
    sys.path.insert(0, os.path.join(HERE, "..", "..", "docs", "scripts"))
    from zone_iterations import compare

    out = compare(str(knee), "rigid-zone-coupled", start=5, max_nfev=600)
    est = out["estimator"]
    assert est["converged"], est
    assert out["stiffness"]["chi2"] > est["chi2"] * (1 + 1e-6), out
    assert out["compliance"]["nfev"] <= 100, out
    assert est["chi2"] <= out["compliance"]["chi2"] * (1 + 1e-9), out


def test_the_full_joint_fits_the_shell_joints_as_the_independent_check_does(knee, tjoint):
    """The full joint (docs/joint-models.md, "The full joint") is the model the independent check
    above fits with NumPy: flexjoint's estimator, from the region of the beam model, must reach
    what that check reaches on the same readings. Noise-free: round-off (chi2/dof < 1e-12), and
    converged. Noisy (12 of the 16 cases fitted): the check's minimum over positive definite
    compliances (its `spd` fit, scipy on C = L L^T) to 1e-3 of chi2, never below its
    unconstrained minimum, and the same held-out error (within 2 %)."""
    import full_joint_check as fjc

    gen = fjc._generator()
    for d in (knee, tjoint):
        ref = fjc.check(gen, str(d.parent), d.name, 12)
        model = fj.with_joint_model(fj.load(str(d / "model.json")), "full")
        meas, exact = fj.read_csv(str(d / "meas.csv")), fj.read_csv(str(d / "exact.csv"))
        fit, hold = model.case_names[:12], model.case_names[12:]
        r0 = fj.identify(model, _split(exact, fit))
        assert r0["converged"] and r0["chi2"] / r0["dof"] < 1e-12, (d.name, r0["chi2"], r0["notes"])
        r = fj.identify(model, _split(meas, fit))
        assert r["converged"], (d.name, r["notes"])
        # the unconstrained minimum is not positive definite (the check's finding): the note says
        # the estimate is against the bound
        assert any("ends against its bound" in n for n in r["notes"]), (d.name, r["notes"])
        assert r["dof"] == ref["noisy"]["dof"]
        spd = ref["noisy"]["spd"]["chi2_dof"] * r["dof"]
        assert abs(r["chi2"] - spd) <= 1e-3 * spd, (d.name, r["chi2"], spd)
        assert r["chi2"] >= ref["noisy"]["chi2"] * (1 - 1e-9), (d.name, r["chi2"], ref["noisy"]["chi2"])
        fitted = fj.with_joint_model(model, "full", [r["values"]])
        held = _split(meas, hold)
        U = fj.solve(fitted)["displacements"]
        z = [(row[4] - U[fitted.dof_index(row[1], row[3], row[2]), fitted.case_names.index(row[0])]) / row[5]
             for row in held.rows]
        rms = float(np.sqrt(np.mean(np.square(z))))
        assert rms == pytest.approx(ref["noisy"]["spd"]["held_out_rms_vs_noisy"], rel=0.02), d.name
        # the conversion reproduces the beam model: same chi2 at the start, to 1e-10
        def chi2(m, rows):
            U = fj.solve(m)["displacements"]
            return float(sum(((row[4] - U[m.dof_index(row[1], row[3], row[2]), m.case_names.index(row[0])]) / row[5])
                             ** 2 for row in rows))

        beams = fj.load(str(d / "model.json"))
        assert chi2(model, meas.rows) == pytest.approx(chi2(beams, meas.rows), rel=1e-10)
        # the paper's model on the same readings is far off (the knee's is not even identifiable)
        if d is tjoint:
            base = fj.identify(fj.load(str(d / "model.json")), _split(meas, fit))
            # about 25 at its maximum-likelihood point (earlier releases stalled above 100)
            assert base["chi2"] / base["dof"] > 10


def test_cli_identify_full_joint(tjoint, tmp_path):
    out = tmp_path / "full.json"
    r = _cli("identify", str(tjoint / "model.json"), str(tjoint / "meas.csv"), "--joint-model", "full",
             "--out", str(out))
    assert "full model" in r.stderr
    res = json.loads(out.read_text())
    assert res["joints"]["J1"]["model"] == "full"
    assert len(res["joints"]["J1"]["parameters"]) == 78
    assert res["converged"] and res["chi2"] / res["dof"] < 1.5
    # the compliance entries with their std (the honest uncertainties of a full joint)
    assert len(res["compliance"]) == 78 and res["compliance"]["J1.c1_1"]["std"] > 0
    assert "compliance entries" in r.stderr
    # the bound is active on these readings: the stiffness std are withheld, the compliance's kept
    assert any("ends against its bound" in n for n in res["notes"])
    assert len(res["at_bound"]) == 78 and res["joints"]["J1"]["parameters"]["k1_1"]["std"] is None
    # exporting the fitted model keeps its load cases and sensors
    _cli("export", str(tjoint / "model.json"), "--result", str(out), "--format", "json", "--out",
         str(tmp_path / "fitted.json"))
    fitted = json.loads((tmp_path / "fitted.json").read_text())
    assert fitted["joints"][0]["model"] == "full" and len(fitted["load_cases"]) == 16 and fitted["sensors"]
    # compare: the complex (full) model goes first; swapped files are refused by name
    unc = tmp_path / "unc.json"
    _cli("identify", str(tjoint / "model.json"), str(tjoint / "meas.csv"), "--out", str(unc))
    swapped = subprocess.run([sys.executable, "-m", "flexjoint.cli", "compare", str(tjoint / "model.json"), str(unc),
                              str(out), "--level", "assembly"], check=False, capture_output=True, text=True,
                             timeout=600)
    assert swapped.returncode == 2 and "swap" in swapped.stderr and "full" in swapped.stderr


def test_what_the_full_joint_does_not_take_is_named():
    cube = fj.example("cube")
    # the cube loads and measures its joint's node, which is inside a full joint's region
    with pytest.raises(fj.ModelError, match="centre of the full joint 'J7'"):
        fj.with_joint_model(cube, "full")
    with pytest.raises(fj.InputError, match="zone= does not apply"):
        fj.with_joint_model(cube, "full", zone=[[0.01, 0.01, 0.01]])
    d = json.loads(cube.to_json())
    d["load_cases"] = json.loads(cube.with_load_layout("away", cases=20).to_json())["load_cases"]
    d["sensors"] = {"far": [{"node": n, "dof": c} for n in (2, 3, 4, 5, 6, 8) for c in
                            ("ux", "uy", "uz", "rx", "ry", "rz")]}
    full = fj.with_joint_model(fj.Model.from_json(json.dumps(d)), "full")
    assert json.loads(full.info_json())["joints"][0]["model"] == "full"
    meas = fj.simulate(full, sensors="far", noise=0.05, seed=1)
    with pytest.raises(fj.JointError, match="full joint, which the diagnosis does not take"):
        fj.diagnose(full, meas)
    with pytest.raises(fj.JointError, match="'J7' is a full joint, which the diagnosis"):
        fj.diagnose(full, meas, baseline="rigid-zone")
    with pytest.raises(fj.JointError, match="'J7' is a full joint.*no conversion to the uncoupled model"):
        fj.with_joint_model(full, "uncoupled")
    with pytest.raises(fj.JointError, match="full joint, which the rigid-zone fit does not take"):
        fj.identify(full, meas, kt=True)
    # compare converts for flexibilities only: the bundled cube, which loads and measures node 7,
    # compares a full result with an uncoupled one at assembly level
    # (exact readings: from these away-only loads a noisy fit of the cube's full joint is often refused at
    # its estimate, docs/joint-models.md)
    exact = fj.simulate(full, sensors="far", noise=0.0)
    ra = fj.result_json(full, fj.identify(full, exact))
    rb = fj.result_json(cube, fj.identify(cube, exact))
    out = fj.compare.assembly_level(cube, ra, rb)
    assert out["energy_complex"] > 0 and out["energy_simple"] > 0 and len(out["loaded_dofs"]) == 18
    from flexjoint.interop import to_bdf, to_opensees

    with pytest.raises(fj.JointError, match="full joint model is not exported to Nastran"):
        to_bdf(full)
    with pytest.raises(fj.JointError, match="the full joint model has no exact OpenSees element"):
        to_opensees(full)


def test_compare_a_full_result_with_the_paper_model_at_assembly_level(tjoint):
    """Assembly-level MDSE between a full and an uncoupled result on the shell T-joint: the
    loaded DOFs (the branches' far nodes) are matched by label in the two models, and both
    energies equal 1/2 f^T C f with each model's flexibility computed here from unit-load solves
    (one load case per loaded DOF, fj.solve), not by the comparison's own flexibility call. The
    joint level refuses a full result by name, and the tree's infinitely flexible joint (a
    mechanism) is reported as such instead of an energy."""
    model = fj.load(str(tjoint / "model.json"))
    meas = fj.read_csv(str(tjoint / "meas.csv"))
    full = fj.with_joint_model(model, "full")
    ra = fj.result_json(full, fj.identify(full, meas))
    rb = fj.result_json(model, fj.identify(model, meas))
    out = fj.compare.assembly_level(model, ra, rb)
    assert "energy_flexible" not in out and "mechanism" in out["energy_flexible_note"]

    def flexibility(m, labels):
        d = json.loads(m.to_json())
        d["load_cases"] = [{"name": f"u{i}", "loads": [{"node": n, "dof": dof, "value": 1.0}]}
                           for i, (n, dof) in enumerate(labels)]
        mm = fj.Model.from_json(json.dumps(d))
        U = fj.solve(mm)["displacements"]
        return np.array([[U[mm.dof_index(n, dof), c] for c in range(len(labels))] for (n, dof) in labels])

    labels = [(int(s.split(".")[0][4:]), s.split(".")[1]) for s in out["loaded_dofs"]]
    f = np.asarray(out["load"])
    ka = [ra["joints"]["J1"]["parameters"][nm]["value"] for nm in full.joint_parameter_names(0)]
    kb = [rb["joints"]["J1"]["parameters"][nm]["value"] for nm in model.joint_parameter_names(0)]
    Ca = flexibility(fj.with_joint_model(full, "full", [ka]), labels)
    Cb = flexibility(fj.with_joint_model(model, "uncoupled", [kb]), labels)
    assert out["energy_complex"] == pytest.approx(0.5 * f @ Ca @ f, rel=1e-8)
    assert out["energy_simple"] == pytest.approx(0.5 * f @ Cb @ f, rel=1e-8)
    with pytest.raises(fj.JointError, match="full joint"):
        fj.compare.joint_level(ra, rb, model=model)


def test_the_rigid_zone_covariance_is_eq10_of_an_independent_jacobian():
    """The zone fit's covariance comes from the core (issue 22: no longer rebuilt in Python from
    std x correlation): Eq. 10, V = (J^T J)^-1 in the parameters' units, checked against the thin
    SVD of a central-difference Jacobian of the independent residual of zone_minimum.py (fj.solve
    alone) in ln k and l / L, mapped back by dk = k d(ln k), dl = L d(l/L). Withheld rows and
    columns (a parameter at its bound) are None; every other entry agrees to 1e-5 of
    sqrt(V_ii V_jj)."""
    from zone_minimum import ZoneResidual

    cube = fj.example("cube")
    truth = fj.with_joint_model(cube, "rigid-zone", zone=[[0.02, 0.03, 0.025]])
    meas = fj.simulate(truth, "all", noise=0.05, seed=1)
    r = fj.identify(fj.with_joint_model(cube, "rigid-zone"), meas)
    f = ZoneResidual(r, meas)
    x0, h = f.x0, 1e-6
    J = np.column_stack([(f(x0 + h * e) - f(x0 - h * e)) / (2 * h) for e in np.eye(len(x0))])
    _, s, vt = np.linalg.svd(J, full_matrices=False)
    cov_x = (vt.T / s**2) @ vt
    d = np.array([np.exp(x) if kind == "lnk" else b for (kind, _, _, b, _), x in zip(f.spec, x0)])
    ref = d[:, None] * cov_x * d[None, :]
    withheld = {i for i, s_ in enumerate(r["std"]) if s_ is None}
    assert not {i for i, n in enumerate(r["names"]) if ".zone" in n} & withheld
    for i, row in enumerate(r["covariance"]):
        for j, v in enumerate(row):
            if i in withheld or j in withheld:
                assert v is None
            else:
                assert abs(v - ref[i, j]) <= 1e-5 * np.sqrt(ref[i, i] * ref[j, j]), (r["names"][i], r["names"][j])
    assert np.allclose([r["std"][i] for i in range(len(d)) if i not in withheld],
                       [np.sqrt(ref[i, i]) for i in range(len(d)) if i not in withheld], rtol=1e-5)


def _full_parameters(model):
    """The upper triangle of the (first) full joint's K_f, as the model file holds it."""
    return np.array(json.loads(model.to_json())["joints"][0]["parameters"], float)


def _whitened(model, meas, k_upper):
    """L^-1 (y - h(K_f)) with V_m = L L^T (the simulated readings' covariance: non-diagonal, the
    reference-point scheme) and h from a forward solve of ``model`` with its first joint's K_f
    replaced by ``k_upper`` (row-major upper triangle): the residual of an independent fit."""
    import scipy.linalg as sl

    d = json.loads(model.to_json())
    d["joints"][0]["parameters"] = [float(v) for v in k_upper]
    m = fj.Model.from_json(json.dumps(d))
    U = fj.solve(m)["displacements"]
    e = np.array([row[4] - U[m.dof_index(row[1], row[3], row[2]), m.case_names.index(row[0])] for row in meas.rows])
    return sl.solve_triangular(np.linalg.cholesky(np.asarray(meas.V_m)), e, lower=True)


def test_a_full_joint_on_too_few_load_cases_is_fitted_on_what_the_readings_see(tmp_path):
    """``refuse_undetermined=False`` with a full joint (Rust ``covariance::finish``): four load
    cases on the cube's joint determine C_f w for the four wrenches w only, so (12-4)(13-4)/2 = 36
    of the 78 compliance directions are not seen (the closed form, tests/full_joint.rs). On noisy
    readings (8 seeds, 5 %): the default refuses by name; reported, each fit is at or below chi2
    at the true parameters (a forward solve, not the estimator), its dof are n - (78 - 36), and
    chi2/dof over the seeds averages 1 within 0.15 (3 sd of the mean of 8 x 102 dof; counted on
    78 parameters it would be 1.55); every stiffness std and the compliance std of the blind
    entries are None, and RESULT.json and the command line show them as withheld."""
    cube = fj.example("cube").with_load_layout("away", cases=4, seed=1)
    full = fj.with_joint_model(cube, "full")
    far = [(n, None, d) for n in (2, 3, 4, 5, 6, 8) for d in ("ux", "uy", "uz", "rx", "ry", "rz")]
    ratios = []
    for seed in range(1, 9):
        meas = fj.simulate(full, far, noise=0.05, seed=seed)
        with pytest.raises(fj.IdentifiabilityError, match="cannot determine the combination"):
            fj.identify(full, meas)
        r = fj.identify(full, meas, refuse_undetermined=False)
        n = len(meas.rows)
        assert r["dof"] == n - (78 - 36), r["dof"]
        at_truth = _whitened(full, meas, _full_parameters(full)) @ _whitened(full, meas, _full_parameters(full))
        assert r["chi2"] <= at_truth * (1 + 1e-9), (seed, r["chi2"], at_truth)
        assert any("36 of the 78 directions" in x for x in r["notes"]), r["notes"]
        assert len(r["not_determined"]) == 78 and all(s is None for s in r["std"])
        comp = r["compliance"]
        # generic load cases: no single compliance entry is determined, only C_f w for their wrenches
        assert len(comp["std"]) == 78 and all(s is None for s in comp["std"])
        assert not any("against its bound" in x for x in r["notes"]), r["notes"]
        assert all(v is None for i, s in enumerate(comp["std"]) if s is None for v in comp["covariance"][i])
        ratios.append(r["chi2"] / r["dof"])
    assert abs(float(np.mean(ratios)) - 1.0) < 0.15, ratios
    doc = fj.result_json(full, r)
    assert all(p["std"] is None and p["not_determined"] for p in doc["joints"]["J7"]["parameters"].values())
    assert any(e["std"] is None for e in doc["compliance"].values())
    # the command line: refused without the flag, reported with it
    model_path, meas_path = tmp_path / "full.json", tmp_path / "meas.csv"
    model_path.write_text(full.to_json())
    fj.write_csv(meas, str(meas_path))
    refused = subprocess.run([sys.executable, "-m", "flexjoint.cli", "identify", str(model_path), str(meas_path)],
                             check=False, capture_output=True, text=True, timeout=600)
    assert refused.returncode != 0 and "cannot determine" in refused.stderr
    out = _cli("identify", str(model_path), str(meas_path), "--report-undetermined", "--out", str(tmp_path / "r.json"))
    assert "(not seen)" in out.stderr and "36 of the 78 directions" in out.stderr
    assert json.loads((tmp_path / "r.json").read_text())["dof"] == len(meas.rows) - 42


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_undetermined_full_joint_reaches_scipys_maximum_likelihood_fit(seed):
    """The design above (36 of 78 directions blind) against an independent maximum-likelihood fit:
    SciPy ``least_squares`` (``trf``, Jacobian by finite differences) over K_f = L L^T in the 78
    entries of its Cholesky factor (every trial point positive definite; flexjoint fits the
    compliance in another factor), each residual a forward solve whitened by V_m. flexjoint's
    chi2 is at or below SciPy's (measured: below by 6e-5 to 3.4e-4; allowed 1e-6 above, well
    inside the issue's 0.01), equals the chi2 of a forward solve at its reported K_f (so the
    reported estimate is the fitted point), and the two fits predict the readings alike (measured
    within 0.009 sd per reading; allowed 0.02): where the parameters are not determined, the
    fitted response is."""
    from scipy.optimize import least_squares

    cube = fj.example("cube").with_load_layout("away", cases=4, seed=1)
    full = fj.with_joint_model(cube, "full")
    far = [(n, None, d) for n in (2, 3, 4, 5, 6, 8) for d in ("ux", "uy", "uz", "rx", "ry", "rz")]
    meas = fj.simulate(full, far, noise=0.05, seed=seed)
    r = fj.identify(full, meas, refuse_undetermined=False)
    assert r["converged"], r["stop_reason"]
    iu, il = np.triu_indices(12), np.tril_indices(12)
    K0 = np.zeros((12, 12))
    K0[iu] = _full_parameters(full)
    K0 = K0 + np.triu(K0, 1).T
    L0 = np.linalg.cholesky(K0)
    scale = np.abs(L0[il]) + 1e-3 * np.abs(L0).max()

    def k_upper(x):
        L = np.zeros((12, 12))
        L[il] = x * scale
        return (L @ L.T)[iu]

    ref = least_squares(lambda x: _whitened(full, meas, k_upper(x)), L0[il] / scale, method="trf", x_scale="jac",
                        ftol=1e-12, xtol=1e-12, gtol=1e-12, max_nfev=400)
    assert ref.status > 0, ref.message
    chi2_ref = 2 * ref.cost
    assert r["chi2"] <= chi2_ref + 1e-6, (seed, r["chi2"], chi2_ref)
    w_fj = _whitened(full, meas, r["values"])
    assert w_fj @ w_fj == pytest.approx(r["chi2"], rel=1e-8)
    # whitened fitted readings within 0.02 sd of each other (the noise is 1 sd per reading)
    assert np.max(np.abs(w_fj - ref.fun)) < 0.02, np.max(np.abs(w_fj - ref.fun))


def _tee(load_node):
    """A T of square tubes (tests/full_joint.rs's tee), the chord clamped at x = -0.5, its joint a
    full joint; six load cases, one per DOF of node ``load_node`` (an interface), every DOF of every
    other node read."""
    dofs = ("ux", "uy", "uz", "rx", "ry", "rz")

    def shs(i, a, inertia):
        return {"id": i, "E": 2.1e11, "G": 8.08e10, "A": a, "Iy": inertia, "Iz": inertia, "J": 1.5 * inertia,
                "Asy": 0.42 * a, "Asz": 0.42 * a}

    xy = {1: (0, 0), 11: (-0.16, 0), 12: (-0.33, 0), 13: (-0.5, 0), 21: (0.16, 0), 22: (0.33, 0), 23: (0.5, 0),
          31: (0, 0.14), 32: (0, 0.37), 33: (0, 0.6)}
    chain = [(11, 1, 11, "chord"), (12, 11, 12, "chord"), (13, 12, 13, "chord"), (21, 1, 21, "chord"),
             (22, 21, 22, "chord"), (23, 22, 23, "chord"), (31, 1, 31, "branch"), (32, 31, 32, "branch"),
             (33, 32, 33, "branch")]
    m = {"format": "flexjoint.model/1", "name": "tee",
         "nodes": [{"id": i, "xyz": [x, y, 0.0]} for i, (x, y) in xy.items()],
         "sections": [shs("chord", 9.24e-4, 9.13e-7), shs("branch", 3.84e-4, 1.47e-7)],
         "elements": [{"id": i, "nodes": [a, b], "section": sec, "orientation": [0.0, 0.0, 1.0]}
                      for i, a, b, sec in chain],
         "supports": [{"node": 13, "fixed": list(dofs)}],
         "joints": [{"id": "J1", "node": 1, "branches": [11, 21, 31], "model": "uncoupled", "parameters": [3e4] * 9}],
         "load_cases": [{"name": f"c{d}", "loads": [{"node": load_node, "dof": d,
                                                     "value": 300.0 if d[0] == "u" else 30.0}]} for d in dofs],
         "sensors": {"far": [{"node": n, "dof": d} for n in (11, 12, 21, 22, 23, 31, 32, 33) for d in dofs]}}
    return fj.with_joint_model(fj.Model.from_json(json.dumps(m)), "full")


def test_the_compliance_entries_a_one_branch_test_determines_have_their_monte_carlo_std():
    """Loads at one branch's interface only (six cases): the tee's wrenches excite one 6-block of
    the joint's coordinates, so (12-6)(13-6)/2 = 21 compliance entries are blind and the other 57
    (that block and its cross entries) are determined one by one. Reported with
    ``refuse_undetermined=False`` at the exact readings: 57 std, 21 None, dof n - 57. Against
    Monte Carlo (120 noisy redraws at 1 %, each fitted): the empirical std of each reported entry
    within 0.7-1.3 of the predicted (the sampling sd of a std from 120 draws is 6.5 %), their median
    ratio within 0.9-1.1; every redraw converged."""
    full = _tee(31)
    exact = fj.simulate(full, "far", noise=0.0, weight_relative=0.01, floor=(1e-7, 1e-7))
    r0 = fj.identify(full, exact, refuse_undetermined=False)
    pred = np.array([np.nan if s is None else s for s in r0["compliance"]["std"]])
    seen = np.isfinite(pred)
    assert seen.sum() == 57 and r0["dof"] == len(exact.rows) - 57, (seen.sum(), r0["dof"])
    assert r0["converged"] and not any("against its bound" in x for x in r0["notes"]), r0["notes"]
    est = []
    for s in range(120):
        r = fj.identify(full, fj.simulate(full, "far", noise=0.01, floor=(1e-7, 1e-7), seed=100 + s),
                        refuse_undetermined=False)
        assert r["converged"], (s, r["notes"])
        assert [x is not None for x in r["compliance"]["std"]] == list(seen), s
        est.append(r["compliance"]["values"])
    ratio = np.std(np.array(est), axis=0, ddof=1)[seen] / pred[seen]
    assert 0.7 < ratio.min() and ratio.max() < 1.3, (ratio.min(), ratio.max())
    assert 0.9 < float(np.median(ratio)) < 1.1, np.median(ratio)


def test_a_gauge_at_a_full_joints_branch_end_and_one_at_its_far_node_are_two_gauges():
    """A rotation read at the tee's branch end (node 1, branch 31) and at the far node 31 read the
    same functional in the full joint's model (its region rigid, theta_b = theta_far) but are two
    gauges on the rig: both are kept, and the fit predicts them alike, where identify refused
    them as "measured twice" (found by a new-user test). The same label twice is still refused,
    and so are two labels of one point: on the uncoupled cube, node 7 ux with and without a
    branch (the joint's one translation)."""
    model = _tee_loaded()
    far = [(n, None, d) for n in (11, 12, 21, 22, 23, 31, 32, 33) for d in ("ux", "uy", "uz", "rx", "ry", "rz")]
    ends = [(1, 31, d) for d in ("rx", "ry", "rz")]
    meas = fj.simulate(model, far + ends, noise=0.01, floor=(1e-7, 1e-7), seed=4)
    r = fj.identify(model, meas)
    assert r["converged"] and r["dof"] == len(meas.rows) - 78, (r["stop_reason"], r["dof"])
    rows, sig = meas.rows, np.sqrt(np.diag(np.asarray(meas.V_m)))
    pred = {}
    w = np.linalg.cholesky(np.asarray(meas.V_m)) @ np.array(r["residuals"])
    for i, row in enumerate(rows):
        pred[(row[0], row[1], row[2], row[3])] = row[4] - w[i]
    for case in model.case_names:
        for d in ("rx", "ry", "rz"):
            a, b = pred[(case, 1, 31, d)], pred[(case, 31, None, d)]
            assert abs(a - b) <= 1e-9 * max(abs(a), 1e-12) + 1e-6 * sig.min(), (case, d, a, b)
    twice = fj.Measurements(list(rows) + [rows[-1]], None)
    with pytest.raises(fj.MeasurementError, match="measured twice"):
        fj.identify(model, twice)
    cube = fj.example("cube")
    one = fj.simulate(cube, [(7, None, "ux"), (8, None, "uy")], noise=0.05, seed=1)
    alias = [one.rows[0][:2] + (6,) + one.rows[0][3:]] + list(one.rows)
    with pytest.raises(fj.MeasurementError, match="measured twice"):
        fj.identify(cube, fj.Measurements(alias, None))


def test_too_few_readings_names_the_prior_only_where_the_estimator_takes_one():
    """Too few readings for the springs: the error names the prior that makes identify work; for a
    full joint, whose estimator refuses a prior, it does not (the review found the advice there)."""
    cube = fj.example("cube")
    few = fj.simulate(cube, [(7, None, "ux")], noise=0.05, seed=1, cases=3)
    with pytest.raises(fj.FlexjointError, match="more readings than parameters; a prior on the springs"):
        fj.identify(cube, few)
    assert len(fj.identify(cube, few, prior={"factor": 2.0})["values"]) == 9
    full = fj.with_joint_model(cube.with_load_layout("away", cases=20, seed=1), "full")
    few_full = fj.simulate(full, [(8, None, "ux")], noise=0.05, seed=1, cases=3)
    with pytest.raises(fj.FlexjointError, match="more readings than parameters") as e:
        fj.identify(full, few_full)
    assert "prior" not in str(e.value), str(e.value)


def _tee_loaded(scale_21=1.0, drop=None, second_joint=False):
    """The tee with unit load cases at both interfaces (21's scaled by ``scale_21``; ``drop``: the
    index of a case left out), and optionally an uncoupled joint J2 at node 12 of the chord."""
    d = json.loads(_tee(31).to_json())
    cases = [{"name": f"c{n}{dof}", "loads": [{"node": n, "dof": dof,
                                                "value": (300.0 if dof[0] == "u" else 30.0) * (scale_21 if n == 21 else 1)}]}
             for n in (21, 31) for dof in ("ux", "uy", "uz", "rx", "ry", "rz")]
    if drop is not None:
        cases.pop(drop)
    d["load_cases"] = cases
    if second_joint:
        d["joints"].append({"id": "J2", "node": 12, "branches": [12, 13], "model": "uncoupled", "parameters": [5e4] * 3})
        d["sensors"]["far"] = [s if s["node"] != 12 or s["dof"][0] == "u" else dict(s, branch=13)
                               for s in d["sensors"]["far"]]
    return fj.Model.from_json(json.dumps(d))


@pytest.mark.parametrize("scale", [1.0, 1e-7])
def test_one_blind_direction_is_one_whatever_the_scale_of_the_other_loads(scale):
    """Eleven unit load cases at the tee's two interfaces (one left out): the closed form leaves one
    blind direction (the left-out coordinate's diagonal compliance entry), whether the loads at
    one interface are scaled by 1e-7 or not (near-exact readings, sigma 1e-16): dof n - 77, 77
    compliance std reported. A column cut relative to the largest one, rather than at round-off,
    had withheld the whole scaled block."""
    model = _tee_loaded(scale, drop=0)
    meas = fj.simulate(model, "far", absolute=1e-16, seed=1)
    r = fj.identify(model, meas, refuse_undetermined=False)
    assert r["dof"] == len(meas.rows) - 77, r["dof"]
    assert sum(s is not None for s in r["compliance"]["std"]) == 77


def test_a_genuine_cone_edge_is_flagged_alike_with_and_without_the_option():
    """The tee with all twelve unit load cases at 5 %: identifiable, and its fits end against the
    positive definite cone's edge (the note); ``refuse_undetermined=False`` on this identifiable
    design gives the same fit, notes included."""
    model = _tee_loaded()
    for seed in range(3):
        meas = fj.simulate(model, "far", noise=0.05, floor=(1e-7, 1e-7), seed=seed)
        a, b = fj.identify(model, meas), fj.identify(model, meas, refuse_undetermined=False)
        assert any("against its bound" in n for n in a["notes"]), (seed, a["notes"])
        assert a["notes"] == b["notes"] and a["chi2"] == b["chi2"] and a["dof"] == b["dof"], seed


def _convex_reference(model, meas, solver="CLARABEL", floor=0.0):
    """The minimum of chi2 over positive semidefinite compliances, by a convex solver: the tee is a
    tree (the chord clamped, its joint's other branches free), so its readings are affine in the
    full joint's compliance C_f, h(C) = h0 + A vec(C - C0). A is built column by column from forward
    solves (``fj.solve``) at C0 + dC, dC one entry (checked affine to 1e-5 sd on a 30 % perturbation),
    and chi2 = ||L^-1 (y - h(C))||^2 (V_m = L L^T) is minimized by CVXPY (Clarabel) under C >= 0:
    no part of flexjoint's estimator. Returns that minimum, the unconstrained least-squares one and
    the optimum's eigenvalues (of C scaled by its start's diagonal), and chi2 of a forward solve at
    the optimum (None where its K cannot be formed): the check that the solver's value is one a
    compliance reaches. ``solver`` and ``floor`` (C >= floor in those units) for designs with
    blind directions, where Clarabel's value is not reproduced by the forward solve and SCS's is."""
    import cvxpy as cp
    import scipy.linalg as sl

    iu = np.triu_indices(12)

    def sym(v):
        M = np.zeros((12, 12))
        M[iu] = v
        return M + np.triu(M, 1).T

    def h(C):
        d = json.loads(model.to_json())
        d["joints"][0]["parameters"] = [float(v) for v in np.linalg.inv(C)[iu]]
        m = fj.Model.from_json(json.dumps(d))
        U = fj.solve(m)["displacements"]
        return np.array([U[m.dof_index(r[1], r[3], r[2]), m.case_names.index(r[0])] for r in meas.rows])

    C0 = np.linalg.inv(sym(_full_parameters(model)))
    h0 = h(C0)
    A = np.empty((len(h0), 78))
    for w, (i, j) in enumerate(zip(*iu)):
        step = 1e-3 * np.sqrt(C0[i, i] * C0[j, j])
        E = np.zeros((12, 12))
        E[i, j] = E[j, i] = step
        A[:, w] = (h(C0 + E) - h0) / step
    L = np.linalg.cholesky(np.asarray(meas.V_m))
    R = np.random.default_rng(0).standard_normal((12, 12))
    R = (R + R.T) / np.abs(np.linalg.eigvalsh(R + R.T)).max()
    root = sl.sqrtm(C0).real
    P = 0.3 * root @ R @ root
    assert np.max(np.abs(sl.solve_triangular(L, h0 + A @ P[iu] - h(C0 + P), lower=True))) < 1e-5
    B = sl.solve_triangular(L, A, lower=True)
    b = sl.solve_triangular(L, np.array([r[4] for r in meas.rows]) - h0, lower=True)
    D = np.diag(np.sqrt(np.diag(C0)))
    X = cp.Variable((12, 12), symmetric=True)
    C = D @ X @ D
    dc = cp.hstack([C[i, j] - C0[i, j] for i, j in zip(*iu)])
    problem = cp.Problem(cp.Minimize(cp.sum_squares(B @ dc - b)), [X >> floor * np.eye(12)])
    if solver == "CLARABEL":
        problem.solve(solver="CLARABEL", tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
    else:
        problem.solve(solver=solver)
    z = np.linalg.lstsq(B, b, rcond=None)[0]
    C_opt = D @ ((X.value + X.value.T) / 2) @ D
    try:
        e = sl.solve_triangular(L, np.array([r[4] for r in meas.rows]) - h(C_opt), lower=True)
        verified = float(e @ e)
    except (fj.FlexjointError, np.linalg.LinAlgError):
        verified = None
    return problem.value, float(np.sum((B @ z - b) ** 2)), np.linalg.eigvalsh(X.value), verified


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_fit_on_the_cone_edge_reaches_the_convex_minimum(seed):
    """The cone-edge fits above against an independent reference: the minimum of chi2 over
    positive semidefinite compliances by a convex solver (``_convex_reference``). The edge is
    active (the unconstrained least-squares minimum lies 0.56-3.9 below, and the convex
    optimum's smallest eigenvalue is below 1e-6 of the next); flexjoint's chi2 is within 2e-8 of
    chi2 of it (measured: -7e-9 to +8e-9 relative, the solver's own accuracy), certified
    converged. Its compliance floor, C_start/1e8, costs nothing measurable."""
    model = _tee_loaded()
    meas = fj.simulate(model, "far", noise=0.05, floor=(1e-7, 1e-7), seed=seed)
    r = fj.identify(model, meas)
    cvx, unconstrained, eig, _ = _convex_reference(model, meas)
    assert unconstrained < cvx - 0.1 and eig[0] < 1e-6 * eig[1], (unconstrained, cvx, eig[:2])
    assert r["converged"], r["stop_reason"]
    assert abs(r["chi2"] - cvx) <= 2e-8 * cvx, (seed, r["chi2"], cvx)


def test_a_full_joint_with_blind_directions_near_the_cone_edge_reaches_the_convex_minimum():
    """The tee loaded at one interface (21 compliance directions blind) with an uncoupled joint J2
    on the chord, held at given springs, so that chi2 is convex in C_f: a redraw (seed 102) whose
    fit approached the cone's edge along the seen directions and crept there, 0.08 of chi2 above
    the convex minimum after 300 iterations. The fit now moves the compliance along its blind
    directions when it nears the edge (compliance.rs, `centred_in_blind`; chi2 unchanged; the
    note says so): within 0.01 of the minimum by SCS (C >= 1e-6 in its scaled units, the value
    checked by a forward solve at SCS's compliance to 1e-6) after the same 300 iterations
    (measured 0.006 above it, not yet certified converged; 1000 iterations go 0.004 below it,
    SCS's own accuracy)."""
    d = json.loads(_tee_loaded(second_joint=True).to_json())
    d["load_cases"] = [c for c in d["load_cases"] if c["loads"][0]["node"] == 31]
    meas = fj.simulate(fj.Model.from_json(json.dumps(d)), "far", noise=0.01, floor=(1e-7, 1e-7), seed=102)
    # J2 held where the fit of both joints put it (its springs 5e4 in the truth)
    d["joints"][1].update(parameters=[49861.71886299463, 50221.55833753686, 49808.205693934746], known=True)
    model = fj.Model.from_json(json.dumps(d))
    r = fj.identify(model, meas, refuse_undetermined=False, max_iterations=300)
    value, _, _, verified = _convex_reference(model, meas, solver="SCS", floor=1e-6)
    assert verified is not None and abs(verified - value) < 1e-6 * value, (value, verified)
    assert abs(r["chi2"] - verified) <= 0.01, (r["chi2"], verified)
    assert any("was moved" in n for n in r["notes"]), r["notes"]


def test_a_second_joint_beside_an_undetermined_full_joint_keeps_its_monte_carlo_std():
    """An uncoupled joint J2 on the chord beside the tee's full joint loaded at one branch (21
    compliance entries blind, every stiffness entry of J1 withheld): J2's three springs keep a
    finite std, and over redraws at 1 % the empirical std is close to it (a withheld
    J1 row must not carry NaN into J2 through the map to the stiffness entries). 40 redraws (the
    sampling sd of a std is 11 %: within 0.6-1.5); the driver reaches its 300-iteration limit in
    11 of these fits (13 before the compliance was moved along its blind directions near the
    cone's edge, which lowered chi2 in 13 redraws by up to 0.19 and raised it in none, at most by
    3.9e-9), creeping
    towards the edge, which J2's springs do not share."""
    model = _tee_loaded(second_joint=True)
    d = json.loads(model.to_json())
    d["load_cases"] = [c for c in d["load_cases"] if c["loads"][0]["node"] == 31]
    model = fj.Model.from_json(json.dumps(d))
    exact = fj.simulate(model, "far", noise=0.0, weight_relative=0.01, floor=(1e-7, 1e-7))
    r0 = fj.identify(model, exact, refuse_undetermined=False)
    j2 = [i for i, n in enumerate(r0["names"]) if n.startswith("J2.")]
    pred = np.array([r0["std"][i] for i in j2], dtype=float)
    assert len(j2) == 3 and np.all(np.isfinite(pred)) and len(r0["not_determined"]) == 78, r0["not_determined"]
    est = [[fj.identify(model, fj.simulate(model, "far", noise=0.01, floor=(1e-7, 1e-7), seed=100 + s),
                        refuse_undetermined=False)["values"][i] for i in j2] for s in range(40)]
    ratio = np.std(np.array(est), axis=0, ddof=1) / pred
    assert np.all((0.6 < ratio) & (ratio < 1.5)), ratio


def test_with_joint_model_writes_what_it_is_given_and_refuses_what_does_not_apply():
    cube = fj.example("cube")
    d = json.loads(cube.to_json())
    xyz = {n["id"]: np.array(n["xyz"], float) for n in d["nodes"]}
    ends = {e["id"]: e["nodes"] for e in d["elements"]}
    branches = d["joints"][0]["branches"]
    zoned = json.loads(fj.with_joint_model(cube, "rigid-zone").to_json())["joints"][0]
    # the default zone: a quarter of each branch member (numpy from the node coordinates)
    want = [0.25 * np.linalg.norm(xyz[ends[b][0]] - xyz[ends[b][1]]) for b in branches]
    assert np.allclose(zoned["zone"], want, rtol=1e-15, atol=0)
    assert zoned["parameters"] == d["joints"][0]["parameters"]
    # identify's advice for the rigid-zone estimator's start: with_joint_model(..., parameters=, zone=)
    k = [1e4 * (i + 1) for i in range(9)]
    start = json.loads(fj.with_joint_model(cube, "rigid-zone", parameters={"J7": k},
                                           zone=[[0.01, 0.02, 0.03]]).to_json())["joints"][0]
    assert start["parameters"] == k and start["zone"] == [0.01, 0.02, 0.03]
    with pytest.raises(fj.InputError, match="kind='uncoupled'.*zone= gives rigid-zone lengths"):
        fj.with_joint_model(cube, "uncoupled", zone=[[0.01, 0.02, 0.03]])
    with pytest.raises(fj.InputError, match="parameters has 2 entries, expected one per joint"):
        fj.with_joint_model(cube, "coupled", [None, None])
    with pytest.raises(fj.InputError, match="no joint 'J8'"):
        fj.with_joint_model(cube, "coupled", {"J8": k})
    with pytest.raises(fj.InputError, match="joint model 'zone' is not"):
        fj.with_joint_model(cube, "zone")
    # the converted parameters name the joint they belong to
    with pytest.raises(fj.JointError, match="joint 'J7'.*expected 9 parameters, got 2"):
        fj.with_joint_model(cube, "uncoupled", [[1.0, 2.0]])


def test_with_joint_model_reads_every_per_joint_shape():
    import types

    four = fj.example("cube").with_joints("all")
    ids = four.joint_ids
    base = json.loads(fj.with_joint_model(four, "coupled").to_json())["joints"]
    # None for a joint (in a mapping or a list) is "not given": converted, as when absent
    assert json.loads(fj.with_joint_model(four, "coupled", {ids[1]: None}).to_json())["joints"] == base
    assert json.loads(fj.with_joint_model(four, "coupled", [None] * len(ids)).to_json())["joints"] == base
    # any Mapping, by id or by index
    k = base[0]["parameters"]
    k2 = [2 * v for v in k]
    for given in (types.MappingProxyType({ids[0]: k2}), {0: k2}):
        out = json.loads(fj.with_joint_model(four, "coupled", given).to_json())["joints"]
        assert out[0]["parameters"] == k2 and out[1:] == base[1:]
    with pytest.raises(fj.InputError, match=f"joint '{ids[0]}' is named twice"):
        fj.with_joint_model(four, "coupled", {ids[0]: k2, 0: k2})
    with pytest.raises(fj.InputError, match="parameters: joint index 9 out of range"):
        fj.with_joint_model(four, "coupled", {9: k2})
    with pytest.raises(fj.InputError, match="parameters has 0 entries, expected one per joint"):
        fj.with_joint_model(four, "coupled", [])
    with pytest.raises(fj.InputError, match="baseline must be a string"):
        fj.diagnose(four, fj.simulate(four, "joint", cases=2, seed=1), baseline=1)
