"""Checks of the realistic rig generator and its SciPy reference fit (generate.py), not of
flexjoint's estimator or diagnosis. Fast (well under 60 s on one core).

(i)   the rigs remove all six rigid-body modes (geometric rank check, an independent numpy stiffness
      that is positive definite on the free DOFs, and fj.solve raising nothing);
(ii)  fj.solve's reactions balance the applied loads (forces and moments) in every rig variant;
(iii) an independent numpy frame solver (written here from docs/model-format.md) reproduces
      fj.solve of truth models, clean and with the modulus and support effects;
(iv)  layout rules (counts, nothing at the joint, nothing on supported DOFs, every gauge in every
      case), reproducibility by seed, the noise model (sigma formula and standardized residuals),
      the effects as labelled, the CSV round trip and the command line;
(v)   the reference fit is at least as good as the truth and consistent with the noise.
"""

import importlib.util
import itertools
import json
import os
import sys

import flexjoint as fj
import numpy as np
import pytest
from scipy import stats

HERE = os.path.dirname(os.path.abspath(__file__))


def _load_generator():
    """This folder's generate.py under its own module name (other test folders have a generate.py)."""
    spec = importlib.util.spec_from_file_location("realistic_generate", os.path.join(HERE, "generate.py"))
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


g = _load_generator()
RIGS = tuple(g.RIGS)
DOFS = ("ux", "uy", "uz", "rx", "ry", "rz")


# --- an independent dense frame solver (docs/model-format.md), for the cross-check ---------------


def _local_stiffness(E, G, A, Iy, Iz, J, L):
    k = np.zeros((12, 12))
    k[0, 0] = k[6, 6] = E * A / L
    k[0, 6] = -E * A / L
    k[3, 3] = k[9, 9] = G * J / L
    k[3, 9] = -G * J / L
    # bending in the local x-y plane (v, theta_z), about z: Iz
    a, b, c, d = 12 * E * Iz / L**3, 6 * E * Iz / L**2, 4 * E * Iz / L, 2 * E * Iz / L
    k[1, 1] = k[7, 7] = a
    k[1, 7] = -a
    k[1, 5] = k[1, 11] = b
    k[5, 7] = k[7, 11] = -b
    k[5, 5] = k[11, 11] = c
    k[5, 11] = d
    # bending in the local x-z plane (w, theta_y), about y: Iy
    a, b, c, d = 12 * E * Iy / L**3, 6 * E * Iy / L**2, 4 * E * Iy / L, 2 * E * Iy / L
    k[2, 2] = k[8, 8] = a
    k[2, 8] = -a
    k[2, 4] = k[2, 10] = -b
    k[4, 8] = k[8, 10] = b
    k[4, 4] = k[10, 10] = c
    k[4, 10] = d
    return np.triu(k) + np.triu(k, 1).T


