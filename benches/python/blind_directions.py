"""The full joint with blind compliance directions against a convex reference (docs/joint-models.md,
"Blind directions near the cone's edge"): the tee of tests/python/test_joint_models.py loaded at
one interface only (node 31; 21 of the 78 compliance entries unseen) with a chord joint J2. Per
noise redraw (1 %, floors 1e-7), ``fj.identify(..., refuse_undetermined=False)`` fits both joints;
with J2 held at the springs that fit found, chi2 is convex in the full joint's compliance C_f, and
its minimum over C >= 1e-6 (scaled units) by SCS (``_convex_reference``: the affine map from
forward solves; SCS's value checked by a forward solve at its compliance) is the reference:

* ``both_above``: the two-joint fit's chi2 minus that minimum (>= 0 up to SCS's accuracy; above 0
  the fit's C_f is short of the best compliance for its own J2: the creep);
* ``held_above``: the fit of C_f alone, J2 held there, minus the minimum (the pytest case, seed
  102, at 300 iterations).

One JSON line per redraw, then a summary:

    python benches/python/blind_directions.py --seeds 100 140 [--max-iterations 300] > out.jsonl

The summary counts redraws more than 0.01 above the reference, certified ones among them,
iterations, the blind-direction moves the notes count and the wall time of flexjoint's fits (the
reference's is not timed)."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import flexjoint as fj
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "tests", "python"))
from test_joint_models import _convex_reference, _tee_loaded


def _models():
    """The tee loaded at node 31 with J2, and a function holding J2 at given springs."""
    d = json.loads(_tee_loaded(second_joint=True).to_json())
    d["load_cases"] = [c for c in d["load_cases"] if c["loads"][0]["node"] == 31]

    def held(k2):
        e = json.loads(json.dumps(d))
        e["joints"][1].update(parameters=[float(v) for v in k2], known=True)
        return fj.Model.from_json(json.dumps(e))

    return fj.Model.from_json(json.dumps(d)), held


def _moves(notes) -> int:
    """The number of blind-direction moves a fit's note reports (0 without the note)."""
    for n in notes:
        if "was moved" in n:
            words = n.split()
            for i, w in enumerate(words):
                if w.startswith("time") and i > 0 and words[i - 1].isdigit():
                    return int(words[i - 1])
            return 1
    return 0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", nargs=2, type=int, default=[100, 140], metavar=("FIRST", "END"))
    ap.add_argument("--max-iterations", type=int, default=None, help="the driver's limit (default: its own)")
    args = ap.parse_args()
    model, held = _models()
    kw = {} if args.max_iterations is None else {"max_iterations": args.max_iterations}
    rows = []
    for seed in range(*args.seeds):
        meas = fj.simulate(model, "far", noise=0.01, floor=(1e-7, 1e-7), seed=seed)
        t = time.perf_counter()
        both = fj.identify(model, meas, refuse_undetermined=False, **kw)
        t_both = time.perf_counter() - t
        fixed = held([v for n, v in zip(both["names"], both["values"]) if n.startswith("J2.")])
        t = time.perf_counter()
        alone = fj.identify(fixed, meas, refuse_undetermined=False, **kw)
        t_alone = time.perf_counter() - t
        value, _, _, verified = _convex_reference(fixed, meas, solver="SCS", floor=1e-6)
        good = verified is not None and abs(verified - value) < 1e-6 * value
        row = {"seed": seed, "reference": value, "reference_forward": verified, "reference_verified": good}
        for tag, r, sec in (("both", both, t_both), ("held", alone, t_alone)):
            row.update({f"{tag}_chi2": r["chi2"], f"{tag}_above": r["chi2"] - verified if good else None,
                        f"{tag}_converged": r["converged"], f"{tag}_iterations": r["iterations"],
                        f"{tag}_moves": _moves(r["notes"]), f"{tag}_seconds": sec})
        rows.append(row)
        print(json.dumps(row), flush=True)
    summary = {"redraws": len(rows), "reference_verified": sum(r["reference_verified"] for r in rows)}
    for tag in ("both", "held"):
        above = np.array([r[f"{tag}_above"] for r in rows if r["reference_verified"]])
        summary[tag] = {
            "above_by_more_than_0.01": int(np.sum(above > 0.01)),
            "max_above": float(above.max()) if len(above) else None,
            "min_above": float(above.min()) if len(above) else None,
            "converged": sum(r[f"{tag}_converged"] for r in rows),
            "certified_but_above_0.01": sum(r[f"{tag}_converged"] and (r[f"{tag}_above"] or 0) > 0.01 for r in rows),
            "median_iterations": float(np.median([r[f"{tag}_iterations"] for r in rows])),
            "with_moves": sum(r[f"{tag}_moves"] > 0 for r in rows),
            "seconds": sum(r[f"{tag}_seconds"] for r in rows),
        }
    print(json.dumps({"summary": summary}))


if __name__ == "__main__":
    main()
