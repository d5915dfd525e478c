"""Identification, flexjoint against the SciPy reference on the same simulated data
(``fj.simulate(model, "joint", seed=1, cases=N)``: 3 joint translations + 9 branch rotations per
case, reference-point covariance V_m), same default schedule (3 fixed-point steps, then
Gauss-Newton, relative step tolerance 1e-9).

* end to end: from the built model and the readings to the estimate with its covariance
  (mapping the readings, static condensation, iterations, covariance), cube 10 cases and car
  20 cases;
* one Gauss-Newton step (Eq. 11) on the condensed system, from the nominal parameters. The
  reference times ``gauss_newton_step`` directly. flexjoint does not expose one step to Python,
  so its step is estimated as the difference of ``identify(schedule="newton",
  max_iterations=2, damped=False)`` and ``max_iterations=1`` (the paper's undamped Eq. 11, not the
  trust-region driver); the same difference is
  timed for the reference, to show it estimates its direct step. The car with 10 cases has the
  cube's condensed size (12 retained DOFs, 120 readings, 9 parameters) on a 7x larger model.
"""

import flexjoint as fj
import numpy as np
import pytest
from conftest import data, ref

END_TO_END = [("cube", 10), ("car", 20)]
STEP = [("cube", 10), ("car", 10), ("car", 20)]


def _ids(cases):
    return [f"{n}-{c}" for n, c in cases]


@pytest.mark.parametrize("name, cases", END_TO_END, ids=_ids(END_TO_END))
def test_flexjoint_identify(benchmark, name, cases):
    d = data(name, cases)
    benchmark.group = f"identify end to end: {name}, {cases} cases"
    res = benchmark(fj.identify, d.model, d.meas)
    assert res["converged"]
    benchmark.extra_info["iterations"] = res["iterations"]


@pytest.mark.parametrize("name, cases", END_TO_END, ids=_ids(END_TO_END))
def test_scipy_identify(benchmark, name, cases):
    d = data(name, cases)
    benchmark.group = f"identify end to end: {name}, {cases} cases"

    def run():
        return ref.identify(ref.Problem(d.structure, d.meas.rows, d.meas.V_m))

    res = benchmark(run)
    assert res["converged"]
    np.testing.assert_allclose(res["values"], fj.identify(d.model, d.meas)["values"], rtol=1e-6)
    benchmark.extra_info["iterations"] = res["iterations"]


@pytest.mark.parametrize("iterations", [1, 2])
@pytest.mark.parametrize("name, cases", STEP, ids=_ids(STEP))
def test_flexjoint_newton_iterations(benchmark, name, cases, iterations):
    d = data(name, cases)
    benchmark.group = f"Gauss-Newton step: {name}, {cases} cases"
    res = benchmark(fj.identify, d.model, d.meas, schedule="newton", max_iterations=iterations, damped=False)
    assert [h["damping"] for h in res["history"]] == [1.0] * iterations


@pytest.mark.parametrize("iterations", [1, 2])
@pytest.mark.parametrize("name, cases", STEP, ids=_ids(STEP))
def test_scipy_newton_iterations(benchmark, name, cases, iterations):
    d = data(name, cases)
    benchmark.group = f"Gauss-Newton step: {name}, {cases} cases"

    def run():
        pr = ref.Problem(d.structure, d.meas.rows, d.meas.V_m)
        return ref.identify(pr, schedule="newton", max_iterations=iterations)

    res = benchmark(run)
    assert [h["damping"] for h in res["history"]] == [1.0] * iterations


@pytest.mark.parametrize("name, cases", STEP, ids=_ids(STEP))
def test_scipy_one_newton_step(benchmark, name, cases):
    d = data(name, cases)
    benchmark.group = f"Gauss-Newton step: {name}, {cases} cases"
    rec = benchmark(ref.gauss_newton_step, d.problem, d.k0)
    assert rec["damping"] == 1.0
    benchmark.extra_info.update(retained=len(d.problem.c.retained), readings=len(d.problem.y),
                                parameters=d.problem.n_params, model_dofs=d.model.n_dofs)
