"""`flexjoint reproduce` (python/flexjoint/reproduce.py): every study in its fast mode, the files it
writes and the paper's claims it checks (MDSE energies, bias, deterministic vs probabilistic)."""

import csv
import json

import flexjoint as fj
import numpy as np
import pytest
from flexjoint import cli, reproduce


def _csv(path):
    with open(path, encoding="utf-8") as f:
        lines = [ln for ln in f if not ln.startswith("#")]
    rows = list(csv.reader(lines))
    return rows[0], rows[1:]


def _check_files(out, study, tables, figures):
    for t in tables:
        md = (out / f"{t}.md").read_text()
        assert "Seed 1" in md and f"flexjoint reproduce {study} --out" in md, t
        assert md.count("\n|---") == 1, t
        header, rows = _csv(out / f"{t}.csv")
        assert rows and all(len(r) == len(header) for r in rows), t
        assert (out / f"{t}.csv").read_text().startswith("# "), t
    for f in figures:
        data = (out / f"{f}.png").read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000, f
    assert (out / f"{study}.md").exists()


@pytest.fixture(scope="module")
def cube(tmp_path_factory):
    out = tmp_path_factory.mktemp("cube")
    return out, reproduce.cube(str(out), seed=1, fast=True)


@pytest.fixture(scope="module")
def coupling(tmp_path_factory):
    out = tmp_path_factory.mktemp("coupling")
    return out, reproduce.coupling(str(out), seed=1, fast=True)


# The paper's printed numbers, typed here from the paper (not imported from reproduce.py, so a
# transcription error there fails): Table 2 (deterministic value, probabilistic value, std %,
# in 1e4 N*m), Table 6 (upper triangles k11..k66 of the reduced joint matrices, N*m, branch 3
# clamped) and the section VII joint-level energies under the MDSE load.
PAPER_TABLE2 = {
    "kx12": (1.2562, 1.0097, 0.67), "ky12": (0.9663, 1.0112, 0.60), "kz12": (0.9775, 1.0147, 0.48),
    "kx23": (0.9726, 0.9982, 1.22), "ky23": (1.3021, 1.0076, 0.99), "kz23": (1.1297, 0.9978, 0.61),
    "kx31": (0.9514, 0.9937, 1.02), "ky31": (0.9370, 0.9945, 0.41), "kz31": (0.9662, 1.0184, 0.79),
}
PAPER_T6_COUPLED = [0.6093e7, -0.7237e6, -0.7896e5, 0.3134e5, -0.1431e6, 0.2812e7, 0.6240e7, 0.7428e5,
                    -0.4054e5, 0.7228e5, -0.1295e6, 0.3108e6, -0.9172e3, -0.2547e5, 0.1992e5, 0.3009e6,
                    0.8608e5, 0.7609e5, 0.6006e7, -0.6980e6, 0.6032e7]
PAPER_T6_UNCOUPLED = [0.166e7, 0, 0, -0.4847e6, 0, 0, 0.3281e7, 0, 0, -0.7254e6, 0, 0.4401e6, 0, 0, -0.1941e6,
                      0.1328e7, 0, 0, 0.2553e7, 0, 0.2063e7]
PAPER_JOINT_ENERGY = {"complex": 0.3358e-5, "simple": 0.0808e-5}  # N*m, section VII
PAPER_JOINT_DIFFERENCE_PCT = 76


def test_cube_files(cube):
    out, _ = cube
    _check_files(out, "cube", ["cube_table2", "cube_table2_summary", "cube_fig4_history", "cube_fig4_iterations"],
                 ["cube_fig4"])
    header, rows = _csv(out / "cube_table2.csv")
    assert [r[0] for r in rows] == reproduce.NAMES9
    cols = [header.index(c) for c in ("paper det.", "paper prob.", "paper std %")]
    for r in rows:
        assert tuple(float(r[c]) for c in cols) == PAPER_TABLE2[r[0]], r[0]


