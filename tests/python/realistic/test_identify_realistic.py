"""fj.identify on realistic rig layouts of the car (issue 22), graded against the independent
SciPy maximum-likelihood fit of this folder's generator (`generate.ml_fit`: `least_squares`,
method "trf", in ln k within ln k_nom ± ln 1e6, nominal + 4 random starts). The generator was
written without reading the estimator; the seeds below are the first ones of each rig, not
chosen by outcome.

On these layouts most of J1's nine springs are poorly determined or not determined at all
(translational gauges away from the joint, 1-3 inclinometers): the regime where the paper's
damped Gauss-Newton stopped short of the minimum in every redraw."""

import importlib.util
import sys
from pathlib import Path

import flexjoint as fj
import numpy as np
import pytest

_spec = importlib.util.spec_from_file_location("realistic_generate", Path(__file__).with_name("generate.py"))
gen = importlib.util.module_from_spec(_spec)
sys.modules["realistic_generate"] = gen
_spec.loader.exec_module(gen)

SEEDS = [("torsion", s) for s in range(3)] + [("bending", s) for s in range(3)]


def _fit(rig, seed, **kw):
    case = gen.draw(seed, rig=rig)
    return case, fj.identify(case.nominal, case.readings, **kw)


@pytest.mark.parametrize("rig, seed", SEEDS)
def test_identify_reaches_the_maximum_likelihood_fit(rig, seed):
    """chi2 within 0.01 of SciPy's best (or below), and `converged` certified: the scaled
    projected gradient at most 1e-6."""
    case, r = _fit(rig, seed)
    ref = gen.ml_fit(case, starts=4)
    assert r["chi2"] <= ref["chi2"] + 0.01, (r["chi2"], ref["chi2"], r["notes"])
    assert r["converged"] and r["stop_reason"] == "first-order", r["notes"]
    assert r["optimality"] <= 1e-6


def test_held_springs_withhold_their_std_and_free_the_dof():
    """A spring held at its bound (a factor 1e6 from nominal) has no std (NaN, never a number made
    up), is said to be not determined by this test (not an unmodelled effect), and chi2's degrees
    of freedom count the free parameters only. Over the six layouts of SEEDS, at least one holds
    some (which ones end held rather than far out in a flat tail, within 1e-4 of the same chi2,
    depends on where the restarts stop)."""
    with_held = 0
    for rig, seed in SEEDS:
        case, r = _fit(rig, seed)
        names = list(r["names"])
        held = [names.index(n) for n in r["at_bound"]]
        # dof = n − rank: the free parameters less the directions not determined at all.
        free_dof = case.n_readings - (len(names) - len(held))
        assert free_dof <= r["dof"] <= free_dof + len(r["not_determined"])
        assert not any("unmodelled" in n for n in r["notes"])
        free = [i for i in range(len(names)) if i not in held and names[i] not in r["not_determined"]]
        assert all(r["std"][i] is not None and np.isfinite(r["std"][i]) for i in free)
        if not held:
            continue
        with_held += 1
        for i in held:
            assert r["std"][i] is None and all(v is None for v in r["covariance"][i])  # withheld, never NaN
            ratio = r["values"][i] / case.nominal_parameters[i]
            assert ratio == pytest.approx(1e6, rel=1e-6) or ratio == pytest.approx(1e-6, rel=1e-6)
        assert any("not determined by this test" in n for n in r["notes"])
        doc = fj.result_json(case.nominal, r)
        for n in r["at_bound"]:
            jid, p = n.split(".", 1)
            assert doc["joints"][jid]["parameters"][p]["std"] is None
    assert with_held >= 1, with_held


def test_the_prior_gives_the_map_estimate_of_an_independent_fit():
    """With prior={"factor": F}: the MAP estimate equals SciPy's minimum of the data chi2 plus the
    prior rows ((ln k − ln k_nom)/ln F), and its posterior std equals the SVD of the stacked
    whitened Jacobian (independent finite differences)."""
    from scipy.optimize import least_squares

    case = gen.draw(0, rig="torsion")
    F = 2.0
    r = fj.identify(case.nominal, case.readings, prior={"factor": F})
    y, s = gen.readings_vector(case)
    x0 = np.log(case.nominal_parameters)

    def resid(x):
        return np.concatenate([(y - gen.responses(case, np.exp(x))) / s, (x0 - x) / np.log(F)])

    ref = least_squares(resid, x0, method="trf", jac="3-point", xtol=1e-12, ftol=1e-12, gtol=1e-12)
    x_ref = ref.x
    assert r["converged"] and not r["at_bound"]
    np.testing.assert_allclose(np.log(r["values"]), x_ref, atol=2e-3)
    chi2_data = float(np.sum(((y - gen.responses(case, np.exp(x_ref))) / s) ** 2))
    assert r["chi2"] == pytest.approx(chi2_data, abs=1e-3)
    _, sv, Vt = np.linalg.svd(ref.jac, full_matrices=False)
    sd_ref = np.sqrt(np.sum((Vt.T / sv) ** 2, axis=1))
    np.testing.assert_allclose(np.asarray(r["std"], dtype=float) / np.asarray(r["values"]), sd_ref, rtol=2e-2)


