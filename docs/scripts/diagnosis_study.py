"""Monte Carlo study of the diagnosis on blind truths (numbers for docs/diagnosis.md).

Run: python docs/scripts/diagnosis_study.py [--reps N] [--out docs/diagnosis_study.json]
Setup: the bundled cube, 'away' sensors (30 DOF), 20 load cases, 5% noise with the
reference-point scheme, diagnosis with alpha = 0.05 and 1000 Monte Carlo draws."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests" / "python"))
import blind
import flexjoint as fj
from flexjoint.diagnose import FAMILIES


def wilson(k: int, n: int, z: float = 1.959964) -> tuple[float, float, float]:
    if n == 0:
        return (float("nan"),) * 3
    p = k / n
    den = 1 + z * z / n
    c = (p + z * z / (2 * n)) / den
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return p, max(0.0, c - h), min(1.0, c + h)


def oracle_chi2(nominal, truth, meas):
    """chi2 of the joint fit with the true model (the hidden effect known exactly)."""
    if truth.cls in ("sensor_gain", "sensor_bias"):
        exact_rows = []
        labels = nominal.sensor_set("away")
        nl = len(labels)
        chan = truth.sensor_map["channel"]
        idx = [i for i in range(len(meas.rows)) if labels[i % nl] == chan]
        bias = truth.magnitude * np.sqrt(np.mean([meas.V_m[i, i] for i in idx]))
        for i, r in enumerate(meas.rows):
            v = r[4]
            if labels[i % nl] == chan:
                v -= truth.magnitude * meas.exact[i] if truth.cls == "sensor_gain" else bias
            exact_rows.append(r[:4] + (v, r[5]))
        return fj.identify(nominal, fj.Measurements(exact_rows, meas.V_m))["chi2"]
    rows = []
    labels = nominal.sensor_set("away")
    nl = len(labels)
    for i, r in enumerate(meas.rows):
        node, branch, dof = labels[i % nl]
        if truth.cls == "detailed_joint" and branch is not None:
            node, branch = truth.sensor_map[branch], None
        elif truth.sensor_map.get("hidden_joint_node") == node and dof.startswith("r"):
            branch = truth.sensor_map["first_branch"]
        rows.append((r[0], node, branch, dof, r[4], r[5]))
    try:
        return fj.identify(truth.model, fj.Measurements(rows, meas.V_m))["chi2"]
    except fj.FlexjointError:
        return float("nan")


def run(reps: int, seed: int = 2026, draws: int = 1000):
    nominal = fj.example("cube")
    rng = np.random.default_rng(seed)
    records = []
    t0 = time.time()
    plan = [("none", 1.0)] * (4 * reps) + [(c, 1.0) for c in blind.CLASSES[1:] for _ in range(reps)]
    # power: member stiffness error and load scale at scaled magnitudes
    for scale in (0.1, 0.25, 0.5):
        plan += [("member_stiffness_error", scale)] * reps + [("load_scale", scale)] * reps
    for cls, scale in plan:
        truth = blind.make_truth(nominal, cls, rng, scale=scale)
        meas = blind.measure(nominal, truth, int(rng.integers(1 << 30)))
        rep = fj.diagnose(nominal, meas, draws=draws, seed=int(rng.integers(1 << 30)))
        out = blind.outcome(truth, rep)
        k_true = np.full(9, 1e4)
        kb = np.array([v[0] for v in rep["joint_parameters"].values()])
        sb = np.array([v[1] for v in rep["joint_parameters"].values()])
        ka = np.array([v[0] for v in rep["joint_parameters_after"].values()])
        sa = np.array([v[1] for v in rep["joint_parameters_after"].values()])
        steps = rep["shrinkage"]["steps"]
        rec = {
            "cls": cls, "scale": scale, "magnitude": truth.magnitude, "location": truth.location,
            "gap": rep["gap_detected"], "verdict": rep["verdict"]["effect"], "cluster": rep["verdict"]["cluster"],
            "verdict_location": rep["verdict"].get("location"), **out,
            "chi2": rep["chi2"], "chi2_final": rep["shrinkage"]["chi2_final"], "dof": rep["dof"],
            "loo_before": steps[0]["loo_before"]["normalized"] if steps and steps[0]["loo_before"] else None,
            "loo_after": steps[-1]["loo_after"]["normalized"] if steps and steps[-1]["loo_after"] else None,
            "cover_before": float(np.mean(np.abs(kb - k_true) <= 1.959964 * sb)),
            "cover_after": float(np.mean(np.abs(ka - k_true) <= 1.959964 * sa)),
        }
        if cls != "none" and scale == 1.0 and rep["gap_detected"]:
            rec["chi2_oracle"] = oracle_chi2(nominal, truth, meas)
        records.append(rec)
    for _ in range(reps):
        first, second = blind.make_two(nominal, rng)
        meas = blind.measure(nominal, second, int(rng.integers(1 << 30)))
        rep = fj.diagnose(nominal, meas, draws=draws, seed=int(rng.integers(1 << 30)))
        adopted = " | ".join(rep["verdict"]["adopted"])
        records.append({"cls": "two", "scale": 1.0, "pair": [first.cls, second.cls],
                        "locations": [first.location, second.location], "gap": rep["gap_detected"],
                        "found_first": first.location in adopted, "found_second": second.location in adopted,
                        "adopted": rep["verdict"]["adopted"], "accepted": rep["shrinkage"]["accepted"]})
    return records, time.time() - t0


def summarize(records, seconds):
    lines = []
    none = [r for r in records if r["cls"] == "none"]
    k = sum(r["gap"] for r in none)
    p, lo, hi = wilson(k, len(none))
    lines.append(f"False alarms with no hidden effect: {k}/{len(none)} = {p:.3f} (95% CI {lo:.3f}-{hi:.3f}); "
                 "nominal level 0.05.")
    lines.append("\n| effect | magnitude scale | detected | rate (95% CI) |\n|---|---|---|---|")
    for cls in ("member_stiffness_error", "load_scale"):
        for scale in (0.1, 0.25, 0.5, 1.0):
            rs = [r for r in records if r["cls"] == cls and r["scale"] == scale]
            k = sum(r["gap"] for r in rs)
            p, lo, hi = wilson(k, len(rs))
            mags = [abs(r["magnitude"]) for r in rs]
            lines.append(f"| {cls} | x{scale} (|d| {min(mags):.3f}-{max(mags):.3f}) | {k}/{len(rs)} | "
                         f"{p:.2f} ({lo:.2f}-{hi:.2f}) |")
    main = [r for r in records if r["scale"] == 1.0 and r["cls"] != "two"]
    cats = ["none", "unidentified"] + list(FAMILIES)
    lines.append("\nConfusion matrix (rows: hidden truth; columns: verdict; 'in cluster' counts verdicts whose "
                 "cluster contains the truth but whose top effect is another):\n")
    head = "| truth \\ verdict | " + " | ".join(c.replace("_", " ") for c in cats) + " | in cluster | other |"
    lines += [head, "|" + "---|" * (len(cats) + 3)]
    for cls in blind.CLASSES:
        rs = [r for r in main if r["cls"] == cls]
        row = [sum(r["verdict"] == c for r in rs) for c in cats]
        inc = sum((not r["top1"]) and r["in_cluster"] and r["verdict"] != "unidentified" for r in rs)
        other = len(rs) - sum(row)
        lines.append(f"| {cls} | " + " | ".join(map(str, row)) + f" | {inc} | {other} |")
    eff = [r for r in main if r["cls"] not in ("none",)]
    for key, label in (("top1", "top-1 accuracy"), ("in_cluster", "in-cluster accuracy"), ("located", "localization accuracy")):
        k = sum(r[key] for r in eff)
        p, lo, hi = wilson(k, len(eff))
        lines.append(f"\n{label} over hidden effects (incl. the detailed joint): {k}/{len(eff)} = {p:.2f} "
                     f"(95% CI {lo:.2f}-{hi:.2f}); chance for top-1 is about 1/11.")
    fr = [(r["chi2"] - r["chi2_final"]) / (r["chi2"] - r["chi2_oracle"]) for r in eff
          if r.get("chi2_oracle") is not None and np.isfinite(r["chi2_oracle"]) and r["chi2"] - r["chi2_oracle"] > 0]
    if fr:
        fr = np.clip(fr, -1, 2)
        lines.append(f"\nFraction of the gap closed versus an oracle that knows the true model "
                     f"((chi2_0 - chi2_adapted) / (chi2_0 - chi2_oracle)), detected cases: median {np.median(fr):.2f}, "
                     f"quartiles {np.quantile(fr, 0.25):.2f}-{np.quantile(fr, 0.75):.2f}, n = {len(fr)}.")
    loo = [(r["loo_before"], r["loo_after"]) for r in eff if r["loo_before"] is not None and r["loo_after"] is not None]
    if loo:
        b, a = np.array(loo).T
        k = int(np.sum(a < b))
        p, lo, hi = wilson(k, len(loo))
        lines.append(f"\nHeld-out (leave-one-load-case-out) normalized prediction error, adapted cases: median "
                     f"{np.median(b):.2f} before, {np.median(a):.2f} after; smaller after in {k}/{len(loo)} = {p:.2f} "
                     f"({lo:.2f}-{hi:.2f}).")
    keep = [r for r in main if r["cls"] not in ("joint_coupling", "detailed_joint")]
    for when in ("before", "after"):
        c = np.array([r[f"cover_{when}"] for r in keep])
        k = round(float(c.sum()) * 9)
        p, lo, hi = wilson(k, 9 * len(c))
        lines.append(f"\nCoverage of the joint springs' 95% intervals {when} adaptation (truths whose joint is "
                     f"the nominal one, 9 springs each): {p:.3f} ({lo:.3f}-{hi:.3f}), n = {9 * len(c)}.")
    two = [r for r in records if r["cls"] == "two"]
    if two:
        kb = sum(r["found_first"] and r["found_second"] for r in two)
        ko = sum(r["found_first"] or r["found_second"] for r in two)
        ka = sum(r["accepted"] for r in two)
        p, lo, hi = wilson(kb, len(two))
        p1, lo1, hi1 = wilson(ko, len(two))
        lines.append(f"\nTwo hidden effects (pairs of different classes among {', '.join(blind.PAIRABLE)}): both "
                     f"locations among the adopted effects in {kb}/{len(two)} = {p:.2f} ({lo:.2f}-{hi:.2f}); at least "
                     f"one in {ko}/{len(two)} = {p1:.2f} ({lo1:.2f}-{hi1:.2f}); final fit accepted in {ka}/{len(two)}.")
    lines.append(f"\n(Study run time {seconds:.0f} s.)")
    return "\n".join(lines)


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=20)
    ap.add_argument("--out", default="docs/diagnosis_study.json")
    a = ap.parse_args()
    recs, secs = run(a.reps)
    Path(a.out).write_text(json.dumps(recs, indent=0))
    print(summarize(recs, secs))
