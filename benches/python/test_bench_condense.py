"""Car: build + static condensation onto the ``away`` sensor set (30 sensor DOFs, the joint's
9 branch rotations among them: 30 retained DOFs, 20 load cases), flexjoint against the SciPy reference, both from the same JSON text.

flexjoint: ``Model.from_json`` (parse, validate, number, element matrices) + ``Model.condense``.
SciPy: ``json.loads`` + numbering and element matrices + ``scipy.sparse`` assembly + one
``splu`` of K_CC solving every retained column and load case. The reference takes the joints'
G_i as input (``model.joint_G``), precomputed outside the timing."""

import json

import flexjoint as fj
import numpy as np
import pytest
from conftest import ref


@pytest.fixture(scope="module")
def car():
    m = fj.example("car")
    text = m.to_json()
    G = [m.joint_G(j) for j in range(len(m.joint_ids))]
    s = ref.Structure(json.loads(text), G)
    away = s.sensor_dofs("away")
    # Same retained set and result on both sides.
    c, r = m.condense(away), ref.condense(s, away)
    assert r.retained == list(c.retained) and len(r.retained) == 30
    assert np.abs(r.K_R - c.K_R).max() <= 1e-9 * np.abs(c.K_R).max()
    return m, text, G, s, away


@pytest.mark.benchmark(group="car: build + condense (away set, 30 retained, 20 cases)")
def test_flexjoint_build_condense(benchmark, car):
    _, text, _, _, away = car

    def run():
        m = fj.Model.from_json(text)
        return m.condense(away)

    benchmark(run)


@pytest.mark.benchmark(group="car: build + condense (away set, 30 retained, 20 cases)")
def test_scipy_assemble_condense(benchmark, car):
    _, text, G, _, away = car

    def run():
        s = ref.Structure(json.loads(text), G)
        return ref.condense(s, away)

    benchmark(run)


@pytest.mark.benchmark(group="car: condense only (structure built)")
def test_flexjoint_condense(benchmark, car):
    m, _, _, _, away = car
    benchmark(m.condense, away)


@pytest.mark.benchmark(group="car: condense only (structure built)")
def test_scipy_condense(benchmark, car):
    _, _, _, s, away = car
    benchmark(ref.condense, s, away)
