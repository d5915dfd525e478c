"""Can a rigid zone out to the shell interface plus one symmetric 6(n-1) x 6(n-1) joint matrix on
all six relative DOFs of the branch ends represent the shell joints exactly, and what do the
generator's loads determine? (docs/joint-models.md, "The physics that is left"; issue 14.)

Independent of flexjoint's identification code: OpenSeesPy and NumPy only, with the generator's
own structures and beam layout (tests/python/shell_joints/generate.py).

The generator's structures are trees (one clamped arm, every other arm a cantilever off the joint
region), so every free arm b carries only its own far-end load into the region: the wrench at its
interface is w_b = [F; M + (x_end - x_int) x F]. Replace the shell region by a rigid one (OpenSees:
node 1 with rigidLink beam to every interface node, the same ElasticTimoshenkoBeam parts): the
clamped arm, and the free arms' beam parts, deform the same; what differs is only the motion d_b of
each free arm's interface relative to the rigid region, carried rigidly along its arm. By
linearity d = C w, C the region's 6(n-1) x 6(n-1) compliance at the free interfaces with the
clamped arm's interface held: symmetric positive definite by Betti, any such C is one joint matrix
on the relative DOFs (the change of coordinates from interface to branch-end-at-the-centre
relative DOFs is invertible). So the readings are

    y = y_rigid(F) + B C W(F) + noise,

linear in the m(m+1)/2 entries of C (m = 6(n-1)), and C is determined iff the fit cases' W has
rank m. This script fits C by weighted linear least squares (SVD) on the first FIT cases and reports
chi2/dof (noisy, noise-free), the held-out RMS of (y - h)/sigma on the other cases, the rank and
conditioning of the design, C's symmetry and definiteness from an unconstrained fit, and the noisy
fit with C kept positive definite (C = L Lᵀ, ``fit_spd``).

    python tests/python/full_joint_check.py /work/shell-data --out docs/full_joint_check.json
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import json
import os

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
GEN = os.path.join(HERE, "shell_joints", "generate.py")
DOFS = ("ux", "uy", "uz", "rx", "ry", "rz")


def _generator():
    spec = importlib.util.spec_from_file_location("shell_generate", GEN)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def rigid_region_responses(gen, struct, loaded=None):
    """Sensor responses (rows: gen.sensor_labels) to unit loads on the DOFs ``loaded`` ((node,
    dof index) pairs; default every free-end DOF, node by node, ux..rz) of the beam parts with a
    rigid joint region (OpenSees)."""
    ops = gen._ops()
    ops.wipe()
    ops.model("basic", "-ndm", 3, "-ndf", 6)
    nodes, elems = gen.beam_layout(struct)
    arms = struct["arms"]
    for nid, x in nodes.items():
        ops.node(nid, *[float(v) for v in x])
    for ax in range(3):
        ops.geomTransf("Linear", ax + 1, *gen._orient(ax))
    for eid, n1, n2, ai, inside in elems:
        if inside:
            continue
        t = arms[ai]["tube"]
        ops.element("ElasticTimoshenkoBeam", eid, n1, n2, t["E"], t["G"], t["A"], t["J"], t["Iy"], t["Iz"],
                    t["Asy"], t["Asz"], arms[ai]["axis"] + 1)
    for i, arm in enumerate(arms, start=1):
        ops.rigidLink("beam", 1, 10 * i + 1)
        if arm["end"] == "clamp":
            ops.fix(10 * i + 3, 1, 1, 1, 1, 1, 1)
    return _unit_load_responses(gen, struct, loaded)


def shell_responses(gen, struct, loaded, n_across):
    """The same for the generator's own shell truth (its ``build_opensees``, mesh ``n_across``)."""
    gen.build_opensees(struct, "shell", n_across)
    return _unit_load_responses(gen, struct, loaded)


def _unit_load_responses(gen, struct, loaded):
    ops = gen._ops()
    ops.constraints("Transformation")
    ops.numberer("RCM")
    ops.system("UmfPack")
    ops.test("NormDispIncr", 1e-12, 10)
    ops.algorithm("Linear")
    ops.integrator("LoadControl", 1.0)
    ops.analysis("Static")
    ops.timeSeries("Constant", 1)
    labels = gen.sensor_labels(struct)
    if loaded is None:
        loaded = [(n, d) for n in gen.free_end_nodes(struct) for d in range(6)]
    G = np.zeros((len(labels), len(loaded)))
    for col, (n, d) in enumerate(loaded):
        ops.pattern("Plain", col + 1, 1)
        f = [0.0] * 6
        f[d] = 1.0
        ops.load(n, *f)
        if ops.analyze(1) != 0:
            raise RuntimeError("OpenSees analyze failed")
        for r, (nn, dd) in enumerate(labels):
            G[r, col] = ops.nodeDisp(nn, DOFS.index(dd) + 1)
        ops.remove("loadPattern", col + 1)
        ops.reset()
    ops.wipe()
    return G


