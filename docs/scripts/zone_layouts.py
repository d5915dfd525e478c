"""Which sensor layouts determine the rigid-zone lengths (issue 14, docs/joint-models.md).

    python docs/scripts/zone_layouts.py --out docs/zone_layouts.json

The bundled cube with a rigid zone of 20, 30 and 15 mm on its joint's three branches, simulated
under the paper's noise model (5 % relative), 20 load cases of each layout, five seeds, and each
sensor set; the rigid-zone model is identified from the usual start (0.25 x each branch). For
each layout: the median relative std of the zone lengths and of the springs, and the largest
|correlation| between a zone length and a spring (a zone and a rotational spring trade off:
both make the branch end stiffer), from Eq. 10's covariance of the joint fit.
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

import flexjoint as fj
import numpy as np

ZONE = [0.02, 0.03, 0.015]


def one(layout: str, sensors: str, seed: int) -> dict:
    cube = fj.example("cube").with_load_layout(layout, cases=20, seed=seed)
    truth = fj.with_joint_model(cube, "rigid-zone", zone=[ZONE])
    meas = fj.simulate(truth, sensors, seed=seed)
    r = fj.identify(fj.with_joint_model(cube, "rigid-zone"), meas)
    names = list(r["names"])
    zi = [i for i, n in enumerate(names) if ".zone" in n]
    ki = [i for i, n in enumerate(names) if ".zone" not in n]
    sd, v = np.asarray(r["std"], float), np.asarray(r["values"], float)
    corr = np.asarray(r["correlation"], float)
    zc = [abs(corr[i, j]) for i in zi for j in ki if np.isfinite(corr[i, j])]
    return {
        "zone_rel_std": [float(sd[i] / ZONE[q]) for q, i in enumerate(zi)],
        "zone_error": [float((v[i] - ZONE[q]) / ZONE[q]) for q, i in enumerate(zi)],
        "spring_rel_std_median": float(np.nanmedian(sd[ki] / np.abs(v[ki]))),
        "max_zone_spring_correlation": float(max(zc)) if zc else None,
        "converged": bool(r["converged"]),
        "at_bound": list(r["at_bound"]),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--seeds", type=int, default=5)
    a = ap.parse_args(argv)
    rows = []
    for layout in ("away", "at_joint", "both"):
        for sensors in ("joint", "away"):  # "away" holds the joint's sensors too ("all" = "away")
            runs = []
            for seed in range(1, a.seeds + 1):
                try:
                    runs.append(one(layout, sensors, seed))
                except fj.FlexjointError as e:  # a layout that cannot determine the model is a result
                    runs.append({"error": f"{type(e).__name__}: {e}"})
            ok = [x for x in runs if "error" not in x]
            med = (lambda xs: float(statistics.median(xs)) if xs else None)
            rows.append({
                "loads": layout, "sensors": sensors, "runs": len(runs), "failed": len(runs) - len(ok),
                "zone_rel_std_median": med([s for x in ok for s in x["zone_rel_std"] if np.isfinite(s)]),
                "zone_abs_error_median": med([abs(e) for x in ok for e in x["zone_error"]]),
                "spring_rel_std_median": med([x["spring_rel_std_median"] for x in ok]),
                "max_zone_spring_correlation_median": med([x["max_zone_spring_correlation"] for x in ok
                                                           if x["max_zone_spring_correlation"] is not None]),
                "converged": sum(x["converged"] for x in ok),
                "errors": sorted({x["error"] for x in runs if "error" in x}),
            })
            print(json.dumps(rows[-1]))
    Path(a.out).write_text(json.dumps({"zone_m": ZONE, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