def numpy_solve(d: dict) -> tuple[dict, np.ndarray, np.ndarray]:
    """Displacements of the model JSON ``d`` (Euler-Bernoulli elements, Iyz = 0, uncoupled joints
    without rigid springs, offsets or kt): {(node, branch, dof): row}, U (n, cases) and K_ff."""
    xyz = {n["id"]: np.array(n["xyz"], float) for n in d["nodes"]}
    joints = {j["node"]: j for j in d["joints"]}
    index = {}
    for n in d["nodes"]:
        nid = n["id"]
        for dof in DOFS[:3]:
            index[(nid, None, dof)] = len(index)
        for br in joints[nid]["branches"] if nid in joints else [None]:
            for dof in DOFS[3:]:
                index[(nid, br, dof)] = len(index)
    n = len(index)
    K = np.zeros((n, n))
    sec = {s["id"]: s for s in d["sections"]}
    for el in d["elements"]:
        s = sec[el["section"]]
        assert s.get("Iyz", 0.0) == 0.0 and "Asy" not in s and "Asz" not in s
        n1, n2 = el["nodes"]
        dx = xyz[n2] - xyz[n1]
        L = np.linalg.norm(dx)
        x = dx / L
        v = el.get("orientation") or ([1.0, 0.0, 0.0] if abs(x[2]) > 1 - 1e-9 else [0.0, 0.0, 1.0])
        y = np.cross(v, x)
        y /= np.linalg.norm(y)
        lam = np.array([x, y, np.cross(x, y)])
        T = np.kron(np.eye(4), lam)
        kg = T.T @ _local_stiffness(s["E"], s["G"], s["A"], s["Iy"], s["Iz"], s["J"], L) @ T
        dofs = []
        for nid in (n1, n2):
            br = el["id"] if nid in joints else None
            dofs += [index[(nid, None, c)] for c in DOFS[:3]] + [index[(nid, br, c)] for c in DOFS[3:]]
        K[np.ix_(dofs, dofs)] += kg
    for nid, j in joints.items():
        assert j["model"] == "uncoupled" and not j.get("rigid") and not j.get("offsets") and not j.get("kt")
        nb = len(j["branches"])
        pairs = [(a, (a + 1) % nb) for a in range(nb)] if nb > 2 else [(0, 1)]
        pairs += [p for p in itertools.combinations(range(nb), 2) if p not in pairs and p[::-1] not in pairs]
        springs = iter(j["parameters"])
        for a, b in pairs:
            for c in DOFS[3:]:
                kk = next(springs)
                ia, ib = index[(nid, j["branches"][a], c)], index[(nid, j["branches"][b], c)]
                K[np.ix_([ia, ib], [ia, ib])] += kk * np.array([[1.0, -1.0], [-1.0, 1.0]])
    fixed = np.zeros(n, bool)
    for s in d["supports"]:
        for c in s["fixed"]:
            fixed[[i for (nid, _, dof), i in index.items() if nid == s["node"] and dof == c]] = True
        for sp in s["springs"]:
            for (nid, _, dof), i in index.items():
                if nid == s["node"] and dof == sp["dof"]:
                    K[i, i] += sp["k"]
    F = np.zeros((n, len(d["load_cases"])))
    for c, lc in enumerate(d["load_cases"]):
        for ld in lc["loads"]:
            F[index[(ld["node"], ld.get("branch"), ld["dof"])], c] += ld["value"]
    free = ~fixed
    U = np.zeros_like(F)
    U[free] = np.linalg.solve(K[np.ix_(free, free)], F[free])
    return index, U, K[np.ix_(free, free)]


def _fj_on_numpy_labels(model, index, U_fj):
    out = np.zeros((len(index), U_fj.shape[1]))
    for (nid, br, dof), i in index.items():
        out[i] = U_fj[model.dof_index(nid, dof, br)]
    return out


# --- (i), (ii): the rigs ----------------------------------------------------------------------------


def _rig_model(rig):
    d = g.rig_model_json(rig, list(g.RIGS[rig]["variants"]))
    return d, fj.Model.from_json(json.dumps(d))


@pytest.mark.parametrize("rig", RIGS)
def test_rig_removes_rigid_body_modes(rig):
    d, model = _rig_model(rig)
    xyz = {n["id"]: np.array(n["xyz"], float) for n in d["nodes"]}
    rows = []
    for s in d["supports"]:
        r = xyz[s["node"]]
        for c in s["fixed"]:
            axis = "xyz".index(c[1])
            # the six rigid-body motions (translations, rotations about the origin) at this DOF
            rows.append([float(i == axis) for i in range(3)] + list(np.cross(np.eye(3), r)[:, axis]))
    assert np.linalg.matrix_rank(np.array(rows), tol=1e-9) == 6
    _, _, K_ff = numpy_solve(d)
    ev = np.linalg.eigvalsh(K_ff)
    assert ev[0] > 1e-12 * ev[-1] > 0  # positive definite: no mechanism
    fj.solve(model)  # raises MechanismError on a singular stiffness


