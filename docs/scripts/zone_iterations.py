"""Why the rigid-zone fit needs hundreds of iterations (docs/joint-models.md, "Convergence").

From the zone estimator's point after START iterations, scipy.optimize.least_squares (MINPACK's
Levenberg-Marquardt, ``method="lm"``, Jacobian column scaling, 3-point finite differences) on the
same whitened residual as the independent check (tests/python/zone_minimum.py, fj.solve only), in
two parametrizations of a coupled joint matrix: its stiffness entries (the estimator's, and the
check's) and the entries of its inverse, the compliance C = K^-1. A crawl of hundreds of iterations
in the first and a few in the second says the valley is the parametrization's, not the damping's.

    python docs/scripts/zone_iterations.py /work/shell-data/knee --kind rigid-zone-coupled
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import flexjoint as fj
import numpy as np
from scipy.optimize import least_squares

sys.path.insert(0, os.path.dirname(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "tests", "python"))
import joint_models_study as study
from zone_minimum import ZoneResidual


def compliance_residual(f: ZoneResidual):
    """f in the compliance parametrization of each coupled joint: x_c = upper(C) / max|C| at the
    start, K = C^-1; the other parameters as in f. Returns (g, x0, to_f)."""
    blocks: dict[int, list[int]] = {}
    for j, s in enumerate(f.spec):
        if s[0] == "coupled":
            blocks.setdefault(s[1], []).append(j)
    info = []
    x0 = f.x0.copy()
    for idx in blocks.values():
        m = round((np.sqrt(8 * len(idx) + 1) - 1) / 2)
        iu = np.triu_indices(m)
        ref = f.spec[idx[0]][3]
        K = np.zeros((m, m))
        K[iu] = f.x0[idx] * ref
        K = K + np.triu(K, 1).T
        C = np.linalg.inv(K)
        cref = float(np.abs(C).max())
        x0[idx] = C[iu] / cref
        info.append((idx, m, iu, ref, cref))

    def to_f(x):
        y = x.copy()
        for idx, m, iu, ref, cref in info:
            C = np.zeros((m, m))
            C[iu] = x[idx] * cref
            C = C + np.triu(C, 1).T
            try:
                K = np.linalg.inv(C)
            except np.linalg.LinAlgError:
                return None
            y[idx] = K[iu] / ref
        return y

    def g(x):
        y = to_f(x)
        return np.full(len(f.rows), np.inf) if y is None else f(y)

    return g, x0, to_f


def compare(d: str, kind: str = "rigid-zone-coupled", start: int = 5, max_nfev: int = 4000) -> dict:
    """The estimator to convergence, and MINPACK from its point after ``start`` iterations in both
    parametrizations (the compliance one only with a coupled joint), on the first FIT cases of
    ``d``'s noisy readings."""
    model = fj.load(os.path.join(d, "model.json"))
    meas = study._split(fj.read_csv(os.path.join(d, "meas.csv")), model.case_names[:study.FIT])
    springs, _, offsets, kt = study.MODELS[kind]
    m = fj.with_joint_model(fj.with_joint_model(model, springs), "rigid-zone")
    r0 = fj.identify(m, meas, offsets=offsets, kt=kt, max_iterations=start)
    rf = fj.identify(m, meas, offsets=offsets, kt=kt, max_iterations=5000)
    out = {"structure": os.path.basename(os.path.normpath(d)), "kind": kind, "start_iterations": start,
           "chi2_start": r0["chi2"], "estimator": {"chi2": rf["chi2"], "iterations": rf["iterations"],
                                                   "converged": bool(rf["converged"])}}
    f = ZoneResidual(r0, meas)
    runs = {"stiffness": (f, f.x0)}
    if any(s[0] == "coupled" for s in f.spec):
        g, x0, _ = compliance_residual(f)
        runs["compliance"] = (g, x0)
    for tag, (g, x0) in runs.items():
        sol = least_squares(g, x0, method="lm", jac="3-point", diff_step=1e-6, x_scale="jac", ftol=1e-12,
                            xtol=1e-14, gtol=1e-14, max_nfev=max_nfev)
        out[tag] = {"chi2": float(np.sum(sol.fun**2)), "nfev": int(sol.nfev), "status": int(sol.status),
                    "iterations_about": int(sol.nfev // (2 * len(x0) + 1))}
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("--kind", default="rigid-zone-coupled", choices=list(study.MODELS))
    ap.add_argument("--start", type=int, default=5, help="estimator iterations before scipy takes over")
    ap.add_argument("--max-nfev", type=int, default=4000)
    ap.add_argument("--out")
    a = ap.parse_args()
    out = compare(a.dir, a.kind, a.start, a.max_nfev)
    print(json.dumps(out, indent=1))
    if a.out:
        from flexjoint._files import atomic_write

        atomic_write(a.out, json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
