"""The plain NumPy/SciPy reference implementation (benches/scipy_reference.py, the other side of
the side-by-side benchmarks) agrees with flexjoint: DOF numbering, loads, full solves, the
condensed K_R / F_R, and the identification estimates on the same simulated data. The
reference is written from the model format and the paper, so this doubles as an independent
check of flexjoint's element matrices, orientation, joint DOFs, supports and condensation."""

import copy
import importlib.util
import json
from pathlib import Path

import flexjoint as fj
import numpy as np
import pytest

_PATH = Path(__file__).resolve().parents[2] / "benches" / "scipy_reference.py"
_spec = importlib.util.spec_from_file_location("scipy_reference", _PATH)
ref = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ref)

# The L-frame of docs/model-format.md ("Example"), and variants that exercise what the cube
# and the car do not: Iyz != 0 (principal axes), skewed vecxz, an element along global Z
# (default vecxz = X), ground springs (on a joint rotation: every branch), a coupled joint, a
# rigid spring (tied DOFs) and a fixed rotation at the joint node.
L_FRAME = {
    "format": "flexjoint.model/1",
    "name": "L-frame",
    "nodes": [{"id": 1, "xyz": [0.0, 0.0, 0.0]}, {"id": 2, "xyz": [1.0, 0.0, 0.0]},
              {"id": 3, "xyz": [1.0, 1.0, 0.0]}],
    "sections": [
        {"id": "box", "E": 2.1e11, "G": 8.1e10, "A": 4.0e-4, "Iy": 1.333e-8, "Iz": 1.333e-8, "J": 2.25e-8},
        {"id": "box-timoshenko", "E": 2.1e11, "G": 8.1e10, "A": 4.0e-4, "Iy": 1.333e-8, "Iz": 1.333e-8,
         "Iyz": 0.0, "J": 2.25e-8, "Asy": 2.0e-4, "Asz": 2.0e-4},
    ],
    "elements": [
        {"id": 1, "nodes": [1, 2], "section": "box"},
        {"id": 2, "nodes": [2, 3], "section": "box-timoshenko", "orientation": [0.0, 0.0, 1.0]},
    ],
    "supports": [{"node": 1, "fixed": ["ux", "uy", "uz", "rx", "ry", "rz"]}],
    "joints": [{"id": "J2", "node": 2, "branches": [1, 2], "model": "uncoupled",
                "parameters": [1.0e4, 2.0e4, 1.5e4]}],
    "load_cases": [
        {"name": "tip", "loads": [{"node": 3, "dof": "uz", "value": -100.0}]},
        {"name": "joint-moment", "loads": [{"node": 2, "branch": 2, "dof": "rx", "value": 5.0}]},
    ],
}


def _variant(kind: str) -> dict:
    d = copy.deepcopy(L_FRAME)
    if kind == "principal":
        d["sections"][0].update(Iy=2.0e-8, Iz=1.0e-8, Iyz=0.4e-8)
        d["sections"][1].update(Iyz=-0.3e-8, Asz=None)
        d["elements"][1]["orientation"] = [0.3, -0.2, 1.0]
        d["nodes"].append({"id": 4, "xyz": [1.0, 1.0, 1.5]})
        d["elements"].append({"id": 3, "nodes": [3, 4], "section": "box"})
        d["supports"].append({"node": 2, "springs": [{"dof": "ry", "k": 500.0}, {"dof": "uy", "k": 1.0e5}]})
        d["load_cases"].append({"name": "top", "loads": [{"node": 4, "dof": "ux", "value": 30.0},
                                                         {"node": 4, "dof": "rz", "value": 2.0}]})
    elif kind == "coupled":
        d["joints"][0].update(model="coupled", parameters=[1.0e4, 2.0e3, -1.0e3, 2.0e4, 5.0e2, 1.5e4])
    elif kind == "rigid":
        d["joints"][0].update(parameters=[1.0e4, 1.5e4], rigid=["ky12"])
        d["supports"].append({"node": 2, "fixed": ["rz"]})
    return d


def _model(doc: dict) -> fj.Model:
    return fj.Model.from_json(json.dumps(doc))


def _rel(a, b) -> float:
    return float(np.abs(np.asarray(a) - np.asarray(b)).max() / max(np.abs(np.asarray(b)).max(), 1e-300))


MODELS = {"cube": lambda: fj.example("cube"), "car": lambda: fj.example("car")} | {
    f"L-frame/{k}": (lambda k=k: _model(_variant(k))) for k in ("doc", "principal", "coupled", "rigid")
}


