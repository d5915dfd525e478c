"""The diagnosis on blind truths (tests/python/blind.py): false alarms near the nominal level,
in-cluster accuracy well above chance, the gap closing on held-out load cases; the report's
schema, HTML, and bad input. Seeds are fixed; tolerances are stated per test. (The grading on
data this project's code did not generate is tests/python/test_diagnose_independent.py.)"""

import json
import math

import blind
import flexjoint as fj
import numpy as np
import pytest
import scipy.stats

# The own-generator study (tests/python/blind.py) was designed on loads far from the joint: the
# cube with that layout (the bundled cube before issue 9, draw for draw). The independent data
# (test_diagnose_independent.py) load the joint's branch ends directly.
NOMINAL = fj.example("cube").with_load_layout("away", cases=20, seed=1)
DRAWS = 500


def _diag(truth, seed, **kw):
    meas = blind.measure(NOMINAL, truth, seed)
    return fj.diagnose(NOMINAL, meas, draws=DRAWS, seed=seed, **kw), meas


def test_false_alarms_near_the_nominal_level():
    """40 data sets without a hidden effect, alpha = 0.05. Under a calibrated test the number
    of alarms is Binomial(40, 0.05): P(X >= 7) = 0.014, so at most 6 alarms are allowed. And
    the baseline chi-square p-values are uniform under the null (Kolmogorov-Smirnov against
    U(0, 1), SciPy, rejected only below 0.001): a noise model that is off shows here first."""
    from scipy import stats

    rng = np.random.default_rng(101)
    alarms, p_values = 0, []
    for _ in range(40):
        truth = blind.make_truth(NOMINAL, "none", rng)
        rep, _ = _diag(truth, int(rng.integers(1 << 30)), loo=False)
        alarms += rep["gap_detected"]
        p_values.append(rep["p_value"])
    assert alarms <= 6
    assert stats.kstest(p_values, "uniform").pvalue > 1e-3, sorted(p_values)


def test_in_cluster_accuracy_well_above_chance_and_gap_closes_on_held_out_cases():
    """Three blind truths per effect class (10 classes including the detailed joint, which is
    outside the library), 5% noise, 20 load cases. Chance level for naming the class is about
    1/11; we require in-cluster accuracy >= 0.7 and a smaller leave-one-case-out prediction
    error after adaptation in >= 80% of the adapted cases."""
    rng = np.random.default_rng(202)
    hits, total, closed, adapted = 0, 0, 0, 0
    for cls in blind.CLASSES[1:]:
        for _ in range(3):
            truth = blind.make_truth(NOMINAL, cls, rng)
            rep, _ = _diag(truth, int(rng.integers(1 << 30)))
            out = blind.outcome(truth, rep)
            _check_refit_records(rep)
            hits += out["in_cluster"]
            total += 1
            steps = rep["shrinkage"]["steps"]
            if steps and steps[0]["loo_before"] and steps[-1]["loo_after"]:
                adapted += 1
                closed += steps[-1]["loo_after"]["normalized"] < steps[0]["loo_before"]["normalized"]
    assert hits / total >= 0.7, (hits, total)
    assert adapted >= 20 and closed / adapted >= 0.8, (closed, adapted)


