"""The discriminating design against the engineer's layout (issue 23's study; docs/design.md).

For each seed and effect, the independent realistic generator (tests/python/realistic, written
without reading src/design or src/diagnose) draws a rig test of the car with one unmodelled
effect. Two layouts of the same budget (the engineer's gauges and inclinometers, the rig's load
cases) are simulated on the generator's truth model with the same noise model, and diagnosed:

* ``engineer``: the generator's own channels;
* ``designed``: ``fj.design(nominal, gauges, inclinometers, cases, goal="both")`` on the rig's
  nominal model (the channels chosen; the rig's cases are all the candidate cases there are).

Scored on effects detectable under the layout (noncentrality, the nominal model's best chi2 on
the noise-free readings, >= 30): top-1 (the verdict names the effect's family) and in-cluster.

    python benches/python/design_discrimination.py --seeds 12 --out results.jsonl
    python benches/python/design_discrimination.py --summary results.jsonl
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import time
from pathlib import Path

import flexjoint as fj

HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location(
    "realistic_generate_dd", HERE.parent.parent / "tests" / "python" / "realistic" / "generate.py")
gen = importlib.util.module_from_spec(_spec)
sys.modules["realistic_generate_dd"] = gen
_spec.loader.exec_module(gen)

FAMILY = {"modulus": "member_stiffness_error", "support": "support_flexibility", "load_scale": "load_scale"}
NOISE, FLOOR = 0.01, (1e-5, 1e-5)
DETECTABLE = 30.0


def _with_set(model: fj.Model, name: str, channels: list[dict]) -> fj.Model:
    d = json.loads(model.to_json())
    d.setdefault("sensors", {})[name] = channels
    return fj.Model.from_json(json.dumps(d))


def _arm(case, channels: list[dict], seed: int) -> dict:
    truth = _with_set(case.truth_model, "layout", channels)
    meas = fj.simulate(truth, "layout", noise=NOISE, floor=FLOOR, reference=False, seed=seed)
    exact_rows = [(r[0], r[1], r[2], r[3], float(x), r[5]) for r, x in zip(meas.rows, meas.exact, strict=True)]
    try:
        nc = fj.identify(case.nominal, fj.Measurements(exact_rows, None))["chi2"]
    except fj.FlexjointError as e:  # a layout that cannot determine the springs
        nc = None
        print(f"  noncentrality not computed: {type(e).__name__}: {e}", file=sys.stderr)
    t = time.time()
    rep = fj.diagnose(case.nominal, meas, draws=500, seed=seed)
    v = rep["verdict"]
    want = FAMILY[case.effect]
    # The family the likelihood ratio alone would have adopted, where the posterior odds of two
    # causes this test cannot tell apart decided instead (src/diagnose/odds.rs).
    over = next((r["odds_over"] for r in rep["refits"] if r.get("odds_over")), None)
    return {"noncentrality": nc, "gap": rep["gap_detected"], "verdict": v["effect"], "status": v["status"],
            "odds_over": over,
            "cluster": v["cluster"], "top1": v["effect"] == want,
            "in_cluster": v["effect"] == want or want in v["cluster"], "seconds": round(time.time() - t, 1),
            "readings": len(meas.rows)}


def run(seed: int, effect: str) -> dict:
    case = gen.draw(seed, rig="any", effect=effect)
    eng = [{"node": n, "dof": d} for n, d in case.layout["gauges"] + case.layout["inclinometers"]]
    n_cases = len(case.layout["cases"])
    plan = fj.design(case.nominal, len(case.layout["gauges"]), len(case.layout["inclinometers"]), n_cases,
                     goal="both", noise=NOISE, floor=FLOOR, search_budget=False)
    designed = [{k: c[k] for k in ("node", "branch", "dof") if c.get(k) is not None} for c in plan["channels"]]
    out = {"seed": seed, "effect": effect, "rig": case.rig, "budget": [len(case.layout["gauges"]),
           len(case.layout["inclinometers"]), n_cases], "effect_detail": case.effect_detail}
    for name, ch in (("engineer", eng), ("designed", designed)):
        out[name] = _arm(case, ch, 1000 + seed)
    return out


def summary(rows: list[dict]) -> None:
    for arm in ("engineer", "designed"):
        det = [r[arm] for r in rows if (r[arm]["noncentrality"] or 0) >= DETECTABLE]
        n = len(det)
        t1 = sum(x["top1"] for x in det)
        ic = sum(x["in_cluster"] for x in det)
        # Without the odds: the likelihood ratio's choice where the odds decided.
        t0 = sum((x.get("odds_over") or x["verdict"]) == FAMILY[r["effect"]]
                 for r in rows for x in [r[arm]] if (x["noncentrality"] or 0) >= DETECTABLE)
        print(f"{arm:9s} detectable {n:3d} of {len(rows)}: top-1 {t1}/{n} = {t1 / max(n, 1):.3f} "
              f"(without the odds {t0}/{n}), in-cluster {ic}/{n} = {ic / max(n, 1):.3f}")
    for eff in FAMILY:
        sub = [r for r in rows if r["effect"] == eff]
        line = []
        for arm in ("engineer", "designed"):
            det = [r[arm] for r in sub if (r[arm]["noncentrality"] or 0) >= DETECTABLE]
            line.append(f"{arm} {sum(x['top1'] for x in det)}/{len(det)}")
        print(f"  {eff:10s} " + ", ".join(line))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=12)
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--out")
    ap.add_argument("--summary")
    a = ap.parse_args(argv)
    if a.summary:
        summary([json.loads(x) for x in Path(a.summary).read_text().splitlines() if x.strip()])
        return 0
    rows = []
    for seed in range(a.first, a.first + a.seeds):
        for effect in FAMILY:
            r = run(seed, effect)
            rows.append(r)
            print(json.dumps(r), flush=True)
            if a.out:
                with open(a.out, "a", encoding="utf-8") as f:
                    f.write(json.dumps(r) + "\n")
    summary(rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
