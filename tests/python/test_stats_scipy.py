"""The chi-square tail probabilities of the Rust core (src/stats.rs, exposed as
``flexjoint._core.chi2_sf`` / ``chi2_log_sf``) graded against SciPy on a grid: dof 1..1000
(log-spaced) and tail probabilities from 0.5 down to 1e-300, at SciPy's quantiles (``isf`` for
the upper tail, ``ppf`` for the lower), and the log survival function beyond underflow against
closed forms (k = 1: erfc; even k: the finite Poisson sum).

Tolerances. Q(a, x) has relative condition number about x/2 in x, so representing x alone costs
up to ~(x/2)·1.1e-16 ≈ 2e-13 at the far end of the grid (x ≈ 3700); SciPy's own igamc is good to
a few 1e-14 on this grid. We require relative 1e-11 for the survival function and 1e-12 for the
log survival function (a relative error in ln p is an absolute one in p's exponent)."""

import math

import numpy as np
import pytest
from flexjoint import _core
from scipy import stats as scipy_stats  # a test dependency (the [test] extra): imported, never skipped
from scipy.special import gammaln, log_ndtr, logsumexp

DOFS = [1, 2, 3, 5, 7, 10, 20, 30, 50, 70, 100, 200, 300, 500, 700, 1000]
UPPER = [0.5, 0.1, 0.05, 0.01, 1e-3, 1e-5, 1e-8, 1e-12, 1e-20, 1e-30, 1e-50, 1e-75, 1e-100, 1e-150,
         1e-200, 1e-250, 1e-280, 1e-290, 1e-300]
SF_RTOL = 1e-11
LOG_RTOL = 1e-12


@pytest.mark.parametrize("k", DOFS)
def test_survival_function_at_scipy_upper_quantiles(k):
    chi2 = scipy_stats.chi2
    for p in UPPER:
        x = chi2.isf(p, k)
        assert _core.chi2_sf(x, k) == pytest.approx(chi2.sf(x, k), rel=SF_RTOL, abs=0), (k, p, x)
        assert _core.chi2_sf(x, k) == pytest.approx(p, rel=1e-9, abs=0), (k, p, x)  # isf round trip
        assert _core.chi2_log_sf(x, k) == pytest.approx(chi2.logsf(x, k), rel=LOG_RTOL, abs=0), (k, p, x)


@pytest.mark.parametrize("k", DOFS)
def test_survival_function_at_scipy_lower_quantiles(k):
    """Near p = 1 (x below the median, the series branch): compared with SciPy's sf there."""
    chi2 = scipy_stats.chi2
    for p in [0.5, 0.1, 1e-2, 1e-4, 1e-8, 1e-16, 1e-50, 1e-300]:
        x = chi2.ppf(p, k)
        assert _core.chi2_sf(x, k) == pytest.approx(chi2.sf(x, k), rel=SF_RTOL, abs=0), (k, p, x)
        lo = _core.chi2_log_sf(x, k)
        assert lo == pytest.approx(chi2.logsf(x, k), rel=1e-9, abs=1e-15), (k, p, x)


def test_log_survival_function_beyond_underflow_against_closed_forms():
    """Where sf underflows (p < 1e-308), ln p against k = 1: ln erfc(sqrt(x/2)) =
    ln 2 + log_ndtr(-sqrt(x)); even k = 2n: ln[e^{-x/2} sum_{j<n} (x/2)^j / j!]."""
    for x in [1500.0, 3000.0, 1e4, 1e5, 1e6]:
        ref = math.log(2.0) + log_ndtr(-math.sqrt(x))
        assert _core.chi2_log_sf(x, 1) == pytest.approx(ref, rel=LOG_RTOL), x
    for k in [2, 4, 10, 50, 100, 500, 1000]:
        for x in [4000.0, 8000.0, 3e4, 1e6]:
            y, j = x / 2, np.arange(k // 2)
            ref = -y + logsumexp(j * math.log(y) - gammaln(j + 1))
            assert _core.chi2_log_sf(x, k) == pytest.approx(ref, rel=LOG_RTOL), (k, x)
            assert _core.chi2_sf(x, k) == 0.0 or ref > -745


def test_edges():
    assert math.isnan(_core.chi2_sf(math.nan, 3)) and math.isnan(_core.chi2_log_sf(math.nan, 3))
    assert _core.chi2_sf(0.0, 5) == 1.0 and _core.chi2_sf(-1.0, 5) == 1.0 and _core.chi2_log_sf(0.0, 5) == 0.0
    assert _core.chi2_sf(math.inf, 5) == 0.0 and _core.chi2_log_sf(math.inf, 5) == -math.inf