def _check_refit_records(rep):
    """Invariants of the exact adaptation: an adopted effect lowered chi2 by a refit that ran,
    every failed refit says why, and the held-out folds are counted."""
    for st in rep["shrinkage"]["steps"]:
        assert st["method"] == "exact" and st["chi2_drop"] > 0, st
        for key in ("loo_before", "loo_after"):
            h = st[key]
            if h is not None:
                assert h["folds_used"] + h["folds_skipped"] == len(h["folds"])
                assert all(f["reason"] for f in h["folds"] if not f["used"])
    for r in rep["refits"]:
        assert r["status"] in ("ok", "failed"), r
        assert (r["status"] == "ok") == (r["chi2"] is not None)
        assert r["status"] == "ok" or r["reason"], r
        if r["status"] == "ok" and r["added_parameters"] > 0 and 0 < r["chi2_drop"] < 1000:
            # the likelihood-ratio log p against SciPy's chi2 (where its sf does not underflow)
            want = scipy.stats.chi2.logsf(r["chi2_drop"], r["added_parameters"])
            assert r["lr_log_p_value"] == pytest.approx(want, rel=1e-8, abs=1e-12), r
    # A refit starts at the model without the effect when its first-order start ends above it
    # (restart from the null effect; the joints also from the baseline estimate itself), and
    # only accepts steps that lower chi2: none ends more than 1% above the baseline.
    chi2_0 = rep["shrinkage"]["chi2_initial"]
    for r in rep["refits"]:
        if r["step"] == 0 and r["status"] == "ok":
            assert r["chi2"] <= 1.01 * chi2_0, (r["effect"], r["location"], r["chi2"], chi2_0, r["notes"])
    assert (rep["adapted_model"] is None) == (not rep["shrinkage"]["steps"])
    _check_adoption_rule(rep)


def _check_adoption_rule(rep):
    """The first adopted effect is, of the first step's refits whose likelihood-ratio p is below
    alpha / (refits that ran), the one with the smallest p (docs/diagnosis.md, "Fourth pass");
    with none of them significant nothing is adopted."""
    alpha = rep["alpha"]
    ran = [r for r in rep["refits"] if r["step"] == 0 and r["status"] == "ok"]
    significant = [r for r in ran if r["chi2_drop"] > 0 and r["lr_log_p_value"] < math.log(alpha / len(ran))]
    steps = rep["shrinkage"]["steps"]
    if not ran:
        return
    if not significant:
        assert not steps, steps
        return
    best = min(significant, key=lambda r: (r["lr_log_p_value"], r["bic"]))
    assert steps, "a significant refit and nothing adopted"
    got = (steps[0]["effect"], steps[0]["location"], steps[0]["variant"])
    (adopted,) = [r for r in significant if (r["effect"], r["location"], r["variant"]) == got]
    over = [n for n in adopted["notes"] if n.startswith("adopted over ")]
    if over:
        # Two causes this test cannot tell apart, decided by their posterior odds
        # (src/diagnose/odds.rs): the likelihood ratio's choice is the one named, of another
        # family, and of the smaller Laplace evidence.
        assert over[0].startswith(f"adopted over {best['effect']} ({best['location']})"), (over, best)
        assert best["effect"] != adopted["effect"] and adopted["odds_over"] == best["effect"]
        assert adopted["log_evidence"] > best["log_evidence"], (adopted, best)
    else:
        assert got == (best["effect"], best["location"], best["variant"]), (got, best)
        assert adopted["odds_over"] is None


def test_adapted_model_refits_to_the_reported_chi2(tmp_path):
    """The adapted model is a plain model file: written, read back and identified on the same
    readings it reproduces the report's final chi2 to 1e-6 (three seeds)."""
    rng = np.random.default_rng(77)
    for seed in (11, 12, 13):
        truth = blind.make_truth(NOMINAL, "support_flexibility", rng)
        rep, meas = _diag(truth, seed, loo=False)
        assert rep["shrinkage"]["steps"], rep["verdict"]
        path = tmp_path / f"adapted{seed}.json"
        path.write_text(rep["adapted_model"].to_json())
        res = fj.identify(fj.load(str(path)), meas)
        assert res["chi2"] == pytest.approx(rep["shrinkage"]["chi2_final"], rel=1e-6)


def test_two_hidden_effects_are_both_adopted():
    """Six truths with two hidden effects of different classes (tests/python/blind.py PAIRABLE):
    both locations must appear among the adopted effects in at least 4 of the 6."""
    rng = np.random.default_rng(303)
    both = 0
    for _ in range(6):
        first, second = blind.make_two(NOMINAL, rng)
        rep, _ = _diag(second, int(rng.integers(1 << 30)), loo=False)
        adopted = " | ".join(rep["verdict"]["adopted"])
        both += (first.location in adopted) and (second.location in adopted)
    assert both >= 4, both