@pytest.mark.parametrize("rig", RIGS)
def test_reactions_balance_loads(rig):
    d, model = _rig_model(rig)
    sol = fj.solve(model)
    R, F = sol["reactions"], model.loads()
    labels = model.dof_labels()
    xyz = {n["id"]: np.array(n["xyz"], float) for n in d["nodes"]}
    for c in range(F.shape[1]):
        force, moment, scale = np.zeros(3), np.zeros(3), 0.0
        for i, (nid, _, dof) in enumerate(labels):
            for vec in (F[i, c], R[i, c]):
                if vec == 0.0:
                    continue
                scale = max(scale, abs(vec))
                e = np.zeros(3)
                e["xyz".index(dof[1])] = vec
                if dof.startswith("u"):
                    force += e
                    moment += np.cross(xyz[nid], e)
                else:
                    moment += e
        assert scale > 0
        assert np.abs(force).max() < 1e-9 * scale, (rig, c, force)
        assert np.abs(moment).max() < 1e-9 * scale * 5.0, (rig, c, moment)  # lever arms below 5 m
    # reactions only where the rig holds the body
    assert np.all(R[~np.array(model.fixed)] == 0.0)


# --- (iii): independent solver ------------------------------------------------------------------------


@pytest.mark.parametrize("rig,effect", [("torsion", None), ("bending", None), ("torsion", "support"),
                                        ("bending", "modulus"), ("bending", "load_scale")])
def test_truth_solve_matches_independent_solver(rig, effect):
    case = g.draw(3, rig, effect)
    d = json.loads(case.truth_model.to_json())
    index, U_np, _ = numpy_solve(d)
    U_fj = _fj_on_numpy_labels(case.truth_model, index, fj.solve(case.truth_model)["displacements"])
    assert np.abs(U_fj - U_np).max() < 1e-8 * np.abs(U_np).max()


# --- (iv): layout, noise, effects, files ----------------------------------------------------------------

SEEDS = range(12)


@pytest.fixture(scope="module")
def clean_cases():
    return [g.draw(s, rig) for s in SEEDS for rig in (*RIGS, "any")]


def test_layout_rules(clean_cases):
    seen_rigs = set()
    for case in clean_cases:
        lay = case.layout
        seen_rigs.add(case.rig)
        supports = {int(n): set(f) for n, f in lay["supports"].items()}
        assert 20 <= len(lay["gauges"]) <= 40 and 1 <= len(lay["inclinometers"]) <= 3
        assert all(dof in g.TRANSLATIONS for _, dof in lay["gauges"])
        assert all(dof in g.ROTATIONS for _, dof in lay["inclinometers"])
        sensors = [tuple(s) for s in lay["gauges"] + lay["inclinometers"]]
        assert len(set(sensors)) == len(sensors)
        assert all(n != g.JOINT_NODE for n, _ in sensors)
        assert all(n not in g.INCLINOMETER_EXCLUDED for n, _ in lay["inclinometers"])
        assert all(dof not in supports.get(n, ()) for n, dof in sensors)
        cases = list(lay["cases"])
        assert 2 <= len(cases) <= 6 and len(set(cases)) == len(cases)
        assert set(cases) <= set(g.RIGS[case.rig]["variants"])
        assert case.nominal.case_names == cases
        rows = case.readings.rows
        assert len(rows) == len(cases) * len(sensors) == case.dof + 9
        for c in cases:  # every gauge read in every load case, joint branch never named
            assert sorted((r[1], r[3]) for r in rows if r[0] == c) == sorted(sensors)
        assert all(r[2] is None for r in rows)
        # the nominal model: rig supports and loads, springs nominal
        assert np.all(case.nominal_parameters == 1.15e5)
        assert np.allclose(case.nominal.nominal_parameters()[0], 1.15e5)
        assert case.parameter_names == ["kx12", "ky12", "kz12", "kx23", "ky23", "kz23", "kx31", "ky31", "kz31"]
        assert np.all(np.abs(np.log2(case.truth_parameters / 1.15e5)) <= 1.0)
        assert np.allclose(case.truth_model.nominal_parameters()[0], case.truth_parameters, rtol=1e-15)
    assert seen_rigs == set(RIGS)


