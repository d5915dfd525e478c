"""Identification from Python: an independent NumPy check of the optimum and covariance,
the CLI round trip simulate -> identify, and bad input."""

import json
import subprocess
import sys

import flexjoint as fj
import numpy as np
import pytest


def test_estimate_is_the_weighted_least_squares_optimum_numpy():
    """At the estimate, the NumPy finite-difference Jacobian J of the condensed model gives
    J^T V^-1 r = 0 (stationarity) and V_b = (J^T V^-1 J)^-1 (Eq. 10) within 1e-4."""
    m = fj.example("cube")
    meas = fj.simulate(m, "joint", seed=3, cases=8)
    res = fj.identify(m, meas)
    assert res["converged"]
    rows = meas.rows
    retained_of = {}
    c = fj.condense(m, [m.dof_index(n, d, b) for (_, n, b, d, _, _) in rows])
    cases = m.case_names

    def h(k):
        U = c.solve([np.asarray(k)])
        full = c.expand(U)
        return np.array([full[m.dof_index(n, d, b), cases.index(cs)] for (cs, n, b, d, _, _) in rows])

    k = res["values"]
    y = np.array([r[4] for r in rows])
    J = np.empty((len(y), len(k)))
    for i in range(len(k)):
        dk = np.zeros_like(k)
        dk[i] = 1e-6 * k[i]
        J[:, i] = (h(k + dk) - h(k - dk)) / (2 * dk[i])
    W = np.linalg.inv(meas.V_m)
    r = y - h(k)
    grad = J.T @ W @ r
    scale = np.abs(J.T @ W @ J).max() * np.abs(k).max() * 1e-7
    assert np.abs(grad).max() < scale
    Vb = np.linalg.inv(J.T @ W @ J)
    assert np.allclose(res["covariance"], Vb, rtol=1e-4, atol=1e-6 * np.abs(Vb).max())
    assert res["chi2"] == pytest.approx(r @ W @ r, rel=1e-8)
    assert res["dof"] == len(y) - 9
    del retained_of


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "flexjoint.cli", *args], check=False, capture_output=True, text=True)


def test_cli_simulate_identify_roundtrip(tmp_path):
    meas = tmp_path / "meas.csv"
    r = _cli("simulate", "cube", "--noise", "0.05", "--seed", "4", "--cases", "10", "--out", str(meas))
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "meas.cov.csv").exists()
    out = tmp_path / "result.json"
    r = _cli("identify", "cube", str(meas), "--initial", "1.5", "--out", str(out))
    assert r.returncode == 0, r.stderr
    doc = json.loads(out.read_text())
    assert doc["names"][0] == "J7.kx12" and len(doc["covariance"]) == 9
    p = doc["joints"]["J7"]["parameters"]
    assert doc["joints"]["J7"]["model"] == "uncoupled" and set(p) >= {"kx12", "kz31"}
    # estimates within 4 reported sigma of the truth, sigmas of a few percent
    for v in p.values():
        assert abs(v["value"] - 1e4) < 4 * v["std"] and 0.005 < v["std"] / 1e4 < 0.2
    assert doc["converged"] and doc["dof"] == 120 - 9
    # the same data with the coupled model (21 parameters), then the MDSE comparison of the two
    out_c = tmp_path / "coupled.json"
    r = _cli("identify", "cube", str(meas), "--joint-model", "coupled", "--out", str(out_c))
    assert r.returncode == 0, r.stderr
    assert "coupled model" in r.stderr and r.stdout == ""
    doc_c = json.loads(out_c.read_text())
    assert doc_c["joints"]["J7"]["model"] == "coupled" and len(doc_c["names"]) == 21
    cmp_out = tmp_path / "cmp.json"
    r = _cli("compare", "cube", str(out_c), str(out), "--level", "joint", "--out", str(cmp_out))
    assert r.returncode == 0, r.stderr
    c = json.loads(cmp_out.read_text())
    assert abs(np.linalg.norm(c["load"]) - 1) < 1e-12 and c["energy_complex"] > 0
    # a result whose joint does not match the model file
    bad = json.loads(out.read_text())
    bad["joints"]["J7"]["parameters"].pop("kz31")
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    r = _cli("compare", "cube", str(out_c), str(tmp_path / "bad.json"))
    assert r.returncode == 2 and "FileFormatError" in r.stderr and "missing kz31" in r.stderr
    assert "bad.json" in r.stderr and "Traceback" not in r.stderr


