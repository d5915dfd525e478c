"""Identification on realistic rig layouts of the car (issue 22): time per call of fj.identify
(default, and without restarts) beside SciPy's least_squares (trf, in ln k, the reference fit of
tests/python/realistic), on the same redraws, in one run.

    python benches/python/realistic_identify.py [--seeds N] [--scipy]

Prints one JSON line per estimator: mean and median milliseconds per call over the redraws
whose design identify accepts. Run with an older flexjoint installed to time the previous
release on the same data (the options it does not know are skipped)."""

import argparse
import importlib.util
import json
import statistics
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


def best_of(f, repeat=3):
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=40)
    ap.add_argument("--scipy", action="store_true", help="also time the SciPy reference (slow)")
    a = ap.parse_args()
    cases = [gen.draw(s, rig="any") for s in range(a.seeds)]
    runs = {"flexjoint identify (default)": {}, "flexjoint identify, restarts=0": {"restarts": 0}}
    for name, kw in runs.items():
        times = []
        for c in cases:
            try:
                fj.identify(c.nominal, c.readings, **kw)
            except TypeError:
                times = None  # an older release without this option
                break
            except fj.IdentifiabilityError:
                continue
            times.append(best_of(lambda c=c, kw=kw: fj.identify(c.nominal, c.readings, **kw)))
        if times:
            print(json.dumps({"estimator": name, "flexjoint": str(Path(fj.__file__).parent), "calls": len(times),
                              "mean_ms": 1e3 * statistics.mean(times), "median_ms": 1e3 * statistics.median(times)}))
    if a.scipy:
        for starts, label in ((0, "SciPy least_squares trf, nominal start"), (8, "SciPy, nominal + 8 starts")):
            times = [best_of(lambda c=c, n=starts: gen.ml_fit(c, starts=n), repeat=1) for c in cases[:10]]
            print(json.dumps({"estimator": label, "calls": len(times), "mean_ms": 1e3 * float(np.mean(times)),
                              "median_ms": 1e3 * float(np.median(times))}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
