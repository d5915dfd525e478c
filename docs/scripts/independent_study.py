"""Grade the diagnosis on the independent blind generator (tests/python/independent/).

    python tests/python/independent/generate.py --out DATA/main --set main --seed 1
    python docs/scripts/independent_study.py DATA/main --out docs/independent_main.json

The generator was written without reading the diagnosis code; the truths (truth.json) are read
here only to grade. Scores, over the cases whose truth is detectable (lam >= 30) and in the
library: top-1 (verdict.effect is the truth's family, or one of the two for two-effect truths),
in-cluster (the truth's family is verdict.effect or in verdict.cluster), localization (a node of
verdict.localized_near is a truth node, for truths that have nodes), gap closed
((chi2_initial - chi2_final) / (chi2_initial - dof)) and its ratio to an oracle's: the same
diagnosis told the truth's family (``families=[family]``), so that its exact refit adds the
right effect at the best location of that family. False alarms: gap_detected on 'none' cases.
Zero-drop adoptions: adopted steps whose exact chi2 drop is not positive (there must be none).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import flexjoint as fj
from flexjoint._files import write_json


def grade(case: dict, rep: dict) -> dict:
    fams = case.get("families") or [case["family"]]
    v = rep["verdict"]
    cluster = set(v.get("cluster") or []) | {v["effect"]}
    sh = rep["shrinkage"]
    excess = sh["chi2_initial"] - rep["dof"]
    closed = (sh["chi2_initial"] - sh["chi2_final"]) / excess if excess > 0 else None
    nodes = set(case.get("nodes") or [])
    return {
        "truth": "+".join(fams),
        "verdict": v["effect"],
        "status": v.get("status"),
        "cluster": sorted(cluster),
        "gap_detected": rep["gap_detected"],
        "top1": v["effect"] in fams,
        "in_cluster": any(f in cluster for f in fams),
        "both_found": all(any(a.startswith(f + " at") for a in v.get("adopted") or []) for f in fams),
        "localized": (bool(nodes & set(v.get("localized_near") or [])) if nodes else None),
        "gap_closed": closed,
        "adopted": v.get("adopted"),
    }


def fair_answer(case: dict, verdict: str) -> bool | None:
    """For an out-of-library truth: is the verdict one of the answers the generator's author
    states as fair in the case's note ("fair answers: ...")? None when the note states none."""
    note = " ".join(n.lower() for n in case.get("notes", []) if "fair answers:" in n.lower())
    if not note:
        return None
    fair = note.split("fair answers:", 1)[1]
    return verdict in ("unidentified", "none") and verdict in fair or (verdict in fj.EFFECT_FAMILIES and verdict in fair)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("data")
    ap.add_argument("--out", required=True)
    ap.add_argument("--draws", type=int, default=500)
    ap.add_argument("--regrade", help="re-grade the rows of an earlier study JSON (no diagnosis run)")
    a = ap.parse_args(argv)
    data = Path(a.data)
    truth = json.loads((data / "truth.json").read_text())["cases"]
    if a.regrade:
        rows = json.loads(Path(a.regrade).read_text())["cases"]
        for r in rows:
            if "out_of_library" in r["truth"] and "error" not in r:
                r["fair"] = fair_answer(truth[r["case"]], r["verdict"])
        return summarize(rows, a.out)
    rows = []
    for cid, case in sorted(truth.items()):
        model = fj.load(str(data / cid / "model.json"))
        meas = fj.read_csv(str(data / cid / "meas.csv"))
        t0 = time.perf_counter()
        try:
            rep = fj.diagnose(model, meas, draws=a.draws)
            row = grade(case, rep)
            # The family the likelihood ratio alone would have adopted, where the posterior odds
            # of two causes this test cannot tell apart decided instead (src/diagnose/odds.rs).
            row["odds_over"] = next((r["odds_over"] for r in rep["refits"] if r.get("odds_over")), None)
            if "out_of_library" in row["truth"]:
                row["fair"] = fair_answer(case, row["verdict"])
            row["zero_drop_adoptions"] = sum(s["chi2_drop"] <= 0 for s in rep["shrinkage"]["steps"])
            fams = case.get("families") or [case["family"]]
            if case.get("detectable") and len(fams) == 1 and fams[0] in fj.EFFECT_FAMILIES:
                t1 = time.perf_counter()
                oracle = grade(case, fj.diagnose(model, meas, draws=a.draws, families=fams))
                row["oracle_gap_closed"] = oracle["gap_closed"]
                row["oracle_seconds"] = time.perf_counter() - t1
        except Exception as e:  # noqa: BLE001 - a failure is a result of the study, recorded
            row = {"truth": case["family"], "error": f"{type(e).__name__}: {e}"}
        row.update(case=cid, detectable=case.get("detectable"), noncentrality=case.get("noncentrality"),
                   seconds=time.perf_counter() - t0 - row.get("oracle_seconds", 0.0))
        rows.append(row)
        print(cid, row.get("truth"), "->", row.get("verdict"), row.get("status"), row.get("cluster"),
              row.get("error", ""), file=sys.stderr)
    return summarize(rows, a.out)


def summarize(rows: list, out: str) -> int:
    lib = [r for r in rows if r.get("detectable") and "error" not in r and r["truth"] not in ("none",)
           and "out_of_library" not in r["truth"]]
    single = [r for r in lib if "+" not in r["truth"]]
    two = [r for r in lib if "+" in r["truth"]]
    loc = [r for r in single if r.get("localized") is not None]
    closed = [r["gap_closed"] for r in single if r.get("gap_closed") is not None]
    # Ratio to the oracle where the oracle closes a gap at all (it may adopt nothing: then the
    # family alone does not explain the data and the ratio is undefined, counted separately).
    ratios = [r["gap_closed"] / r["oracle_gap_closed"] for r in single
              if r.get("gap_closed") is not None and (r.get("oracle_gap_closed") or 0) > 0.05]
    clean = [r for r in rows if r["truth"] == "none" and "error" not in r]
    ool = [r for r in rows if "out_of_library" in r["truth"] and r.get("detectable") and "error" not in r]
    frac = (lambda xs, k: round(sum(bool(x[k]) for x in xs) / len(xs), 3) if xs else None)
    summary = {
        "cases": len(rows),
        "errors": sum("error" in r for r in rows),
        "detectable_single": len(single),
        "top1": frac(single, "top1"),
        "in_cluster": frac(single, "in_cluster"),
        "localization": frac(loc, "localized"),
        "median_gap_closed": round(statistics.median(closed), 3) if closed else None,
        "median_gap_closed_vs_oracle": round(statistics.median(ratios), 3) if ratios else None,
        "oracle_ratio_cases": len(ratios),
        "zero_drop_adoptions": sum(r.get("zero_drop_adoptions", 0) for r in rows),
        "two_effect_cases": len(two),
        "two_effect_in_cluster": frac(two, "in_cluster"),
        "two_effect_both_found": frac(two, "both_found"),
        "clean_cases": len(clean),
        "false_alarms": sum(r["gap_detected"] for r in clean),
        "out_of_library_detectable": len(ool),
        "out_of_library_unidentified": sum(r["verdict"] == "unidentified" for r in ool),
        # The verdict is one the generator's author states as fair for that kind (its note).
        "out_of_library_fair": sum(bool(r.get("fair")) for r in ool),
        "seconds_total": round(sum(r["seconds"] for r in rows), 1),
    }
    write_json(out, {"summary": summary, "cases": rows})
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
