"""The diagnosis on realistic rig layouts (issue 22; docs/estimator.md, "The diagnosis on such
baselines"): false alarms on clean redraws, and the verdict on redraws with one effect of the
generator (kept where the nominal model's best chi2 on the noise-free readings, the
noncentrality, is at least 30).

    python benches/python/realistic_diagnosis.py false-alarms --seeds 3000 4000
    python benches/python/realistic_diagnosis.py effects --seeds 4000 4040 [--draws 500]

Prints one JSON line per redraw and a summary line."""

import argparse
import collections
import importlib.util
import json
import math
import sys
from pathlib import Path

import flexjoint as fj

_GEN = Path(__file__).resolve().parents[2] / "tests" / "python" / "realistic" / "generate.py"
_spec = importlib.util.spec_from_file_location("realistic_generate", _GEN)
gen = importlib.util.module_from_spec(_spec)
sys.modules["realistic_generate"] = gen
_spec.loader.exec_module(gen)

# The generator's effect names and the library family each one is.
FAMILY = {"modulus": "member_stiffness_error", "support": "support_flexibility", "load_scale": "load_scale",
          "gauge_bias": "sensor_bias"}


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    p = k / n
    den = 1 + z * z / n
    c = (p + z * z / (2 * n)) / den
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    # At k = 0 or n the bound is 0 or 1 up to round-off.
    return max(0.0, c - h), min(1.0, c + h)


def false_alarms(lo: int, hi: int, draws: int | None) -> None:
    kw = {} if draws is None else {"draws": draws}
    gaps, errors, n = 0, 0, 0
    for s in range(lo, hi):
        c = gen.draw(s, rig="any")
        try:
            rep = fj.diagnose(c.nominal, c.readings, **kw)
        except fj.FlexjointError as e:
            errors += 1
            print(json.dumps({"seed": s, "error": type(e).__name__}), flush=True)
            continue
        n += 1
        gaps += bool(rep["gap_detected"])
        print(json.dumps({"seed": s, "gap": rep["gap_detected"], "p": rep["p_value"],
                          "screening_p": rep["screening_p_value"]}), flush=True)
    low, high = wilson(gaps, n)
    print(json.dumps({"redraws": n, "gaps": gaps, "rate": gaps / n, "wilson95": [low, high], "errors": errors}))


def effects(lo: int, hi: int, draws: int | None) -> None:
    kw = {} if draws is None else {"draws": draws}
    res = collections.defaultdict(lambda: [0, 0, 0, 0])
    for effect, family in FAMILY.items():
        for s in range(lo, hi):
            c = gen.draw(s, rig="any", effect=effect)
            exact = fj.Measurements([r[:4] + (float(e),) + r[5:] for r, e in zip(c.readings.rows, c.readings.exact)],
                                    c.readings.V_m, c.readings.exact)
            try:
                nc = fj.identify(c.nominal, exact)["chi2"]
            except fj.FlexjointError:
                continue
            if nc < 30:
                continue
            try:
                rep = fj.diagnose(c.nominal, c.readings, **kw)
            except fj.FlexjointError as e:
                res[effect][3] += 1
                print(json.dumps({"effect": effect, "seed": s, "error": type(e).__name__}), flush=True)
                continue
            v = rep["verdict"]
            cluster = [m.get("effect") if isinstance(m, dict) else str(m).split(" ")[0] for m in v.get("cluster", [])]
            top1 = v.get("effect") == family
            r = res[effect]
            r[0] += 1
            r[1] += top1
            r[2] += top1 or family in cluster
            # The family the likelihood ratio alone would have adopted, where the posterior odds
            # of two causes this test cannot tell apart decided instead (src/diagnose/odds.rs).
            over = next((r["odds_over"] for r in rep["refits"] if r.get("odds_over")), None)
            print(json.dumps({"effect": effect, "seed": s, "noncentrality": nc, "verdict": v.get("effect"),
                              "status": v.get("status"), "cluster": cluster, "odds_over": over}), flush=True)
    total = [sum(r[i] for r in res.values()) for i in range(4)]
    for effect, (n, t, i, e) in list(res.items()) + [("all", total)]:
        print(json.dumps({"effect": effect, "kept": n, "top1": t / max(n, 1), "in_cluster": i / max(n, 1),
                          "errors": e}))


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=["false-alarms", "effects"])
    ap.add_argument("--seeds", type=int, nargs=2, default=(3000, 4000))
    ap.add_argument("--draws", type=int, default=None, help="Monte Carlo draws (default: the diagnosis' own)")
    a = ap.parse_args()
    (false_alarms if a.what == "false-alarms" else effects)(a.seeds[0], a.seeds[1], a.draws)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
