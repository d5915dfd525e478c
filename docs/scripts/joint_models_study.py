"""The three joint models on shell-modelled welded joints (docs/joint-models.md, issue 14).

Data: tests/python/shell_joints/generate.py (an independent OpenSeesPy generator: square tubes
with ShellDKGQ walls out to the end of the joint region, Timoshenko beams beyond; written
without reading the identification code). For each structure and joint model: identify on the
first FIT load cases of the noisy readings, report chi2/dof, the held-out error on the other
cases (RMS of (y - h)/sigma, 1 = the noise level), the noise-free misfit (chi2/dof on the exact
readings), and the identified zone lengths beside the shell region; then the extensions of the
rigid-zone model (full offset vectors, translational springs kt, the coupled matrix), each alone
and together, fitted to the noise-free readings as well, with the share of the uncoupled model's
noise-free misfit each removes.

    python tests/python/shell_joints/generate.py --out /work/shell-data --seed 1
    python docs/scripts/joint_models_study.py /work/shell-data --out docs/joint_models_study.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import flexjoint as fj
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "tests", "python"))
from zone_minimum import check_minimum  # the independent at-a-minimum check

FIT = 12
MAX_ITERATIONS = 1000
# name: (joint model of the springs, rigid zone, full offset vectors, translational springs)
MODELS = {
    "uncoupled": ("uncoupled", False, False, False),
    "coupled": ("coupled", False, False, False),
    "rigid-zone": ("uncoupled", True, False, False),
    "uncoupled+kt": ("uncoupled", False, False, True),
    "rigid-zone+offsets": ("uncoupled", True, True, False),
    "rigid-zone+kt": ("uncoupled", True, False, True),
    "rigid-zone-coupled": ("coupled", True, False, False),
    "rigid-zone-coupled+kt": ("coupled", True, False, True),
    "rigid-zone-coupled+offsets": ("coupled", True, True, False),
    "rigid-zone+offsets+kt": ("uncoupled", True, True, True),
    "rigid-zone-coupled+offsets+kt": ("coupled", True, True, True),
    "full": ("full", False, False, False),
}


def _split(meas: fj.Measurements, cases: list[str]):
    keep = [i for i, r in enumerate(meas.rows) if r[0] in cases]
    V = None if meas.V_m is None else meas.V_m[np.ix_(keep, keep)]
    return fj.Measurements([meas.rows[i] for i in keep], V)


def _held_out(model, meas: fj.Measurements) -> float:
    U = fj.solve(model)["displacements"]
    z = [(r[4] - U[model.dof_index(r[1], r[3], r[2]), model.case_names.index(r[0])]) / r[5] for r in meas.rows]
    return float(np.sqrt(np.mean(np.square(z))))


def _fit(model, kind: str, meas):
    springs, zone, offsets, kt = MODELS[kind]
    m = fj.with_joint_model(model, springs)
    if zone:
        m = fj.with_joint_model(m, "rigid-zone")
    # the zone fits' Levenberg-Marquardt crawls along the knee's and the cube's offset valleys: 1000
    # iterations (the knee's coupled + offsets fit converges at 259 noisy, 447 noise-free)
    r = fj.identify(m, meas, offsets=offsets, kt=kt, max_iterations=MAX_ITERATIONS if zone or kt else None)
    fitted = r["model"] if "model" in r else fj.with_joint_model(m, springs, [r["values"]])
    return r, fitted


def _zones(r) -> dict:
    """Zone lengths, or the offset vectors' components, with their std (None at a bound)."""
    return {n: (float(v), None if s is None or not np.isfinite(s) else float(s))
            for n, v, s in zip(r["names"], r["values"], r["std"]) if ".zone" in n or ".offset" in n}


