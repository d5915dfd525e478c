"""Two causes this test cannot tell apart, decided by their posterior odds (src/diagnose/odds.rs).

The car has one section: a load-cell scale s on every load and the section's modulus times 1/s
change the readings alike once the joint springs are refitted, and their exact refits reach χ²
that differ by the noise. Under the library's prior sds (load scale 0.05, member stiffness 0.1)
a small factor is more probable as a load scale, a large one as a modulus error. Checked here:

* load-scale truths of the independent realistic generator (x 1.03-1.06, seeds where the
  modulus refit reached the lower χ²): the verdict is `load_scale`, with the modulus in the
  cluster and the odds in its reason; with `prior_odds=0` the likelihood ratio alone names
  the modulus (the coin the odds replace);
* the same rigs with the one section's E x 0.85 instead: the verdict stays
  `member_stiffness_error`, load scale in the cluster (the rule follows the size, it does not
  prefer a family);
* each refit's `log_evidence` against the Laplace formula computed here in NumPy from the
  report's own fitted factor, its std and χ².
"""

import importlib.util
import json
import math
import sys
from pathlib import Path

import flexjoint as fj
import pytest

_spec = importlib.util.spec_from_file_location("realistic_generate_po", Path(__file__).with_name("generate.py"))
gen = importlib.util.module_from_spec(_spec)
sys.modules["realistic_generate_po"] = gen
_spec.loader.exec_module(gen)

PRIOR_SD = {"load_scale": 0.05, "member_stiffness_error": 0.1}


def _laplace(refit: dict) -> float:
    """ln Z of a one-factor refit: −½χ² + ln N(f − 1; 0, τ²) + ln f + ½ ln 2π + ln σ_θ, with
    θ = ln f and σ_θ = std(f) / f (the delta method the report's std came from)."""
    (fit,) = refit["fitted"]
    f, sd_f = fit["value"], fit["std"]
    tau = PRIOR_SD[refit["effect"]]
    ln_prior = -0.5 * ((f - 1) / tau) ** 2 - math.log(tau) - 0.5 * math.log(2 * math.pi)
    return -0.5 * refit["chi2"] + ln_prior + math.log(f) + 0.5 * math.log(2 * math.pi) + math.log(sd_f / f)


def _one_factor(rep: dict, effect: str) -> dict:
    want = {"load_scale": (None, "global"), "member_stiffness_error": ("modulus only", "section beam")}[effect]
    (r,) = [r for r in rep["refits"] if r["step"] == 0 and r["effect"] == effect
            and (r["variant"], r["location"]) == want]
    return r


@pytest.mark.parametrize("seed", [4066, 4070])
def test_a_load_scale_tied_with_the_modulus_is_named_by_its_odds(seed):
    case = gen.draw(seed, rig="any", effect="load_scale")
    rep = fj.diagnose(case.nominal, case.readings, draws=300)
    off = fj.diagnose(case.nominal, case.readings, draws=300, prior_odds=0)
    v = rep["verdict"]
    assert v["effect"] == "load_scale", v
    assert v["cluster"][0] == "load_scale" and "member_stiffness_error" in v["cluster"]
    (why,) = [r for r in v["cluster_reasons"] if r.startswith("member_stiffness_error")]
    assert "posterior odds" in why and "for load_scale" in why
    # The coin the odds replace: the modulus refit reached the lower χ² on these seeds.
    ls, mod = _one_factor(rep, "load_scale"), _one_factor(rep, "member_stiffness_error")
    assert mod["chi2"] < ls["chi2"] < mod["chi2"] + 1.0
    assert off["verdict"]["effect"] == "member_stiffness_error"
    assert "load_scale" in off["verdict"]["cluster"]
    for r in (ls, mod):
        assert r["log_evidence"] == pytest.approx(_laplace(r), rel=1e-9, abs=1e-9)
    assert ls["log_evidence"] > mod["log_evidence"]
    assert any("adopted over member_stiffness_error" in n for n in ls["notes"])
    assert ls["odds_over"] == "member_stiffness_error" and mod["odds_over"] is None


def _section_modulus_truth(case, factor: float, seed: int) -> fj.Measurements:
    """The rig's clean truth with the one section's E times `factor`,
    measured on the rig's layout with the generator's noise model (1 % + 1e-5 floors)."""
    d = json.loads(case.truth_model.to_json())
    (sec,) = d["sections"]
    sec["E"] *= factor
    d.setdefault("sensors", {})["layout"] = [{"node": n, "dof": x}
                                             for n, x in case.layout["gauges"] + case.layout["inclinometers"]]
    truth = fj.Model.from_json(json.dumps(d))
    return fj.simulate(truth, "layout", noise=0.01, floor=(1e-5, 1e-5), reference=False, seed=seed)


@pytest.mark.parametrize("seed", [4066, 4070])
def test_a_large_section_modulus_error_stays_a_modulus_error(seed):
    case = gen.draw(seed, rig="any")  # the clean truth: its loads as the model says
    meas = _section_modulus_truth(case, 0.85, seed)
    rep = fj.diagnose(case.nominal, meas, draws=300)
    v = rep["verdict"]
    assert v["effect"] == "member_stiffness_error", v
    assert "load_scale" in v["cluster"]
    ls, mod = _one_factor(rep, "load_scale"), _one_factor(rep, "member_stiffness_error")
    assert mod["log_evidence"] > ls["log_evidence"]
    assert mod["fitted"][0]["value"] == pytest.approx(0.85, abs=0.03)
