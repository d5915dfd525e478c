"""Wall time of the full joint's estimator on the shell joints (docs/benchmarks.md, "The full
joint on the driver"): the median of five fits of each joint, with chi2, iterations and
convergence. Run it with each build's Python to compare them; the data come from the shell
generator:

    python tests/python/shell_joints/generate.py --out DIR --structures tjoint,knee --levels 4,8 --seed 1
    python benches/python/full_joint_timing.py --data DIR [--fit-cases 12]

``--fit-cases N`` fits the first N load cases only (the 12 that tests/python/test_joint_models.py
fits against the independent check, tests/python/full_joint_check.py).
"""

from __future__ import annotations

import argparse
import json
import time

import flexjoint as fj
import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", required=True, help="the shell generator's output directory")
    ap.add_argument("--repeat", type=int, default=5, help="fits per joint (the median is reported)")
    ap.add_argument("--fit-cases", type=int, help="fit the first N load cases only (default: all)")
    args = ap.parse_args()
    out = {}
    for name in ("tjoint", "knee"):
        model = fj.with_joint_model(fj.load(f"{args.data}/{name}/model.json"), "full")
        meas = fj.read_csv(f"{args.data}/{name}/meas.csv")
        if args.fit_cases is not None:
            cases = set(model.case_names[:args.fit_cases])
            keep = [i for i, row in enumerate(meas.rows) if row[0] in cases]
            V = None if meas.V_m is None else meas.V_m[np.ix_(keep, keep)]
            meas = fj.Measurements([meas.rows[i] for i in keep], V)
        times = []
        for _ in range(args.repeat):
            t = time.perf_counter()
            r = fj.identify(model, meas)
            times.append(time.perf_counter() - t)
        times.sort()
        out[name] = {"chi2": r["chi2"], "iterations": r["iterations"], "converged": r["converged"],
                     "median_s": times[len(times) // 2]}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
