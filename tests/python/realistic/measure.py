"""Summary of drawn tests and their reference fits: chi2, dof, well-determined springs.

    python tests/python/realistic/measure.py --seeds 5 [--rig torsion|bending|any] [--effect E] [--starts 4]
"""

import argparse
import importlib.util
import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
spec = importlib.util.spec_from_file_location("realistic_generate", os.path.join(HERE, "generate.py"))
g = importlib.util.module_from_spec(spec)
sys.modules[spec.name] = g
spec.loader.exec_module(g)


def main(argv=None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--first", type=int, default=0)
    p.add_argument("--rig", default="torsion", choices=("torsion", "bending", "any"))
    p.add_argument("--effect", default="none", choices=("none", *g.EFFECTS))
    p.add_argument("--starts", type=int, default=4)
    p.add_argument("--json", action="store_true", help="one JSON line per seed instead of the table")
    a = p.parse_args(argv)
    if not a.json:
        print(f"{'seed':>4} {'rig':8} {'cases':>5} {'gauges':>6} {'incl':>4} {'n':>4} {'dof':>4} {'chi2':>8} "
              f"{'p':>6} {'wd@opt':>6} {'wd@truth':>8}  std ln k at the optimum (names order)")
    for seed in range(a.first, a.first + a.seeds):
        case = g.draw(seed, a.rig, None if a.effect == "none" else a.effect)
        fit = g.ml_fit(case, starts=a.starts)
        std_truth = g.design_std(case)
        from scipy.stats import chi2

        pval = float(chi2.sf(fit["chi2"], fit["dof"]))
        wd_truth = int(np.sum(std_truth < g.WELL_DETERMINED))
        row = {"seed": seed, "rig": case.rig, "effect": case.effect, "cases": list(case.layout["cases"]),
               "gauges": len(case.layout["gauges"]), "inclinometers": case.layout["inclinometers"],
               "n_readings": case.n_readings, "dof": fit["dof"], "chi2": fit["chi2"], "p": pval,
               "start_chi2": fit["start_chi2"], "well_determined_at_optimum": fit["well_determined"],
               "well_determined_at_truth": wd_truth, "std_lnk_at_optimum": fit["std_lnk"].tolist(),
               "std_lnk_at_truth": std_truth.tolist(), "names": fit["names"],
               "ln_k_fit_minus_truth": (fit["x"] - np.log(case.truth_parameters)).tolist()}
        if a.json:
            print(json.dumps(g._jsonable(row), allow_nan=False))
        else:
            std = " ".join(f"{v:8.2g}" for v in fit["std_lnk"])
            print(f"{seed:4d} {case.rig:8} {len(case.layout['cases']):5d} {len(case.layout['gauges']):6d} "
                  f"{len(case.layout['inclinometers']):4d} {case.n_readings:4d} {fit['dof']:4d} "
                  f"{fit['chi2']:8.2f} {pval:6.3f} {fit['well_determined']:6d} {wd_truth:8d}  {std}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