def study(root: str, n_fit: int = FIT, names: list[str] | None = None) -> dict:
    out = {}
    for name in sorted(os.listdir(root)):
        d = os.path.join(root, name)
        if not os.path.isdir(d) or (names and name not in names):
            continue
        model = fj.load(os.path.join(d, "model.json"))
        with open(os.path.join(d, "truth.json"), encoding="utf-8") as f:
            truth = json.load(f)
        meas, exact = fj.read_csv(os.path.join(d, "meas.csv")), fj.read_csv(os.path.join(d, "exact.csv"))
        cases = model.case_names
        fit, hold = cases[:n_fit], cases[n_fit:]
        res = {}
        for kind in MODELS:
            try:
                r, fitted = _fit(model, kind, _split(meas, fit))
                r0, _ = _fit(model, kind, _split(exact, fit))
            except fj.FlexjointError as e:
                res[kind] = {"error": f"{type(e).__name__}: {e}"}
                continue
            zones = _zones(r)
            # the independent check (tests/python/zone_minimum.py): scipy's least_squares from the
            # answer on the same residual; relative chi2 reduction and largest move in std
            at_min = {}
            if "model" in r:
                for tag, rr, mm in (("noisy", r, _split(meas, fit)), ("noise_free", r0, _split(exact, fit))):
                    c = check_minimum(rr, mm)
                    at_min[tag] = {"relative_reduction": c["relative_reduction"],
                                   "max_move_in_std": c["max_move_in_std"]}
            res[kind] = {"at_minimum_check": at_min, "chi2_dof": r["chi2"] / r["dof"], "noise_free_chi2_dof": r0["chi2"] / r0["dof"],
                         "held_out_rms": _held_out(fitted, _split(meas, hold)), "converged": bool(r["converged"]),
                         "noise_free_converged": bool(r0["converged"]), "iterations": int(r["iterations"]),
                         "parameters": len(r["names"]), "zones": zones, "noise_free_zones": _zones(r0),
                         "kt": {n: float(v) for n, v in zip(r["names"], r["values"]) if ".kt" in n},
                         "at_bound": list(r["at_bound"]), "notes": r["notes"][:6]}
            if zones:
                pnames = list(r["names"])  # not `names`, the structures asked for
                corr = np.asarray(r["correlation"], dtype=float)  # None (withheld) as NaN, skipped below
                geo = [i for i, n in enumerate(pnames) if ".zone" in n or ".offset" in n]
                springs = [j for j, n in enumerate(pnames) if ".zone" not in n and ".offset" not in n and ".kt" not in n]
                res[kind]["largest_zone_spring_correlation"] = float(max(
                    abs(corr[i, j]) for i in geo for j in springs if np.isfinite(corr[i, j])))
        base = res.get("uncoupled", {}).get("noise_free_chi2_dof")
        if base:
            res["share_removed_noise_free"] = {k: 1 - v["noise_free_chi2_dof"] / base for k, v in res.items()
                                              if isinstance(v, dict) and "noise_free_chi2_dof" in v}
        res["shell_region"] = {f"zone{a['joint_branch_element']}": a["shell_length_from_centre"] for a in truth["arms"]}
        out[name] = res
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("root")
    ap.add_argument("--out")
    ap.add_argument("--fit", type=int, default=FIT, help="load cases to fit on (the rest are held out)")
    ap.add_argument("--structures", help="comma-separated subset of the structures under ROOT")
    a = ap.parse_args()
    res = study(a.root, a.fit, a.structures.split(",") if a.structures else None)
    text = json.dumps(res, indent=1)
    if a.out:
        from flexjoint._files import atomic_write

        atomic_write(a.out, text + "\n")
    for name, r in res.items():
        print(name, "shell region", r["shell_region"])
        for kind in MODELS:
            x = r[kind]
            if "error" in x:
                print(f"  {kind:30s} {x['error'][:150]}")
                continue
            print(f"  {kind:30s} chi2/dof {x['chi2_dof']:9.2f}  noise-free {x['noise_free_chi2_dof']:9.2f}  held-out "
                  f"{x['held_out_rms']:7.2f}  conv {x['converged']}/{x['noise_free_converged']}  "
                  + "".join(f"scipy {v['relative_reduction']:.1e}/{v['max_move_in_std']:.2f} "
                            for v in x["at_minimum_check"].values())
                  + ", ".join(f"{k.split('.')[-1]}={v[0]:.4f}" for k, v in x["zones"].items()))


if __name__ == "__main__":
    main()