def _sym(upper):
    K = np.zeros((6, 6))
    K[np.triu_indices(6)] = upper
    return K + np.triu(K, 1).T


def test_joint_level_mdse_of_table6_against_the_paper():
    """Section VII from Table 6 as printed: the MDSE load is (practically) a unit moment in
    theta_x2, and the energies F^T K^-1 F (= 2E, twice Eq. 12b's E, docs/reproduction.md) equal
    the paper's 0.3358e-5 and 0.0808e-5 N*m within 1% (Table 6 is printed to 4 digits: the
    inverse of the coupled matrix moves by ~0.7% within that rounding), a 76% difference
    (within 1.5 points)."""
    m = fj.mdse(_sym(PAPER_T6_COUPLED), _sym(PAPER_T6_UNCOUPLED))
    f = np.array(m["load"])
    assert np.argmax(abs(f)) == 3 and abs(f[3]) > 0.99  # theta_x2 (k44), order x1 y1 z1 x2 ...
    assert 2 * m["energy_complex"] == pytest.approx(PAPER_JOINT_ENERGY["complex"], rel=0.01)
    assert 2 * m["energy_simple"] == pytest.approx(PAPER_JOINT_ENERGY["simple"], rel=0.01)
    diff = 100 * (m["energy_complex"] - m["energy_simple"]) / m["energy_complex"]
    assert diff == pytest.approx(PAPER_JOINT_DIFFERENCE_PCT, abs=1.5)


def test_cube_table2_probabilistic_beats_deterministic(cube):
    _, res = cube
    t = res["table2"][20]
    prob = np.array(t["prob"])
    std = np.array(t["std_pct"])
    assert np.all(abs(prob - 1) < 0.15)
    assert np.all((std > 1) & (std < 10))
    # 95% intervals cover the truth for most springs
    assert np.sum(abs(prob - 1) < 1.96 * std / 100 * prob) >= 7
    assert t["dof"] == 240 - 9 and 0.7 < t["chi2"] / t["dof"] < 1.3
    s = res["table2_summary"][20]
    assert np.mean(s["det"]) > 2 * np.mean(s["prob"])
    assert np.mean(s["det_abs"]) > 2 * np.mean(s["prob"])
    assert np.max(s["prob"]) < 0.1


def test_cube_fig4_histories(cube):
    _, res = cube
    finals = [h["objective"][-1] for h in res["fig4"].values()]
    # every schedule and start reaches the same optimum
    assert max(finals) == pytest.approx(min(finals), rel=1e-9)
    for key, h in res["fig4"].items():
        assert h["objective"][0] > 5 * h["objective"][-1], key
        assert h["step"][-1] < 1e-8, key
        assert h["iterations"] == len(h["step"]), key
    c, n = res["iterations"]["combined@1.5"], res["iterations"]["newton@1.5"]
    assert c["converged"] == n["converged"] == len(res["seeds"])
    # with a 0.1% tolerance the fixed-point start pays off (the paper's claim), not at 1e-9
    assert np.mean(c["to_1e-3"]) < np.mean(n["to_1e-3"])


def test_bias_via_cli(tmp_path):
    assert cli.main(["reproduce", "bias", "--out", str(tmp_path), "--fast"]) == 0
    _check_files(tmp_path, "bias", ["bias_fig6"], ["bias_fig6"])
    res = json.loads((tmp_path / "bias.json").read_text())
    assert 1 in res["missing"]  # one load case cannot determine 9 springs
    _, rows = _csv(tmp_path / "bias_fig6.csv")
    assert rows[0][1] == "" and "IdentifiabilityError" in rows[0][-1]
    n = res["cases"]
    d0, d9 = res["data"]["1.0"], res["data"]["0.9"]
    i10, i20 = n.index(10), n.index(20)
    for d in (d0, d9):
        assert d["value"][0] is None and d["error"][0].startswith("IdentifiabilityError")  # null, not NaN
    err0 = [None if v is None else abs(v / 1e4 - 1) for v in d0["value"]]
    err9 = [None if v is None else abs(v / 1e4 - 1) for v in d9["value"]]
    # unbiased: consistent with the truth; about 5% std at 10 cases (section VI-A)
    assert err0[i20] < 2.5 * d0["std"][i20] / 1e4
    assert 3 < 100 * d0["std"][i10] / d0["value"][i10] < 9
    # biased: the error does not shrink with more cases and is significant at 20
    assert err9[i20] >= 0.7 * err9[i10]
    assert err9[i20] > 0.05 and err9[i20] > 2 * d9["std"][i20] / 1e4
    assert err9[i20] > 3 * err0[i20]