def test_singular_design_is_diagnosed_on_what_it_determines():
    """One load case cannot determine nine springs: identify refuses the design, naming them;
    the diagnosis answers on what the readings determine (issue 22: a clean case never raises),
    names the combinations they do not, and counts chi2's degrees of freedom on the rank."""
    one = fj.simulate(NOMINAL, "joint", cases=1, seed=2)
    with pytest.raises(fj.IdentifiabilityError, match="J7"):
        fj.identify(NOMINAL, one)
    rep = fj.diagnose(NOMINAL, one, draws=200)
    undetermined = [n for n in rep["notes"] if "not determined by this test" in n]
    assert undetermined and all("J7" in n for n in undetermined)
    assert rep["dof"] == len(one.rows) - (9 - len(undetermined))
    assert not rep["gap_detected"]


def test_confounded_effects_are_reported_as_a_cluster():
    """A global load scale cannot be told from a global stiffness scale: the verdict must name
    both ('one of'). The cube has one section, so the section's stiffness factor scales every
    member; K(s E, s k) U = F is K(E, k) U = F / s, and the joint springs k are fitted, so once
    the springs' directions are projected out the two signals are exactly collinear: canonical
    correlation 1 (to 1e-6), whatever the clustering threshold."""
    rng = np.random.default_rng(7)
    truth = blind.make_truth(NOMINAL, "load_scale", rng)
    rep, _ = _diag(truth, 11)
    assert rep["gap_detected"]
    cl = set(rep["verdict"]["cluster"])
    assert {"load_scale", "member_stiffness_error"} <= cl
    entry = next(e for e in rep["ranking"] if e["effect"] == "load_scale")
    partner = next(m for m in entry["cluster_members"] if m["effect"] == "member_stiffness_error")
    assert partner["location"] == "section table1"
    assert partner["canonical_correlation"] == pytest.approx(1.0, abs=1e-6)


def test_report_schema_html_and_no_nan():
    rng = np.random.default_rng(3)
    truth = blind.make_truth(NOMINAL, "member_stiffness_error", rng)
    rep, _ = _diag(truth, 5)
    for key in ("gap_detected", "chi2", "dof", "p_value", "ranking", "verdict", "shrinkage", "families",
                "per_sensor", "per_node", "per_case", "per_type", "not_testable"):
        assert key in rep
    for e in rep["ranking"]:
        assert {"effect", "location", "statistic", "p_value", "cluster"} <= set(e)
    assert {f["effect"] for f in rep["families"]} == set(blind_families())
    json.dumps({**rep, "adapted_model": None}, allow_nan=False)  # raises on NaN or infinity
    assert rep["verdict"]["effect"] == "member_stiffness_error" and rep["verdict"]["location"] == truth.location
    page = fj.report_html(NOMINAL, rep)
    assert page.startswith("<!doctype html>") and page.count("<svg") == 1 and page.count("<canvas id='fj-view'") == 1
    assert "member stiffness error at element" in page


def blind_families():
    from flexjoint.diagnose import FAMILIES

    return FAMILIES


def test_score_statistic_predicts_the_chi2_drop_for_a_linear_effect():
    """For an effect that is exactly linear in d (a sensor gain), the score statistic at the
    baseline equals the chi2 drop of the refit to first order: within 10% at these sizes."""
    rng = np.random.default_rng(4)
    truth = blind.make_truth(NOMINAL, "sensor_gain", rng)
    rep, _ = _diag(truth, 9)
    s = rep["shrinkage"]["steps"][0]
    assert s["effect"] == "sensor_gain"
    assert s["chi2_drop"] == pytest.approx(s["score_statistic"], rel=0.1)