def other_load_points(gen, root, name, C):
    """Unit loads at the free arms' interface and mid-point nodes instead of their far ends (the
    shell truth at the data's mesh and the rigid-region model, OpenSees): the largest relative
    misfit of the region's C fitted to the far-end cases, max |(G - G_rigid) - B C W| / max |G|.
    Round-off says such loads give the region nothing the far-end loads did not."""
    struct = gen.structures()[name]
    with open(os.path.join(root, name, "truth.json"), encoding="utf-8") as f:
        n_across = json.load(f)["mesh_chosen"]["n_across"]
    nodes, _ = gen.beam_layout(struct)
    free = [i for i, a in enumerate(struct["arms"], start=1) if a["end"] == "free"]
    loaded = [(10 * i + k, d) for i in free for k in (1, 2) for d in range(6)]
    G = shell_responses(gen, struct, loaded, n_across)
    Gr = rigid_region_responses(gen, struct, loaded)
    W = np.zeros((6 * len(free), len(loaded)))
    for col, (n, d) in enumerate(loaded):
        q = free.index(n // 10)
        f = np.zeros(6)
        f[d] = 1.0
        W[6 * q:6 * q + 3, col] = f[:3]
        W[6 * q + 3:6 * q + 6, col] = f[3:] + _cross(nodes[n] - nodes[10 * (n // 10) + 1]) @ f[:3]
    _, B, _ = operators(gen, struct, np.zeros((6 * len(free), 1)))
    # per kind (translations, rotations), as the readings' sigmas are
    tr = np.array([d.startswith("u") for _, d in gen.sensor_labels(struct)])
    err = (G - Gr) - B @ C @ W
    return float(max(np.abs(err[k]).max() / np.abs(G[k]).max() for k in (tr, ~tr)))


def _cross(r):
    """[r]x, so that _cross(r) @ v = r x v."""
    return np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])


def read(path, labels, cases):
    """Values and sigmas (sensors x cases) of a generator CSV."""
    row = {lab: i for i, lab in enumerate(labels)}
    col = {c: j for j, c in enumerate(cases)}
    Y, S = np.full((len(labels), len(cases)), np.nan), np.full((len(labels), len(cases)), np.nan)
    with open(path, newline="", encoding="utf-8") as f:
        for r in csv.DictReader(f):
            i, j = row[(int(r["node"]), r["dof"])], col[r["case"]]
            Y[i, j], S[i, j] = float(r["value"]), float(r["sigma"])
    assert np.isfinite(Y).all() and np.isfinite(S).all()
    return Y, S


def operators(gen, struct, F):
    """W (m x cases): the free arms' interface wrenches; B (sensors x m): a free interface's
    motion carried rigidly to its arm's sensors (u + theta x r, theta); m = 6 x free arms."""
    nodes, _ = gen.beam_layout(struct)
    labels = gen.sensor_labels(struct)
    free = [i for i, a in enumerate(struct["arms"], start=1) if a["end"] == "free"]
    m = 6 * len(free)
    W = np.zeros((m, F.shape[1]))
    B = np.zeros((len(labels), m))
    for q, i in enumerate(free):
        xi, xe = nodes[10 * i + 1], nodes[10 * i + 3]
        f, mo = F[6 * q:6 * q + 3], F[6 * q + 3:6 * q + 6]
        W[6 * q:6 * q + 3] = f
        W[6 * q + 3:6 * q + 6] = mo + _cross(xe - xi) @ f
        for r, (n, d) in enumerate(labels):
            if n // 10 != i:
                continue
            k = DOFS.index(d)
            # u(x) = u_int + theta_int x (x - x_int) = u_int - [x - x_int]x theta_int
            T = np.zeros((6, 6))
            T[:3, :3] = np.eye(3)
            T[:3, 3:] = -_cross(nodes[n] - xi)
            T[3:, 3:] = np.eye(3)
            B[r, 6 * q:6 * q + 6] = T[k]
    return W, B, free


def design(B, W, S, sym=True):
    """Whitened design matrix of vec(B C W) / sigma against C's entries (upper triangle with
    sym, all m^2 entries without), rows sensor-major then case."""
    m = W.shape[0]
    cols, names = [], []
    for a in range(m):
        for b in range(a if sym else 0, m):
            E = np.zeros((m, m))
            E[a, b] = 1.0
            if sym:
                E[b, a] = 1.0
            cols.append(((B @ E @ W) / S).ravel())
            names.append((a, b))
    return np.array(cols).T, names


def fit(B, W, R, S, sym=True):
    """C from the whitened residual R/S = (y - y_rigid)/sigma by least squares (SVD)."""
    X, names = design(B, W, S, sym)
    c, _, rank, sv = np.linalg.lstsq(X, (R / S).ravel(), rcond=None)
    m = W.shape[0]
    C = np.zeros((m, m))
    for v, (a, b) in zip(c, names):
        C[a, b] = v
        if sym:
            C[b, a] = v
    chi2 = float(np.sum(((R - B @ C @ W) / S) ** 2))
    return C, chi2, int(rank), sv, X.shape[1]


def fit_spd(B, W, R, S, C0):
    """The positive definite C = L Lᵀ (L lower triangular) nearest the data: scipy's
    Levenberg-Marquardt on L's entries, from the Cholesky factor of C0 with its eigenvalues
    raised to at least 1e-6 of the largest (the admissible estimate the unconstrained one is not)."""
    from scipy.optimize import least_squares

    m = C0.shape[0]
    w, V = np.linalg.eigh(0.5 * (C0 + C0.T))
    w = np.maximum(w, 1e-6 * w.max())
    il = np.tril_indices(m)
    L0 = np.linalg.cholesky((V * w) @ V.T)
    sc = float(np.abs(L0).max())

    def C_of(x):
        L = np.zeros((m, m))
        L[il] = x * sc
        return L @ L.T

    def res(x):
        return ((R - B @ C_of(x) @ W) / S).ravel()

    sol = least_squares(res, L0[il] / sc, method="lm", x_scale="jac", ftol=1e-14, xtol=1e-14, gtol=1e-14,
                        max_nfev=20000)
    C = C_of(sol.x)
    return C, float(np.sum(sol.fun**2))


def check(gen, root, name, n_fit, other_loads=False):
    struct = gen.structures()[name]
    with open(os.path.join(root, name, "model.json"), encoding="utf-8") as f:
        model = json.load(f)
    cases = model["load_cases"]
    names = [c["name"] for c in cases]
    labels = gen.sensor_labels(struct)
    F = gen.load_matrix(struct, cases)
    Y, S = read(os.path.join(root, name, "exact.csv"), labels, names)
    Ym, Sm = read(os.path.join(root, name, "meas.csv"), labels, names)
    assert np.array_equal(S, Sm), "meas.csv and exact.csv carry different sigmas"
    G = rigid_region_responses(gen, struct)
    Yr = G @ F
    W, B, free = operators(gen, struct, F)
    fit_c, hold = slice(0, n_fit), slice(n_fit, None)
    on_free = np.array([n // 10 in free for n, _ in labels])
    out = {"structure": name, "fit_cases": n_fit, "held_out_cases": len(cases) - n_fit,
           "free_arms": free, "m": W.shape[0], "parameters": W.shape[0] * (W.shape[0] + 1) // 2,
           # the rigid region must leave the clamped arm's readings unchanged (a tree)
           "clamped_arm_difference_rel": float(np.abs((Y - Yr)[~on_free]).max() / np.abs(Y[~on_free]).max()),
           "rigid_region_chi2_dof_noise_free": float(np.sum(((Y - Yr) / S)[:, fit_c] ** 2) / S[:, fit_c].size),
           "load_singular_values_fit": np.linalg.svd(W[:, fit_c], compute_uv=False).tolist()}
    for tag, YY in (("noise_free", Y), ("noisy", Ym)):
        C, chi2, rank, sv, p = fit(B, W[:, fit_c], (YY - Yr)[:, fit_c], S[:, fit_c])
        dof = S[:, fit_c].size - p
        z = ((Ym - Yr - B @ C @ W) / S)[:, hold]
        # the held-out error against the noise and the estimate's own uncertainty together:
        # var(h_i) = x_i Cov x_i, Cov = (X^T X)^-1 of the whitened design (sigma of the fit cases)
        X, _ = design(B, W[:, fit_c], S[:, fit_c])
        Xh, _ = design(B, W[:, hold], np.ones_like(S[:, hold]))
        _, sx, Vt = np.linalg.svd(X, full_matrices=False)
        var = np.sum((Xh @ Vt.T / sx) ** 2, axis=1).reshape(z.shape)
        zt = z * S[:, hold] / np.sqrt(S[:, hold] ** 2 + var)
        out[tag] = {"chi2": chi2, "dof": dof, "chi2_dof": chi2 / dof, "rank": rank, "design_columns": p,
                    "design_sv_ratio_min": float((sv[-1] / sv[0]) ** 2),
                    "held_out_rms_vs_noisy": float(np.sqrt(np.mean(z**2))),
                    "held_out_median_abs_z": float(np.median(np.abs(z))),
                    "held_out_rms_with_parameter_std": float(np.sqrt(np.mean(zt**2))),
                    "C_eigenvalues_min_max": [float(np.linalg.eigvalsh(C).min()), float(np.linalg.eigvalsh(C).max())]}
        if tag == "noisy":
            Cs, chi2s = fit_spd(B, W[:, fit_c], (YY - Yr)[:, fit_c], S[:, fit_c], C)
            zs = ((Ym - Yr - B @ Cs @ W) / S)[:, hold]
            out[tag]["spd"] = {"chi2_dof": chi2s / dof, "eigenvalue_min_rel": float(np.linalg.eigvalsh(Cs).min()
                                                                                   / np.linalg.eigvalsh(Cs).max()),
                               "held_out_rms_vs_noisy": float(np.sqrt(np.mean(zs**2))),
                               "held_out_median_abs_z": float(np.median(np.abs(zs)))}
        if tag == "noise_free" and other_loads:
            out[tag]["other_load_points_misfit_rel"] = other_load_points(gen, root, name, C)
        if tag == "noise_free":
            Cu, chi2u, _, _, _ = fit(B, W[:, fit_c], (YY - Yr)[:, fit_c], S[:, fit_c], sym=False)
            out[tag]["unconstrained_asymmetry"] = float(np.linalg.norm(Cu - Cu.T) / np.linalg.norm(Cu))
            out[tag]["unconstrained_chi2_dof"] = chi2u / (S[:, fit_c].size - Cu.size)
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("root")
    ap.add_argument("--structures", default="tjoint,cubecorner,knee")
    ap.add_argument("--fit", type=int, default=12)
    ap.add_argument("--other-loads", action="store_true",
                    help="also load the interfaces and mid-points (one shell solve per DOF at the data's mesh)")
    ap.add_argument("--out")
    a = ap.parse_args()
    gen = _generator()
    res = {}
    for name in a.structures.split(","):
        if not os.path.isdir(os.path.join(a.root, name)):
            continue
        r = check(gen, a.root, name, a.fit, a.other_loads)
        res[name] = r
        print(f"{name}: m={r['m']} parameters={r['parameters']} clamped-arm diff {r['clamped_arm_difference_rel']:.1e} "
              f"rigid-region chi2/dof {r['rigid_region_chi2_dof_noise_free']:.3g}; load sv "
              f"{min(r['load_singular_values_fit']):.3g}..{max(r['load_singular_values_fit']):.3g}")
        for tag in ("noise_free", "noisy"):
            x = r[tag]
            print(f"  {tag:10s} chi2/dof {x['chi2_dof']:.4g} (dof {x['dof']}), rank {x['rank']}/{x['design_columns']}, "
                  f"(s_min/s_max)^2 {x['design_sv_ratio_min']:.2e}, held-out RMS {x['held_out_rms_vs_noisy']:.3f} (median |z| "
                  f"{x['held_out_median_abs_z']:.3f}; with the estimate's std {x['held_out_rms_with_parameter_std']:.3f}), "
                  f"eig(C) {x['C_eigenvalues_min_max'][0]:.3e}..{x['C_eigenvalues_min_max'][1]:.3e}")
        x = r["noisy"]["spd"]
        print(f"  noisy, C kept positive definite: chi2/dof {x['chi2_dof']:.4g}, eig min/max {x['eigenvalue_min_rel']:.1e}, "
              f"held-out RMS {x['held_out_rms_vs_noisy']:.3f} (median |z| {x['held_out_median_abs_z']:.3f})")
        x = r["noise_free"]
        print(f"  unconstrained: asymmetry {x['unconstrained_asymmetry']:.2e}, chi2/dof {x['unconstrained_chi2_dof']:.3g}")
        if "other_load_points_misfit_rel" in x:
            print(f"  loads at the interfaces and mid-points, predicted by the far-end C: misfit "
                  f"{x['other_load_points_misfit_rel']:.1e} of the largest response")
    if a.out:
        from flexjoint._files import atomic_write  # only to write the result

        atomic_write(a.out, json.dumps(res, indent=1) + "\n")


if __name__ == "__main__":
    main()