def test_own_prior_factors_give_the_map_estimate_of_an_independent_fit():
    """prior={"factor": F, "factors": {...}}: the joint's springs get its factor, one spring its own
    (which wins over its joint's); the MAP estimate equals SciPy's minimum of the data chi2 plus
    the prior rows with each spring's own sigma, the posterior std the SVD of that stacked
    Jacobian, on a layout where most springs are poorly determined (so the prior decides them)."""
    from scipy.optimize import least_squares

    case = gen.draw(1, rig="torsion")
    names = fj.identify(case.nominal, case.readings, prior={"factor": 2.0})["names"]
    one = names[4]
    factors = {"J1": 1.5, one: 4.0}
    r = fj.identify(case.nominal, case.readings, prior={"factor": 2.0, "factors": factors})
    sig = np.array([np.log(4.0) if n == one else np.log(1.5) for n in names])
    y, s = gen.readings_vector(case)
    x0 = np.log(case.nominal_parameters)

    def resid(x):
        return np.concatenate([(y - gen.responses(case, np.exp(x))) / s, (x0 - x) / sig])

    ref = least_squares(resid, x0, method="trf", jac="3-point", xtol=1e-12, ftol=1e-12, gtol=1e-12)
    assert r["converged"] and not r["at_bound"]
    np.testing.assert_allclose(np.log(r["values"]), ref.x, atol=2e-3)
    _, sv, Vt = np.linalg.svd(ref.jac, full_matrices=False)
    sd_ref = np.sqrt(np.sum((Vt.T / sv) ** 2, axis=1))
    np.testing.assert_allclose(np.asarray(r["std"], dtype=float) / np.asarray(r["values"]), sd_ref, rtol=2e-2)
    # the spring's own prior is the wider one: its posterior is wider than under its joint's alone
    joint_only = fj.identify(case.nominal, case.readings, prior={"factor": 2.0, "factors": {"J1": 1.5}})
    i = names.index(one)
    assert r["std"][i] / r["values"][i] > joint_only["std"][i] / joint_only["values"][i]
    assert any(f"own factors: J1 1.5, {one} 4" in n for n in r["notes"]), r["notes"]


def test_posterior_intervals_cover_truths_drawn_from_the_prior():
    """Truths drawn from the prior itself (ln k ~ N(ln k_nom, ln² F)), readings simulated on one
    rig layout, MAP fit: the 95 % posterior intervals of ln k cover the truth in 0.95 of
    parameters. 60 redraws x 9 springs; the band 0.92-0.98 is about ±3 binomial sd of 540
    intervals (they are correlated within a redraw, so the band is not tighter)."""
    case = gen.draw(1, rig="bending")
    F = 2.0
    rng = np.random.default_rng(2026)
    k_nom = np.asarray(case.nominal_parameters)
    sensors = case.nominal.sensor_set("rig")
    hits = []
    for i in range(60):
        k = k_nom * np.exp(rng.normal(0.0, np.log(F), k_nom.size))
        meas = fj.simulate(case.nominal, sensors, parameters=[k], noise=0.01, floor=(1e-5, 1e-5), seed=100 + i,
                           reference=False)
        r = fj.identify(case.nominal, meas, prior={"factor": F})
        assert r["converged"], r["notes"]
        sd = np.asarray(r["std"], dtype=float) / np.asarray(r["values"])
        hits.extend(np.abs(np.log(r["values"]) - np.log(k)) <= 1.96 * sd)
    coverage = float(np.mean(hits))
    assert 0.92 <= coverage <= 0.98, coverage


def test_bad_priors_are_named_errors():
    case = gen.draw(0, rig="torsion")
    for bad in ({"factor": 1.0}, {"factor": -2.0}, {"factor": float("nan")}):
        with pytest.raises(fj.InputError, match="prior factor"):
            fj.identify(case.nominal, case.readings, prior=bad)
    with pytest.raises(fj.InputError, match="prior"):
        fj.identify(case.nominal, case.readings, prior={"F": 2.0})
    with pytest.raises(fj.InputError, match="prior"):
        fj.identify(case.nominal, case.readings, prior={"factor": 2.0}, damped=False)
    # own factors: a key naming no joint or spring, a factor out of range, a shape that is not a mapping
    with pytest.raises(fj.InputError, match=r"prior factors = 'J9': must be a joint id or a parameter name"):
        fj.identify(case.nominal, case.readings, prior={"factor": 2.0, "factors": {"J9": 3.0}})
    with pytest.raises(fj.InputError, match=r"prior factor = 0.5 \(of 'J1'\)"):
        fj.identify(case.nominal, case.readings, prior={"factor": 2.0, "factors": {"J1": 0.5}})
    with pytest.raises(fj.InputError, match="prior factors must be a dict"):
        fj.identify(case.nominal, case.readings, prior={"factor": 2.0, "factors": [("J1", 3.0)]})
    with pytest.raises(fj.InputError, match="prior must be a dict"):
        fj.identify(case.nominal, case.readings, prior={"factors": {"J1": 3.0}})