def test_bad_input_and_not_testable():
    meas = fj.simulate(NOMINAL, "joint", cases=10, seed=1)
    n = len(meas.rows)
    rep = fj.diagnose(NOMINAL, meas, draws=200, loo=False, families=["load_scale"],
                      custom=[("nothing", np.zeros((n, 1)))])
    assert any(e["location"] == "nothing" and "no sensitivity" in e["reason"] for e in rep["not_testable"])
    json.dumps({**rep, "adapted_model": None}, allow_nan=False)
    car = fj.example("car")
    with pytest.raises(fj.ModelError):
        fj.diagnose(car, meas)  # measurements of another model: node 7 branch 6 is not a car DOF
    with pytest.raises(fj.InputError, match="unknown effect family 'gremlins' \\(known: joint_coupling"):
        fj.diagnose(NOMINAL, meas, families=["gremlins"])
    with pytest.raises(fj.InputError, match=rf"'short' is 3 x 1 .*one row per reading \({n}\)"):
        fj.diagnose(NOMINAL, meas, custom=[("short", np.zeros((3, 1)))])
    with pytest.raises(fj.InputError, match="'empty' is .* x 0 .*at least one column"):
        fj.diagnose(NOMINAL, meas, custom=[("empty", np.zeros((n, 0)))])
    with pytest.raises(fj.InputError, match="draws"):
        fj.diagnose(NOMINAL, meas, draws=5)
    with pytest.raises(fj.InputError, match="draws = -5 must be a non-negative integer"):
        fj.diagnose(NOMINAL, meas, draws=-5)
    assert math.isfinite(rep["chi2"])


def test_thresholds_are_options_of_the_core():
    """The stages' thresholds are DiagnoseOptions, set by name and checked in the core; the
    family names come from the core too (the report names the same families)."""
    meas = fj.simulate(NOMINAL, "joint", cases=10, seed=1)
    assert set(fj.DIAGNOSE_OPTIONS) >= {"max_refits", "cluster_chi2", "loo_noise_level", "refit_max_iterations"}
    with pytest.raises(fj.InputError, match="unknown diagnosis option 'gremlins'.*max_refits") as unknown:
        fj.diagnose(NOMINAL, meas, draws=200, gremlins=1)
    with pytest.raises(fj.InputError, match="max_refits = 1.5 must be a whole number") as invalid:
        fj.diagnose(NOMINAL, meas, draws=200, max_refits=1.5)
    with pytest.raises(fj.InputError, match=r"cluster_alpha = 1.5 must be in \(0, 1\)") as level:
        fj.diagnose(NOMINAL, meas, draws=200, cluster_alpha=1.5)
    # The core's DiagnoseError (unknown option, invalid option) is raised as InputError itself.
    assert {type(e.value) for e in (unknown, invalid, level)} == {fj.InputError}
    with pytest.raises(fj.InputError, match="partial_share = 2 must be in"):
        fj.diagnose(NOMINAL, meas, draws=200, partial_share=2)
    with pytest.raises(fj.InputError, match="refit.max_iterations = 0"):
        fj.diagnose(NOMINAL, meas, draws=200, refit_max_iterations=0)
    with pytest.raises(fj.InputError, match="one_sided_locations = 0"):
        fj.diagnose(NOMINAL, meas, draws=200, one_sided_locations=0)
    rep = fj.diagnose(NOMINAL, meas, draws=200, loo=False)
    assert {f["effect"] for f in rep["families"]} <= set(fj.EFFECT_FAMILIES) | {"custom"}
    # A weakened member with no refits allowed: detected, but nothing can be adopted.
    truth = blind.make_truth(NOMINAL, "member_stiffness_error", np.random.default_rng(3))
    m = blind.measure(NOMINAL, truth, 3)
    none = fj.diagnose(NOMINAL, m, draws=200, loo=False, max_refits=0, refit_top=0)
    assert none["gap_detected"]
    assert none["refits"] == [] and none["verdict"]["adopted"] == []
    assert none["verdict"]["status"] == "unidentified"