def test_reproducible_by_seed():
    a, b, c = g.draw(5, "any", "gauge_bias"), g.draw(5, "any", "gauge_bias"), g.draw(6, "any", "gauge_bias")
    assert a.readings.rows == b.readings.rows and a.layout == b.layout and a.effect_detail == b.effect_detail
    assert a.nominal.to_json() == b.nominal.to_json() and a.truth_model.to_json() == b.truth_model.to_json()
    assert a.readings.rows != c.readings.rows
    # "any" draws one of the rigs and then is exactly that rig's draw
    same = g.draw(5, a.rig, "gauge_bias")
    assert same.readings.rows == a.readings.rows


def test_truth_responses_come_from_truth_model(clean_cases):
    for case in clean_cases[:6]:
        U = fj.solve(case.truth_model)["displacements"]
        assert np.array_equal(case.y_true, U[case.dof_index, case.case_index])
        assert np.allclose(g.responses(case, case.truth_parameters), case.y_true, rtol=1e-10, atol=1e-18)


def test_noise_model(clean_cases):
    z = []
    for case in clean_cases:
        y, s = g.readings_vector(case)
        rot = np.array([r[3] in g.ROTATIONS for r in case.readings.rows])
        floor = np.where(rot, g.FLOOR["rotation"], g.FLOOR["translation"])
        assert np.allclose(s, 0.01 * np.abs(case.y_true) + floor, rtol=1e-14, atol=0)
        assert np.array_equal(case.readings.exact, case.y_true)
        z.append((y - case.y_true) / s)
    z = np.concatenate(z)
    n = z.size
    assert n > 3000
    assert abs(np.mean(z**2) - 1.0) < 4.0 * np.sqrt(2.0 / n)  # 4 sigma of the sample mean of chi2_1
    assert abs(np.mean(z)) < 4.0 / np.sqrt(n)
    assert stats.kstest(z, "norm").pvalue > 1e-4


def test_effects_as_labelled():
    for rig in RIGS:
        clean = g.draw(7, rig)
        dc = json.loads(clean.truth_model.to_json())
        for effect in g.EFFECTS:
            case = g.draw(7, rig, effect)
            det = case.effect_detail
            assert case.effect == effect == det["effect"] == case.layout["effect"]
            # the same layout, truth springs and nominal model as the clean draw
            assert case.layout["gauges"] == clean.layout["gauges"]
            assert np.array_equal(case.truth_parameters, clean.truth_parameters)
            assert case.nominal.to_json() == clean.nominal.to_json()
            d = json.loads(case.truth_model.to_json())
            if effect == "modulus":
                changed = [e for e, e0 in zip(d["elements"], dc["elements"], strict=True) if e != e0]
                assert len(changed) == 1 and changed[0]["id"] == det["element"]
                assert det["element"] not in g.JOINT_BRANCHES
                sec = next(s for s in d["sections"] if s["id"] == changed[0]["section"])
                assert np.isclose(sec["E"] / dc["sections"][0]["E"], det["E_factor"])
                assert 0.7 <= det["E_factor"] <= 0.85
            elif effect == "support":
                sp = [s for s in d["supports"] if s["springs"]]
                assert len(sp) == 1 and sp[0]["node"] == det["node"] and "uz" not in sp[0]["fixed"]
                assert sum(len(s["fixed"]) for s in d["supports"]) == sum(len(s["fixed"]) for s in dc["supports"]) - 1
                assert 10**7.5 <= sp[0]["springs"][0]["k"] <= 10**8.5
            elif effect == "load_scale":
                assert 1.03 <= det["factor"] <= 1.06
                assert np.allclose(case.truth_model.loads(), det["factor"] * clean.truth_model.loads(), rtol=1e-15)
                assert np.allclose(case.y_true, det["factor"] * clean.y_true, rtol=1e-12, atol=1e-20)
            else:  # gauge_bias: one translational gauge offset by b in every case, noise unchanged
                diff = case.y_true - clean.y_true
                sel = np.array([(r[1], r[3]) == (det["node"], det["dof"]) for r in case.readings.rows])
                assert det["dof"] in g.TRANSLATIONS and sel.sum() == len(case.layout["cases"])
                assert np.allclose(diff[sel], det["bias"]) and np.all(diff[~sel] == 0)
                assert 5.0 <= det["bias"] / np.median(case.sigma[sel]) <= 10.0
                y, _ = g.readings_vector(case)
                y0, _ = g.readings_vector(clean)
                assert np.allclose(y - y0, diff, rtol=0, atol=1e-15)