def test_the_command_line_takes_a_prior_and_writes_the_stop_reason(tmp_path):
    """`flexjoint identify MODEL MEAS --prior-factor F`: the same MAP estimate as the API, and
    RESULT.json carries stop_reason and the withheld std as null."""
    import json
    import subprocess

    case = gen.draw(0, rig="torsion")
    gen.write(case, str(tmp_path))
    out = tmp_path / "result.json"
    r = subprocess.run([sys.executable, "-m", "flexjoint.cli", "identify", str(tmp_path / "model.json"),
                        str(tmp_path / "readings.csv"), "--prior-factor", "2", "--out", str(out)],
                       capture_output=True, text=True, check=False, timeout=300)
    assert r.returncode == 0, r.stderr
    doc = json.loads(out.read_text())
    api = fj.identify(case.nominal, fj.read_csv(str(tmp_path / "readings.csv")), prior={"factor": 2.0})
    assert doc["stop_reason"] == api["stop_reason"] == "first-order"
    got = [doc["joints"]["J1"]["parameters"][n.split(".", 1)[1]]["value"] for n in api["names"]]
    np.testing.assert_allclose(got, api["values"], rtol=1e-12)
    assert any("maximum a-posteriori" in n for n in doc["notes"])
    # --prior-for: a spring's own factor, the same MAP estimate as the API's
    r = subprocess.run([sys.executable, "-m", "flexjoint.cli", "identify", str(tmp_path / "model.json"),
                        str(tmp_path / "readings.csv"), "--prior-factor", "2", "--prior-for", f"{api['names'][0]}=4",
                        "--out", str(tmp_path / "own.json")], capture_output=True, text=True, check=False, timeout=300)
    assert r.returncode == 0, r.stderr
    own = fj.identify(case.nominal, fj.read_csv(str(tmp_path / "readings.csv")),
                      prior={"factor": 2.0, "factors": {api["names"][0]: 4.0}})
    doc = json.loads((tmp_path / "own.json").read_text())
    got = [doc["joints"]["J1"]["parameters"][n.split(".", 1)[1]]["value"] for n in own["names"]]
    np.testing.assert_allclose(got, own["values"], rtol=1e-12)
    assert not np.allclose(own["values"], api["values"], rtol=1e-6)
    bad = subprocess.run([sys.executable, "-m", "flexjoint.cli", "identify", str(tmp_path / "model.json"),
                          str(tmp_path / "readings.csv"), "--prior-for", "J1=4"],
                         capture_output=True, text=True, check=False, timeout=300)
    assert bad.returncode == 2 and "--prior-for needs --prior-factor" in bad.stderr, bad.stderr
    twice = subprocess.run([sys.executable, "-m", "flexjoint.cli", "identify", str(tmp_path / "model.json"),
                            str(tmp_path / "readings.csv"), "--prior-factor", "2", "--prior-for", "J1=4",
                            "--prior-for", "J1=3"], capture_output=True, text=True, check=False, timeout=300)
    assert twice.returncode == 2 and "J1 given more than once" in twice.stderr, twice.stderr
    plain = fj.result_json(case.nominal, fj.identify(case.nominal, case.readings))
    for n in plain["at_bound"] + plain["not_determined"]:
        jid, p = n.split(".", 1)
        assert plain["joints"][jid]["parameters"][p]["std"] is None


@pytest.mark.parametrize("rig, seed", SEEDS)
def test_a_spring_not_determined_is_not_also_poorly_determined(rig, seed):
    """A direction the readings do not see at all is "not determined" (std withheld), not
    "poorly determined" with a std of millions of percent: the two lists are disjoint, the
    poorly-determined note names none of the withheld springs, and every spring of it has a
    finite std (found by a new-user test, where J1.kz23 was both). With a prior (factor 100, wide
    enough that springs stay poorly determined) the note's advice is a narrower prior, not "a
    prior"."""
    case, r = _fit(rig, seed, refuse_undetermined=False)
    assert not set(r["not_determined"]) & set(r["poorly_determined"]), (r["not_determined"], r["poorly_determined"])
    note = next((n for n in r["notes"] if n.startswith("poorly determined")), "")
    named = note.split(":", 1)[1].split("(", 1)[0] if note else ""
    assert not any(n in named.replace(",", " ").split() for n in r["not_determined"]), note
    idx = {n: i for i, n in enumerate(r["names"])}
    assert all(r["std"][idx[n]] is not None for n in r["poorly_determined"])
    p = fj.identify(case.nominal, case.readings, prior={"factor": 100.0})
    advice = [n for n in p["notes"] if n.startswith("poorly determined")]
    assert advice and all("even with the prior" in n and "a narrower prior" in n and ", a prior," not in n
                          for n in advice), p["notes"]
