"""The diagnosis' exact refit (Rust ``diagnose::refit``: variable projection, θ on the
estimator's trust-region driver) against an independent SciPy fit of the same changed model, on
realistic rig layouts where several of J1's springs are poorly determined (issue 22: every
estimator, the refit included, checked against a reference fit).

The effect is the load-cell scale (``load_scale``: every load times e^θ). Statics is linear in
the loads, so the changed model's readings are e^θ h(k), h the nominal model's: the reference
minimizes ‖(y − e^θ h(k))/σ‖² over (ln k, θ) with ``least_squares(method="trf")`` in the same box
as the refit (ln k within ln k_nom ± ln 1e6, θ within ln 0.1 .. ln 10), from the nominal start
and random ones, h from ``fj.solve`` as the generator computes it. Nothing of the diagnosis' code
is used for the reference. The seeds are the generator's first ones with a load-scale truth, not
chosen by outcome."""

import importlib.util
import math
import sys
from pathlib import Path

import flexjoint as fj
import numpy as np
import pytest
from scipy.optimize import least_squares

_spec = importlib.util.spec_from_file_location("realistic_generate", Path(__file__).with_name("generate.py"))
gen = importlib.util.module_from_spec(_spec)
sys.modules.setdefault("realistic_generate", gen)
_spec.loader.exec_module(gen)


def _reference(case, starts: int, seed: int) -> float:
    """The least chi2 of the load-scaled model over (ln k, θ) found from the nominal start and
    ``starts`` random ones (k_nom × 2^U(−2, 2), θ ~ U(−0.1, 0.1)), each polished by restarts
    until chi2 stops falling."""
    y, s = gen.readings_vector(case)
    k_nom = case.nominal_parameters
    lo = np.r_[np.log(k_nom) - math.log(1e6), math.log(0.1)]
    hi = np.r_[np.log(k_nom) + math.log(1e6), math.log(10.0)]

    def resid(z):
        return (y - math.exp(z[-1]) * gen.responses(case, np.exp(z[:-1]))) / s

    rng = np.random.default_rng(seed)
    z0s = [np.r_[np.log(k_nom), 0.0]]
    z0s += [np.r_[np.log(k_nom) + math.log(2.0) * rng.uniform(-2, 2, k_nom.size), rng.uniform(-0.1, 0.1)]
            for _ in range(starts)]
    best = math.inf
    for z in z0s:
        prev = math.inf
        for _ in range(4):
            res = least_squares(resid, np.clip(z, lo + 1e-9, hi - 1e-9), bounds=(lo, hi), method="trf",
                                ftol=1e-12, xtol=1e-12, gtol=1e-12, max_nfev=3000)
            z, now = res.x, float(np.sum(res.fun ** 2))
            if prev - now <= 1e-10 * now:
                break
            prev = now
        best = min(best, now)
    return best


@pytest.mark.parametrize("seed", range(4))
def test_load_scale_refit_reaches_the_reference_fit(seed):
    case = gen.draw(seed, rig="any", effect="load_scale")
    rep = fj.diagnose(case.nominal, case.readings, families=["load_scale"], loo=False, draws=200,
                      separators=0)
    recs = [r for r in rep["refits"] if r["effect"] == "load_scale" and r["status"] == "ok"]
    if not rep["gap_detected"]:
        assert not recs  # no gap, no refit: nothing to compare
        pytest.skip("no gap reported on this redraw: the diagnosis refits nothing")
    assert recs, rep["refits"]
    ref = _reference(case, starts=3, seed=seed)
    chi2 = min(r["chi2"] for r in recs)
    # At or below the reference (0.01: the estimator's own tolerance against SciPy, issue 22).
    assert chi2 <= ref + 0.01, (chi2, ref, [r["notes"] for r in recs])
    # A refit said to be converged is never short of the reference.
    for r in recs:
        if r["converged"]:
            assert r["chi2"] <= ref + 0.01, (r["chi2"], ref, r["notes"])