def test_car(tmp_path):
    res = reproduce.car(str(tmp_path), seed=1, fast=True)
    _check_files(tmp_path, "car", ["car_table4", "car_table5"], ["car_table5"])
    t4 = res["table4"]
    for s in ("joint", "away"):
        assert np.all(abs(np.array(t4[s]["values"]) / 1.15 - 1) < 0.2)
        assert np.all(np.array(t4[s]["std_pct"]) < 8)
    # away-from-joint sensors give better estimates (Table 4), more cases smaller std (Table 5)
    assert np.mean(t4["away"]["std_pct"]) < np.mean(t4["joint"]["std_pct"])
    assert np.mean(res["table5"][10]) < np.mean(res["table5"][5])
    assert res["table5"][5] == pytest.approx(t4["away"]["std_pct"])


def test_coupling_files(coupling):
    out, _ = coupling
    _check_files(out, "coupling", ["coupling_joint", "coupling_crlb", "coupling_attempts", "coupling_uncoupled",
                                   "coupling_assembly"], ["coupling"])


def test_coupling_joint_level_matches_paper_with_factor_two(coupling):
    _, res = coupling
    paper = res["joint"][0]  # the paper's comparison: estimated coupled vs estimated uncoupled
    assert paper["dominant"] == "theta_x2"
    assert paper["energy_complex_paper"] == pytest.approx(2 * paper["energy_complex"])
    assert paper["energy_complex_paper"] == pytest.approx(PAPER_JOINT_ENERGY["complex"], rel=0.01)
    assert paper["energy_simple_paper"] == pytest.approx(PAPER_JOINT_ENERGY["simple"], rel=0.01)
    # Eq. 12b's own 1/2 F^T K^-1 F is off by the factor 2
    assert paper["energy_complex"] == pytest.approx(PAPER_JOINT_ENERGY["complex"] / 2, rel=0.01)
    assert 100 * paper["relative_difference"] == pytest.approx(PAPER_JOINT_DIFFERENCE_PCT, abs=1.5)


def test_coupling_on_our_cube_is_unidentifiable_and_coupling_is_negligible(coupling):
    _, res = coupling
    crlb = np.array(res["crlb"]["joint"])
    assert len(crlb) == 21 and crlb.min() > 30 and crlb.max() > 1e4
    assert res["relative_rotation"]["coupled"][0] < 0.1 * res["relative_rotation"]["cube"][0]
    assert any(a[2] == "IdentifiabilityError" for a in res["attempts"])
    chi2, dof = res["uncoupled_chi2"]["noise-free fit (joint sensors)"]
    assert chi2 < 0.2 * dof  # ignoring the coupling costs far less than the 5% noise
    assert res["loaded_nodes"] == [6, 8, 3]
    for a in res["assembly"]:
        assert a["energy_flexible"] > a["energy_complex"] > 0
        assert abs(a["energy_complex"] - a["energy_simple"]) < 0.01 * a["energy_complex"]


def test_cli_reproduce_rejects_unknown_study(capsys):
    with pytest.raises(SystemExit) as e:
        cli.build_parser().parse_args(["reproduce", "table9", "--out", "x"])
    assert e.value.code == 2
    assert "table9" in capsys.readouterr().err