def test_whole_family_statistic_is_an_option():
    """`family_statistic_max_columns` (100 by default) decides which families are tested whole:
    a family above it has a null statistic, rank and p with the reason; the limit comes from
    the core (bad values are its named error), and nothing else in the report depends on it."""
    meas = fj.simulate(NOMINAL, "joint", cases=10, seed=1)
    assert "family_statistic_max_columns" in fj.DIAGNOSE_OPTIONS
    with pytest.raises(fj.InputError, match="family_statistic_max_columns = -1 must be a whole number"):
        fj.diagnose(NOMINAL, meas, draws=200, family_statistic_max_columns=-1)
    off = fj.diagnose(NOMINAL, meas, draws=200, loo=False, family_statistic_max_columns=0)
    on = fj.diagnose(NOMINAL, meas, draws=200, loo=False, family_statistic_max_columns=10**9)
    tested = [f for f in off["families"] if f["testable"] > 0]
    assert tested
    for f in tested:
        assert f["family_statistic"] is None and f["family_rank"] is None and f["family_p_raw"] is None
        assert "family_statistic_max_columns = 0" in f["family_statistic_not_computed"]
    for f in (f for f in on["families"] if f["testable"] > 0):
        assert f["family_statistic_not_computed"] is None
        assert f["family_statistic"] >= 0 and f["family_rank"] >= 1 and 0 <= f["family_p_raw"] <= 1
    keys = ("family_statistic", "family_rank", "family_p_raw", "family_statistic_not_computed")

    def strip(rep):
        return json.dumps({**rep, "families": [{k: v for k, v in f.items() if k not in keys} for f in rep["families"]],
                           "adapted_model": None, "provenance": None}, sort_keys=True, default=str)

    assert strip(off) == strip(on)
    assert "not computed" in fj.report_html(NOMINAL, off)


def test_cli_diagnose_options_and_baseline(tmp_path):
    """`flexjoint diagnose --option NAME=VALUE` reaches the core's options (an unknown name is a
    named error, exit 2) and `--baseline rigid-zone` diagnoses against the identified zone."""
    import subprocess
    import sys

    meas = fj.simulate(fj.example("cube"), "all", cases=10, seed=1)  # the CLI's "cube"
    fj.write_csv(meas, str(tmp_path / "m.csv"))

    def cli(*argv):
        return subprocess.run([sys.executable, "-m", "flexjoint.cli", "diagnose", "cube", str(tmp_path / "m.csv"),
                               "--draws", "200", "--no-loo", *argv], check=False, capture_output=True, text=True,
                              timeout=600)

    ok = cli("--option", "max_refits=2", "--baseline", "rigid-zone", "--out", str(tmp_path / "r.json"))
    assert ok.returncode == 0, ok.stderr
    rep = json.loads((tmp_path / "r.json").read_text())
    assert rep["baseline"]["joint_model"] == "rigid-zone" and "held fixed" in " ".join(rep["notes"])
    bad = cli("--option", "gremlins=1")
    assert bad.returncode == 2 and "unknown diagnosis option 'gremlins'" in bad.stderr and "Traceback" not in bad.stderr
    bad = cli("--option", "max_refits")
    assert bad.returncode == 2 and "NAME=NUMBER" in bad.stderr


def test_the_separators_option_is_named_and_checked():
    assert "separators" in fj.DIAGNOSE_OPTIONS
    meas = fj.simulate(NOMINAL, "away", noise=0.05, seed=3)
    with pytest.raises(fj.InputError, match="separators = 2 must be 0 or 1"):
        fj.diagnose(NOMINAL, meas, draws=100, separators=2)
    with pytest.raises(fj.InputError, match="prior_odds = 2 must be 0 or 1"):
        fj.diagnose(NOMINAL, meas, draws=100, prior_odds=2)
    # A switch is given as True as well as 1 (a stricter number parser briefly refused a bool).
    on = fj.diagnose(NOMINAL, meas, draws=100, separators=True, prior_odds=True)
    assert on["verdict"] == fj.diagnose(NOMINAL, meas, draws=100, separators=1, prior_odds=1)["verdict"]
