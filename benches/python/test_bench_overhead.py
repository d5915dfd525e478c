"""Python call overhead on the car: ``Model.solve()`` (full sparse solve, 20 load cases, with
reactions and energies, returned as NumPy arrays) and ``Condensed.solve()`` (the 30x30 condensed
system, ``away`` set) timed from Python, to compare with the criterion figures of the same Rust calls
(``cargo bench --bench identify``: ``car/full solve``, ``car/condensed solve``). The SciPy
reference's full solve (assembly with the joint + splu) is shown alongside."""

import flexjoint as fj
import pytest
from conftest import ref


@pytest.fixture(scope="module")
def car():
    m = fj.example("car")
    return m, ref.structure_from_model(m)


@pytest.mark.benchmark(group="car: full solve, 20 cases")
def test_flexjoint_model_solve(benchmark, car):
    m, _ = car
    benchmark(m.solve)


@pytest.mark.benchmark(group="car: full solve, 20 cases")
def test_scipy_full_solve(benchmark, car):
    _, s = car
    benchmark(ref.full_solve, s)


@pytest.mark.benchmark(group="car: condensed solve (away set), 20 cases")
def test_flexjoint_condensed_solve(benchmark, car):
    m, s = car
    c = m.condense(s.sensor_dofs("away"))
    benchmark(c.solve)
