"""Section VII: the MDSE load on the Table 6 matrices and at assembly level."""

import flexjoint as fj
import numpy as np
import pytest

# Table 6 as printed (N*m), upper triangle row-major k11..k66, transcribed once in the package.
from flexjoint.reproduce.paper import COUPLED, EXACT, UNCOUPLED


def sym(v):
    K = np.zeros((6, 6))
    K[np.triu_indices(6)] = v
    return K + np.triu(K, 1).T


def test_table6_energies_match_numpy():
    Kc, Ks = sym(COUPLED), sym(UNCOUPLED)
    m = fj.mdse(Kc, Ks)
    D = np.linalg.inv(Kc) - np.linalg.inv(Ks)
    w, V = np.linalg.eigh(D)
    f = V[:, -1] * np.sign(V[np.argmax(abs(V[:, -1])), -1])
    assert np.allclose(m["load"], f, rtol=0, atol=1e-10)
    assert m["eigenvalue"] == pytest.approx(w[-1], rel=1e-10)
    assert m["energy_complex"] == pytest.approx(0.5 * f @ np.linalg.solve(Kc, f), rel=1e-10)
    assert m["energy_simple"] == pytest.approx(0.5 * f @ np.linalg.solve(Ks, f), rel=1e-10)
    # the paper's theta_x2 (k44) direction
    assert m["dominant"] == 3 and abs(m["load"][3]) > 0.99
    # The paper's printed 0.3358e-5 and 0.0808e-5 are F^T K^-1 F = 2E; the Table 6 entries are
    # rounded to 4 digits, so agreement to 1% is what can be asked.
    assert 2 * m["energy_complex"] == pytest.approx(0.3358e-5, rel=0.01)
    assert 2 * m["energy_simple"] == pytest.approx(0.0808e-5, rel=0.01)


def test_mdse_maximizes_the_ratio_and_is_scale_invariant():
    rng = np.random.default_rng(0)
    Kc, Ks = sym(EXACT), sym(UNCOUPLED)
    m = fj.mdse(Kc, Ks)
    Cc, Cs = np.linalg.inv(Kc), np.linalg.inv(Ks)
    best = m["load"] @ (Cc - Cs) @ m["load"]
    F = rng.standard_normal((6, 20000))
    ratios = np.einsum("ij,ik,kj->j", F, Cc - Cs, F) / np.einsum("ij,ij->j", F, F)
    assert ratios.max() <= best * (1 + 1e-12)
    m2 = fj.mdse(1e3 * Kc, 1e3 * Ks)
    assert np.allclose(m2["load"], m["load"], atol=1e-10)
    assert m2["eigenvalue"] == pytest.approx(m["eigenvalue"] / 1e3, rel=1e-10)


def test_bad_matrices():
    with pytest.raises(fj.InputError, match="same size"):
        fj.mdse(np.eye(3), np.eye(4))
    with pytest.raises(fj.InputError, match="positive definite"):
        fj.mdse(-np.eye(3), np.eye(3))
    A = np.eye(3)
    A[0, 1] = 0.5
    with pytest.raises(fj.InputError, match="symmetric"):
        fj.mdse(A, np.eye(3))


def test_uncoupled_to_coupled_conversion_is_exact():
    k = np.linspace(1e4, 9e4, 9)
    kc = fj._core.convert_parameters("uncoupled", 3, k, "coupled")
    assert np.allclose(fj._core.reduced_stiffness("coupled", 3, kc), fj._core.reduced_stiffness("uncoupled", 3, k))
    # and back
    assert np.allclose(fj._core.convert_parameters("coupled", 3, kc, "uncoupled"), k, rtol=1e-10)


def test_assembly_level_energies_order(tmp_path):
    """Stiffer joint -> less energy: coupled-exact joint vs an uncoupled fit vs no joint stiffness."""
    cube = fj.with_joint_model(fj.example("cube"), "coupled", [EXACT])
    from flexjoint.compare import assembly_level, loaded_dofs

    unc = fj._core.convert_parameters("coupled", 3, np.array(EXACT), "uncoupled")
    cn, un = fj._core.parameter_names("coupled", 3), fj._core.parameter_names("uncoupled", 3)
    ra = {"joints": {"J7": {"model": "coupled", "parameters": {n: {"value": v} for n, v in zip(cn, EXACT)}}}}
    rb = {"joints": {"J7": {"model": "uncoupled", "parameters": {n: {"value": v} for n, v in zip(un, unc)}}}}
    out = assembly_level(cube, ra, rb)
    assert len(loaded_dofs(cube)) == 18
    assert out["energy_flexible"] > out["energy_complex"] > 0 and out["energy_flexible"] > out["energy_simple"]
    f = np.array(out["load"])
    assert np.isclose(np.linalg.norm(f), 1.0)


def test_empty_matrices_are_refused():
    with pytest.raises(fj.InputError, match="empty"):
        fj.mdse(np.zeros((0, 0)), np.zeros((0, 0)))


def test_read_result_keeps_the_documents_joint_order():
    """The joints come back in the document's order, so the first joint (the comparison's
    default) is the file's first, not the alphabetically first."""
    from flexjoint import _core

    names = _core.parameter_names("uncoupled", 2)
    doc = {"joints": {jid: {"model": "uncoupled", "parameters": {n: {"value": float(i + 1)} for n in names}}
                      for i, jid in enumerate(["J2", "J10", "J1"])}}
    out = fj.compare.read_result(doc)
    assert list(out) == ["J2", "J10", "J1"]
    assert [float(v[1][0]) for v in out.values()] == [1.0, 2.0, 3.0] and out["J2"][0] == "uncoupled"
