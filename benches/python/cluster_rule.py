"""The cluster rule with and without the non-nested tests (docs/diagnosis.md): the detectable
truths of a ``design_discrimination.py`` results file (the engineer's layouts), diagnosed with the
fixed chi2 rule alone (``chi2``), with Vuong's test at 0.05 (``vuong``: ``cluster_alpha``) and
with Cox's bootstrap test at 0.05 (``cox``: ``cluster_bootstrap``).

    python benches/python/cluster_rule.py results.jsonl rule.jsonl [chi2 vuong cox]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import flexjoint as fj

sys.path.insert(0, str(Path(__file__).resolve().parent))
import design_discrimination as dd

RULES = {"chi2": {}, "vuong": {"cluster_alpha": 0.05}, "cox": {"cluster_bootstrap": 0.05}}


def main(argv: list[str]) -> int:
    src, dst, *rules = argv
    rules = rules or list(RULES)
    rows = [json.loads(x) for x in Path(src).read_text().splitlines() if x.strip()]
    done = []
    with open(dst, "w", encoding="utf-8") as out:
        for r in rows:
            if (r["engineer"]["noncentrality"] or 0) < dd.DETECTABLE:
                continue
            case = dd.gen.draw(r["seed"], rig="any", effect=r["effect"])
            eng = [{"node": n, "dof": d} for n, d in case.layout["gauges"] + case.layout["inclinometers"]]
            truth = dd._with_set(case.truth_model, "layout", eng)
            meas = fj.simulate(truth, "layout", noise=dd.NOISE, floor=dd.FLOOR, reference=False, seed=1000 + r["seed"])
            rec = {"seed": r["seed"], "effect": r["effect"], "want": dd.FAMILY[r["effect"]]}
            for a in rules:
                v = fj.diagnose(case.nominal, meas, draws=500, seed=1000 + r["seed"], **RULES[a])["verdict"]
                rec[a] = {"effect": v["effect"], "cluster": v["cluster"]}
            out.write(json.dumps(rec) + "\n")
            done.append(rec)
    for a in rules:
        top1 = sum(x["want"] == x[a]["effect"] for x in done)
        inc = sum(x["want"] == x[a]["effect"] or x["want"] in x[a]["cluster"] for x in done)
        sizes = sorted(len(x[a]["cluster"]) for x in done)
        print(f"{a}: n {len(done)}, top-1 {top1}, in-cluster {inc}, "
              f"median cluster {sizes[len(sizes) // 2] if sizes else None}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