def test_bad_measurements():
    m = fj.example("cube")
    meas = fj.simulate(m, "joint", cases=2)
    bad = fj.Measurements([("case01", 99, None, "ux", 1.0, 1.0)] + meas.rows[1:])
    with pytest.raises(fj.ModelError, match="99"):
        fj.identify(m, bad)
    bad = fj.Measurements([(r[0], r[1], r[2], r[3], r[4], -1.0) for r in meas.rows])
    with pytest.raises(fj.InputError, match="sigma"):
        fj.identify(m, bad)
    bad = fj.Measurements([(r[0], r[1], r[2], r[3], float("nan"), r[5]) for r in meas.rows])
    with pytest.raises(fj.InputError, match="not finite"):
        fj.identify(m, bad)
    V = meas.V_m.copy()
    V[0, 0] = -1.0
    with pytest.raises(fj.MeasurementError, match="positive definite"):
        fj.identify(m, fj.Measurements(meas.rows, V))
    one = fj.simulate(m, "joint", cases=1)
    with pytest.raises(fj.IdentifiabilityError, match="J7"):
        fj.identify(m, one)


def test_cli_reports_file_problems_with_file_and_line(tmp_path):
    meas = tmp_path / "m.csv"
    assert _cli("simulate", "cube", "--cases", "3", "--out", str(meas)).returncode == 0
    lines = meas.read_text().splitlines()
    bad = tmp_path / "bad.csv"
    # two comment/blank lines on top: the bad value is on file line 6
    body = ["# measured 2026-12-13", ""] + lines
    f = body[5].split(",")
    f[4] = "abc"
    body[5] = ",".join(f)
    bad.write_text("\n".join(body) + "\n")
    r = _cli("identify", "cube", str(bad), "--out", str(tmp_path / "r.json"))
    assert r.returncode == 2 and "bad.csv, line 6" in r.stderr and "abc" in r.stderr
    r = _cli("simulate", "cube", "--sensors", "jiont", "--out", str(tmp_path / "x.csv"))
    assert r.returncode == 2 and "neither a sensor set" in r.stderr
    r = _cli("export", "cube", "--out", str(tmp_path / "no" / "dir.json"))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    # a covariance that belongs to other readings is refused, not used silently
    cov = tmp_path / "m.cov.csv"
    V = np.loadtxt(cov, delimiter=",")
    np.savetxt(cov, 4 * V, delimiter=",")
    r = _cli("identify", "cube", str(meas), "--out", str(tmp_path / "r.json"))
    assert r.returncode == 2 and "disagrees with the sigma" in r.stderr
    m = fj.read_csv(str(meas), covariance=None)
    assert m.V_m is None and len(m.rows) == 36


def test_result_withholds_the_std_of_a_parameter_at_its_bound():
    """RESULT.json: a parameter flagged at its bound has std null and at_bound true; the others keep
    their std (the flag itself is computed in Rust, tests/identification.rs)."""
    from flexjoint.identify import result_json

    cube = fj.example("cube")
    res = fj.identify(cube, fj.simulate(cube, "joint", cases=10, seed=3))
    assert res["at_bound"] == []
    res["at_bound"] = [res["names"][1]]
    doc = result_json(cube, res)
    p = doc["joints"]["J7"]["parameters"]
    assert p["ky12"] == {"value": pytest.approx(res["values"][1]), "std": None, "at_bound": True}
    assert p["kx12"]["std"] == pytest.approx(res["std"][0]) and "at_bound" not in p["kx12"]
    assert doc["at_bound"] == ["J7.ky12"]
