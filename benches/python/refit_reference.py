"""The diagnosis' exact refit against the independent SciPy fit of (ln k, θ) on the realistic
generator's load-scale truths (docs/diagnosis.md, step 5; the test
tests/python/realistic/test_refit_reference.py runs seeds 0-3 of this):

    python benches/python/refit_reference.py --seeds 0 12

Prints one JSON line per seed: the refit's chi2, converged and iterations, and the reference's."""

import argparse
import importlib.util
import json
from pathlib import Path

import flexjoint as fj

_TEST = Path(__file__).resolve().parents[2] / "tests" / "python" / "realistic" / "test_refit_reference.py"
_spec = importlib.util.spec_from_file_location("refit_reference_test", _TEST)
ref_test = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ref_test)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", nargs=2, type=int, default=[0, 12])
    a = ap.parse_args()
    for seed in range(*a.seeds):
        case = ref_test.gen.draw(seed, rig="any", effect="load_scale")
        rep = fj.diagnose(case.nominal, case.readings, families=["load_scale"], loo=False, draws=200, separators=0)
        recs = [r for r in rep["refits"] if r["effect"] == "load_scale" and r["status"] == "ok"]
        if not recs:
            print(json.dumps({"seed": seed, "gap": rep["gap_detected"], "refit": None}), flush=True)
            continue
        print(json.dumps({"seed": seed, "refit": min(r["chi2"] for r in recs),
                          "converged": [r["converged"] for r in recs], "iterations": [r["iterations"] for r in recs],
                          "reference": ref_test._reference(case, starts=3, seed=seed)}), flush=True)


if __name__ == "__main__":
    main()