def test_csv_and_cli_round_trip(tmp_path):
    assert g.main(["--seed", "2", "--rig", "bending", "--effect", "support", "--starts", "0",
                   "--out", str(tmp_path)]) == 0
    case = g.draw(2, "bending", "support")
    meas = fj.read_csv(str(tmp_path / "readings.csv"))
    assert meas.rows == case.readings.rows  # written with 17 digits: exact
    model = fj.load(str(tmp_path / "model.json"))
    assert model.to_json() == case.nominal.to_json()
    truth = json.loads((tmp_path / "truth.json").read_text())
    assert truth["effect"] == "support" and truth["names"] == case.parameter_names
    assert np.allclose(truth["truth_parameters"], case.truth_parameters, rtol=1e-15)
    assert fj.load(str(tmp_path / "truth_model.json")).to_json() == case.truth_model.to_json()
    fit = json.loads((tmp_path / "reference_fit.json").read_text())
    assert fit["dof"] == case.dof and len(fit["start_chi2"]) == 1
    assert np.isclose(fit["chi2"], g.chi2(case, np.array(fit["k"])), rtol=1e-9)


# --- (v): the reference fit ---------------------------------------------------------------------------


@pytest.mark.parametrize("seed,rig", [(0, "torsion"), (1, "bending")])
def test_reference_fit(seed, rig):
    case = g.draw(seed, rig)
    chi2_truth = g.chi2(case, case.truth_parameters)
    fit = g.ml_fit(case, starts=1, extra_starts=[case.truth_parameters])
    nominal_start, truth_start = fit["start_chi2"][0], fit["start_chi2"][-1]
    assert fit["status"] > 0
    assert fit["chi2"] == min(fit["start_chi2"])
    assert fit["chi2"] <= chi2_truth * (1 + 1e-9)
    assert truth_start <= chi2_truth * (1 + 1e-9)
    # the likelihood is flat and multimodal in the poorly determined directions (springs running to
    # 0 or infinity in different corners): the starts may end in different minima, but only
    # statistically negligible chi2 apart
    assert abs(truth_start - nominal_start) < 0.1
    assert np.isclose(fit["chi2"], g.chi2(case, fit["k"]), rtol=1e-9)
    # consistent with the noise: chi2 of dof degrees of freedom (clean truth)
    assert stats.chi2.sf(fit["chi2"], fit["dof"]) > 1e-4 and stats.chi2.cdf(fit["chi2"], fit["dof"]) > 1e-4
    # well-determined springs near the truth
    ok = fit["std_lnk"] < g.WELL_DETERMINED
    assert ok.sum() >= 1
    zk = (fit["x"] - np.log(case.truth_parameters))[ok] / fit["std_lnk"][ok]
    assert np.all(np.abs(zk) < 5.0), zk
