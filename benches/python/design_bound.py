"""A certified lower bound on the worst std of ln k that any layout of a budget can reach
(issue 23; docs/design.md, "How far from the best layout").

A layout reads channels c (w_c = 1) in load cases l (v_l = 1); its information is
I = Σ_{l,c} z_lc a_lc a_lcᵀ with z_lc = w_c v_l, a_lc the whitened sensitivity rows of ln k
(`fj.design_information`). Relaxing w, v and z to [0, 1] under constraints every layout of the
budget satisfies,

    Σ_gauges w_c ≤ G,  Σ_inclinometers w_c ≤ R,  Σ_l v_l ≤ N,  z_lc ≤ min(w_c, v_l),
    Σ_c z_lc ≤ (G + R) v_l,  Σ_l z_lc ≤ N w_c,  Σ z ≤ (G + R) N,

makes min_z max_j (I(z)⁻¹)_jj a convex problem (each (I⁻¹)_jj = matrix_frac(e_j, I) is convex in
z): its optimum is at most that of every layout, so its square root bounds the worst std of
every layout from below. Solved with CVXPY (Clarabel). Also reported: the layout rounded from
the relaxed weights (the N cases and the G + R channels of the largest weights).

    python benches/python/design_bound.py --out docs/design_bound.json
"""

from __future__ import annotations

import argparse
import json
import time

import cvxpy as cp
import numpy as np


def worst_std(A: np.ndarray) -> float:
    """The largest std of ln k of a stacked whitened Jacobian (by SVD; inf if rank-deficient)."""
    _, s, vt = np.linalg.svd(A, full_matrices=False)
    if s.size < A.shape[1] or s[-1] <= 1e-12 * s[0]:
        return float("inf")
    return float(np.sqrt(((vt.T / s) ** 2).sum(axis=1)).max())


def stack(rows: np.ndarray, channels, cases) -> np.ndarray:
    return rows[np.ix_(list(cases), list(channels))].reshape(len(cases) * len(channels), -1)


def relaxed_bound(rows: np.ndarray, rotation: np.ndarray, gauges: int, inclinometers: int, cases: int):
    """(bound, w, v): the relaxation's optimum as a worst std, and its channel and case weights.
    rows: cases x channels x p; rotation: per channel, whether it is an inclinometer."""
    L, C, p = rows.shape
    A = rows.reshape(L * C, p)
    scale = float(np.sqrt((A**2).sum(axis=0)).max())  # conditioning only: std scales by 1/scale
    A = A / scale
    w, v, z, t = cp.Variable(C), cp.Variable(L), cp.Variable((L, C)), cp.Variable()
    info = A.T @ cp.multiply(cp.reshape(z, (L * C, 1), order="C"), A)
    per_case = gauges + inclinometers
    cons = [w >= 0, w <= 1, v >= 0, v <= 1, z >= 0,
            z <= np.ones((L, 1)) @ cp.reshape(w, (1, C), order="C"),
            z <= cp.reshape(v, (L, 1), order="C") @ np.ones((1, C)),
            cp.sum(w[~rotation]) <= gauges, cp.sum(w[rotation]) <= inclinometers, cp.sum(v) <= cases,
            cp.sum(z, axis=1) <= per_case * v, cp.sum(z, axis=0) <= cases * w, cp.sum(z) <= per_case * cases]
    cons += [cp.matrix_frac(np.eye(p)[:, j], info) <= t for j in range(p)]
    prob = cp.Problem(cp.Minimize(t), cons)
    prob.solve(solver=cp.CLARABEL)
    if prob.status != cp.OPTIMAL:
        raise RuntimeError(f"relaxation not solved: {prob.status}")
    return float(np.sqrt(t.value) / scale), np.asarray(w.value), np.asarray(v.value)


def rounded(rows, rotation, w, v, gauges, inclinometers, cases):
    """The layout of the largest relaxed weights: the cases, the gauges, the inclinometers."""
    cs = sorted(np.argsort(-v)[:cases].tolist())
    g = [int(i) for i in np.argsort(-w) if not rotation[i]][:gauges]
    r = [int(i) for i in np.argsort(-w) if rotation[i]][:inclinometers]
    return cs, sorted(g + r)


def main(argv=None) -> int:
    import flexjoint as fj

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out")
    a = ap.parse_args(argv)
    noise, floor = 0.05, (1e-6, 1e-5)
    budget = {"sensors": 30, "inclinometers": 3, "cases": 6}
    model = fj.example("car").with_load_layout("both", cases=50, force=1000.0, moment=100.0)
    info = fj.design_information(model, noise=noise, floor=floor)
    rows = np.asarray(info["rows"])
    rotation = np.array([str(ch[2]).startswith("r") for ch in info["channels"]])
    index = {(int(n), None if b is None else int(b), d): i for i, (n, b, d) in enumerate(info["channels"])}
    t0 = time.perf_counter()
    bound, w, v = relaxed_bound(rows, rotation, budget["sensors"], budget["inclinometers"], budget["cases"])
    seconds = time.perf_counter() - t0
    cs, ch = rounded(rows, rotation, w, v, budget["sensors"], budget["inclinometers"], budget["cases"])
    out = {"budget": budget, "candidates": {"channels": int(rows.shape[1]), "cases": int(rows.shape[0])},
           "lower_bound_worst_std": bound, "relaxation_seconds": seconds,
           "rounded_worst_std": worst_std(stack(rows, ch, cs)),
           "every_candidate_in_every_case": worst_std(rows.reshape(-1, rows.shape[2])), "designed": {}}
    for crit in ("D", "A", "E"):
        plan = fj.design(model, **budget, noise=noise, floor=floor, criterion=crit)
        pch = [index[(c["node"], c.get("branch"), c["dof"])] for c in plan["channels"]]
        pcs = [info["cases"].index(c) for c in plan["cases"]]
        out["designed"][crit] = worst_std(stack(rows, pch, pcs))
    print(json.dumps(out, indent=1))
    if a.out:
        with open(a.out, "w", encoding="utf-8") as f:
            json.dump(out, f, indent=1)
            f.write("\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