@pytest.fixture(params=sorted(MODELS), scope="module")
def pair(request):
    m = MODELS[request.param]()
    return m, ref.structure_from_model(m)


def test_numbering_supports_loads_and_joint_dofs(pair):
    m, s = pair
    assert s.n_dofs == m.n_dofs
    assert [tuple(lab) for lab in s.labels] == [tuple(lab) for lab in m.dof_labels()]
    assert list(s.fixed) == list(m.fixed)
    for j in range(len(s.joints)):
        assert list(s.joints[j]["dofs"]) == list(m.joint_dofs(j))
    np.testing.assert_array_equal(s.F, m.loads())


def test_full_solve_matches(pair):
    """K(k_J) U = F: independent sparse assembly (elements, joints, ground springs) and SciPy LU."""
    m, s = pair
    assert _rel(ref.full_solve(s), m.solve()["displacements"]) < 1e-9


def _retained_sets(m, s):
    sets = {"joints only": []}
    names = m.sensor_set_names()
    for name in names:
        sets[name] = s.sensor_dofs(name)
    if not names:   # L-frames: a free translation and rotation away from the joint
        sets["far"] = [g for g in (m.dof_index(3, "uz"), m.dof_index(3, "rx")) if not m.fixed[g]]
    return sets


def test_condensed_K_R_and_F_R_match(pair):
    m, s = pair
    for name, extra in _retained_sets(m, s).items():
        c = fj.condense(m, extra)
        # flexjoint's retained order (joint rotations, then the extra DOFs) is the reference's.
        r = ref.condense(s, extra)
        assert r.retained == list(c.retained), name
        r = ref.condense(s, c.retained)
        assert r.retained == list(c.retained), name
        assert _rel(r.K_R, c.K_R) < 1e-9, name
        assert _rel(r.F_R, c.F_R) < 1e-9, name


@pytest.mark.parametrize("name, cases", [("cube", 10), ("car", 20)])
def test_identification_matches(name, cases):
    """Same simulated data (seed 1), the paper's layout: the reference's fixed point + damped
    Gauss-Newton and flexjoint's fixed point + trust-region driver reach the same minimum: the
    estimates, their standard deviations and chi-square agree to 1e-6 relative. (The iteration
    counts differ: the driver's Levenberg-Marquardt steps are not the reference's halved
    Gauss-Newton steps, and it stops on a certificate, not on a small step.)"""
    m = fj.example(name)
    meas = fj.simulate(m, "joint", seed=1, cases=cases)
    got = fj.identify(m, meas)
    pr = ref.Problem(ref.structure_from_model(m), meas.rows, meas.V_m)
    want = ref.identify(pr)
    assert got["converged"] and want["converged"] and got["stop_reason"] == "first-order"
    np.testing.assert_allclose(want["values"], got["values"], rtol=1e-6)
    np.testing.assert_allclose(want["std"], got["std"], rtol=1e-6)
    # The two stop at points a certificate's tolerance apart: entries of Eq. 10 agree to 1e-5.
    np.testing.assert_allclose(want["covariance"], got["covariance"], rtol=1e-5,
                               atol=1e-9 * np.abs(got["covariance"]).max())
    assert want["chi2"] == pytest.approx(got["chi2"], rel=1e-6)
    assert want["dof"] == got["dof"]
    # Both start on the paper's path: 3 fixed-point steps, then the reference's Gauss-Newton and
    # flexjoint's trust-region driver.
    assert [h["method"] for h in want["history"][:4]] == ["fixed-point"] * 3 + ["newton"]
    assert [h["method"] for h in got["history"][:4]] == ["fixed-point"] * 3 + ["trust-region"]


@pytest.mark.parametrize("name, cases", [("cube", 10), ("car", 20)])
def test_one_gauss_newton_step_matches(name, cases):
    """One Gauss-Newton step of Eq. 11 from the nominal values (schedule "newton",
    max_iterations=1, damped=False: the paper's step, without the trust-region driver): the step
    the per-iteration benchmarks time."""
    m = fj.example(name)
    meas = fj.simulate(m, "joint", seed=1, cases=cases)
    got = fj.identify(m, meas, schedule="newton", max_iterations=1, damped=False)
    pr = ref.Problem(ref.structure_from_model(m), meas.rows, meas.V_m)
    k0 = pr.flatten(m.nominal_parameters())
    rec = ref.gauss_newton_step(pr, k0)
    assert rec["damping"] == 1.0 and got["history"][0]["damping"] == 1.0
    np.testing.assert_allclose(rec["values"], got["values"], rtol=1e-9)
    np.testing.assert_allclose(rec["objective"], got["history"][0]["objective"], rtol=1e-9)
