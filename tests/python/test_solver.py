"""Sparse-solver settings from Python (issue 12): every ordering and thread count gives the same
solution, condensation and estimates; bad settings are named errors (flexjoint.SolverError)."""

from concurrent.futures import ThreadPoolExecutor

import flexjoint as fj
import numpy as np
import pytest


def _rel(a, b):
    return np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(np.asarray(b)))


@pytest.mark.parametrize("name", ["cube", "car"])
def test_every_ordering_gives_the_same_solution(name):
    m = fj.example(name)
    ref = fj.solve(m, ordering="amd", threads=1)
    c_ref = fj.condense(m, "away" if name == "car" else (), ordering="amd")
    tol = 1e-12
    for o in fj.ORDERINGS:
        for t in (1, 2):
            sol = fj.solve(m, ordering=o, threads=t)
            assert _rel(sol["displacements"], ref["displacements"]) < tol, (o, t)
            assert _rel(sol["reactions"], ref["reactions"]) < tol, (o, t)
            c = fj.condense(m, "away" if name == "car" else (), ordering=o, threads=t)
            assert c.retained == c_ref.retained
            assert _rel(c.K_R, c_ref.K_R) < tol and _rel(c.F_R, c_ref.F_R) < tol, (o, t)
            f = c.factor
            assert f["ordering"] in ("metis", "amd", "node-amd")
            assert f["ordering"] == o or o == "auto"
            assert f["nnz_l"] >= f["nnz_lower"] > 0 and f["zeros_dropped"] >= 0
            assert f["threads"] == 1  # below the size where threads run


def test_identify_with_each_ordering_gives_the_same_estimates():
    cube = fj.example("cube")
    meas = fj.simulate(cube, "joint", noise=0.05, seed=3, cases=10)
    ref = fj.identify(cube, meas, ordering="amd")
    for o in ("metis", "node-amd", "auto"):
        r = fj.identify(cube, meas, ordering=o, threads=2)
        assert _rel(r["values"], ref["values"]) < 1e-9, o
        assert _rel(r["std"], ref["std"]) < 1e-9, o
        assert abs(r["chi2"] - ref["chi2"]) <= 1e-9 * ref["chi2"]
    d = fj.deterministic(cube, meas, ordering="metis")
    assert _rel(d["values"], fj.deterministic(cube, meas)["values"]) < 1e-9
    sim = fj.simulate(cube, "joint", noise=0.05, seed=3, cases=10, ordering="node-amd")
    assert sim.rows == meas.rows


def test_with_solver_keeps_settings_and_the_model():
    m = fj.example("cube")
    assert m.solver == ("auto", None)
    assert fj.with_solver(m) is m
    m2 = m.with_solver("metis", 2)
    assert m2.solver == ("metis", 2) and m.solver == ("auto", None)
    assert m2.with_solver(threads=1).solver == ("metis", 1)
    assert m2.to_json() == m.to_json()
    # a new load layout keeps the settings
    assert m2.with_load_layout("away", cases=3).solver == ("metis", 2)


def test_unknown_ordering_and_bad_threads_are_named_errors():
    m = fj.example("cube")
    with pytest.raises(fj.SolverError, match="unknown ordering 'nested'") as e:
        fj.solve(m, ordering="nested")
    assert e.value.ordering == "nested"
    assert isinstance(e.value, ValueError) and isinstance(e.value, fj.InputError)
    meas = fj.simulate(m, "joint", seed=1, cases=4)
    with pytest.raises(fj.SolverError, match="unknown ordering"):
        fj.identify(m, meas, ordering="METIS")
    with pytest.raises(fj.SolverError, match="unknown ordering"):
        fj.condense(m, ordering="")
    with pytest.raises(fj.SolverError, match="threads = 0"):
        fj.solve(m, threads=0)
    with pytest.raises(fj.InputError):
        fj.solve(m, threads=-1)


def test_flexjoint_threads_environment(monkeypatch):
    m = fj.example("car")
    ref = fj.solve(m)["displacements"]
    monkeypatch.setenv("FLEXJOINT_THREADS", "2")
    assert _rel(fj.solve(m)["displacements"], ref) < 1e-12
    monkeypatch.setenv("FLEXJOINT_THREADS", "many")
    with pytest.raises(fj.SolverError, match="FLEXJOINT_THREADS"):
        fj.solve(m)
    # an explicit count does not read the variable
    assert _rel(fj.solve(m, threads=1)["displacements"], ref) < 1e-12


def test_calls_from_threads_agree():
    # the GIL is released around the core calls: concurrent calls must not interfere
    m = fj.example("car")
    ref = fj.condense(m, "away").K_R
    with ThreadPoolExecutor(2) as ex:
        out = list(ex.map(lambda o: fj.condense(m, "away", ordering=o).K_R, ["metis", "amd", "node-amd", "auto"]))
    for k in out:
        assert _rel(k, ref) < 1e-12
