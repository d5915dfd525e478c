"""Many joints (issue 22): the car with every welded node a flexible joint (`fj.with_joints`), a
realistic rig layout (tests/python/realistic), truths drawn from the prior, MAP fit with prior
factor F. Prints one line per fit and a JSON summary: redraws, certified fits, stop reasons,
coverage of the 95 % posterior intervals of ln k, seconds per fit.

    python benches/python/many_joints.py [--layouts 10] [--redraws 10] [--factor 2] [--seed 11]

Layouts are `draw(2000 + i, rig="any")`; truths come from numpy's default_rng(seed), the noise
of redraw j on layout i from simulate's seed 7000 + 100 i + j."""

import argparse
import importlib.util
import json
import sys
import time
from pathlib import Path

import flexjoint as fj
import numpy as np

_GEN = Path(__file__).resolve().parents[2] / "tests" / "python" / "realistic" / "generate.py"
_spec = importlib.util.spec_from_file_location("realistic_generate", _GEN)
gen = importlib.util.module_from_spec(_spec)
sys.modules["realistic_generate"] = gen
_spec.loader.exec_module(gen)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--layouts", type=int, default=10)
    ap.add_argument("--redraws", type=int, default=10)
    ap.add_argument("--factor", type=float, default=2.0)
    ap.add_argument("--seed", type=int, default=11)
    a = ap.parse_args()
    F = a.factor
    rng = np.random.default_rng(a.seed)
    hits, times, reasons, certified, n = [], [], {}, 0, 0
    for layout in range(a.layouts):
        case = gen.draw(2000 + layout, rig="any")
        model = fj.with_joints(case.nominal)
        k_nom = [np.asarray(v, float) for v in model.nominal_parameters()]
        sensors = model.sensor_set("rig")
        for i in range(a.redraws):
            k = [v * np.exp(rng.normal(0.0, np.log(F), v.size)) for v in k_nom]
            meas = fj.simulate(model, sensors, parameters=k, noise=0.01, floor=(1e-5, 1e-5),
                               seed=7000 + 100 * layout + i, reference=False)
            t0 = time.perf_counter()
            r = fj.identify(model, meas, prior={"factor": F})
            times.append(time.perf_counter() - t0)
            n += 1
            certified += bool(r["converged"])
            reasons[r["stop_reason"]] = reasons.get(r["stop_reason"], 0) + 1
            truth = np.concatenate(k)
            sd = np.asarray(r["std"], dtype=float) / np.asarray(r["values"])
            hits.extend(np.abs(np.log(r["values"]) - np.log(truth)) <= 1.96 * sd)
            print(f"layout {layout} redraw {i}: {len(meas.rows)} readings, {truth.size} springs, "
                  f"{times[-1]:.2f} s, {r['stop_reason']}, coverage so far {np.mean(hits):.4f}", flush=True)
    print(json.dumps({"redraws": n, "certified": certified, "stop_reasons": reasons, "intervals": len(hits),
                      "coverage": float(np.mean(hits)), "mean_s": float(np.mean(times)),
                      "median_s": float(np.median(times))}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
