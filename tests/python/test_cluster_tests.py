"""The verdict's cluster beyond the chi2 rule (docs/diagnosis.md, "the cluster"): Vuong's test
(`cluster_alpha`, off by default) and Cox's parametric bootstrap (`cluster_bootstrap`, 0.05 by
default).
Each adds families to the chi2 rule's cluster, never removes one; each reports its statistic
per first-step refit; bad levels are named errors from the core."""

import flexjoint as fj
import pytest
from test_joint_region import _zone_truth


@pytest.fixture(scope="module")
def zone_case():
    truth = _zone_truth(0.15)
    meas = fj.simulate(truth, "joint", noise=0.05, seed=11, cases=10)
    cube = fj.example("cube")
    # The chi2 rule alone: both tests off.
    return cube, meas, fj.diagnose(cube, meas, seed=11, draws=500, cluster_bootstrap=0)


def _ok_first(rep):
    return [r for r in rep["refits"] if r["step"] == 0 and r["status"] == "ok"]


def test_off_when_zero_on_by_default(zone_case):
    cube, meas, rep = zone_case
    assert all(r["cox_p"] is None for r in rep["refits"])
    assert {"cluster_alpha", "cluster_bootstrap"} <= set(fj.DIAGNOSE_OPTIONS)
    on = fj.diagnose(cube, meas, seed=11, draws=500)
    assert any(r["cox_p"] is not None for r in on["refits"])


@pytest.mark.parametrize("option", ["cluster_bootstrap", "cluster_alpha"])
def test_a_test_adds_to_the_chi2_rule_and_says_why(zone_case, option):
    cube, meas, base = zone_case
    rep = fj.diagnose(cube, meas, seed=11, draws=500, **{option: 0.05})
    v, v0 = rep["verdict"], base["verdict"]
    assert v["effect"] == v0["effect"]
    assert set(v0["cluster"]) <= set(v["cluster"]), (v0["cluster"], v["cluster"])
    best = next(r for r in _ok_first(rep) if r["effect"] == v["effect"] and r["variant"] == v["variant"])
    if option == "cluster_bootstrap":
        assert best["cox_p"] is None
        others = [r for r in _ok_first(rep) if r is not best and r["chi2_drop"] > 0]
        assert others and all(r["cox_p"] is not None and 0 < r["cox_p"] <= 1 for r in others), others
        # The rule as stated: a refit not rejected at the level is in the cluster.
        for r in others:
            if r["cox_p"] > 0.05:
                assert r["effect"] in v["cluster"], (r, v["cluster"])
        for fam in set(v["cluster"]) - set(v0["cluster"]):
            assert any(fam in why and "Cox's test" in why for why in v["cluster_reasons"]), v["cluster_reasons"]
        # Far worse refits are rejected: p at the Monte Carlo floor 1/(draws + 1).
        worst = max(others, key=lambda r: r["chi2"])
        if worst["chi2"] > best["chi2"] + 1000:
            assert worst["cox_p"] == pytest.approx(1 / 501)
    else:
        assert any(r["vuong_z"] is not None for r in _ok_first(rep))


@pytest.mark.parametrize("option,value", [("cluster_bootstrap", 1.5), ("cluster_bootstrap", -0.1),
                                          ("cluster_alpha", 2.5)])
def test_bad_levels_are_named(zone_case, option, value):
    cube, meas, _ = zone_case
    with pytest.raises(fj.InputError, match=f"{option} = {value} must be in"):
        fj.diagnose(cube, meas, draws=200, **{option: value})
