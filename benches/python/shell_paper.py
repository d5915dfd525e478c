"""The joint region graded on the independent shell-paper data (tests/python/shell_paper).

    python tests/python/shell_paper/generate.py --out DATA --seed 10
    python benches/python/shell_paper.py diagnose DATA --out grade.jsonl   # fj.diagnose per case
    python benches/python/shell_paper.py summary grade.jsonl                # top-1, in-cluster, cluster size
    python benches/python/shell_paper.py full DATA CASE ...                  # the full joint's chi2/dof
    python benches/python/shell_paper.py truth DATA                          # controls' chi2 at the truth

`diagnose` takes every control case and, of the shell truths, the first seed's (one per
structure, variant and layout). A translation read at (joint node, branch b) is the joint's
centre point carried rigidly from branch b's interface (the generator's README): the uncoupled
joint has one translation, so the first branch's is kept, as the joint's (the diagnosis' full
joint of the region reads it at that branch's end again). `full` keeps every branch's
translation with its branch (a full joint reads u_far + a_b x theta_far there, the generator's
definition; `--drop-translations`: without them, as before readings could be combinations of
DOFs) and gives the whole-member (`coarse`) models the true region lengths of truth.json."""

import argparse
import csv
import json
import os
import statistics
import sys
import tempfile
import time
from collections import defaultdict

import flexjoint as fj


def _load(path: str):
    with open(path) as f:
        return json.load(f)


def _lines(path: str) -> list[dict]:
    with open(path) as f:
        return [json.loads(x) for x in f if x.strip()]


def _readings(d: str, joint_nodes: set[int], translations: str) -> fj.Measurements:
    """The case's readings; the joint's translations `first` (the first branch's, as the
    joint's), `each` (every branch's, with its branch) or `drop`."""
    with open(f"{d}/meas.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    keep, seen = [], set()
    for r in rows:
        if r["dof"].startswith("u") and int(r["node"]) in joint_nodes and translations != "each":
            if translations == "drop":
                continue
            key = (r["case"], r["node"], r["dof"])
            if r["branch"]:
                if key in seen:
                    continue
                seen.add(key)
                r = dict(r, branch="")
        keep.append(r)
    with tempfile.TemporaryDirectory() as td:
        p = os.path.join(td, "m.csv")
        with open(p, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0].keys()))
            w.writeheader()
            w.writerows(keep)
        return fj.read_csv(p)


def diagnose(root: str, out: str) -> None:
    cases = _load(f"{root}/manifest.json")["cases"]
    first = min(c["seed"] for c in cases)
    done = {r["case"] for r in _lines(out)} if os.path.exists(out) else set()
    with open(out, "a") as f:
        for c in cases:
            if c["case"] in done or ("control" not in c["case"] and c["seed"] != first):
                continue
            d = f"{root}/{c['case']}"
            model = fj.load(f"{d}/model.json")
            joints = {j["node"] for j in json.loads(model.info_json())["joints"]}
            rec = {k: c.get(k) for k in ("case", "expected", "primary", "equivalent", "layout")}
            t = time.time()
            try:
                rep = fj.diagnose(model, _readings(d, joints, "first"), seed=1)
                v = rep["verdict"]
                steps = rep["shrinkage"]["steps"]
                rec.update(effect=v["effect"], status=v["status"], location=v.get("location"),
                           variant=v.get("variant"), cluster=v["cluster"], share=v.get("share"),
                           chi2=rep["chi2"], dof=rep["dof"], chi2_after=steps[0]["chi2_after"] if steps else None)
            except fj.FlexjointError as e:
                rec["error"] = f"{type(e).__name__}: {e}"
            rec["seconds"] = round(time.time() - t, 1)
            f.write(json.dumps(rec) + "\n")
            f.flush()
            print(rec["case"], rec.get("effect"), rec.get("status"), rec.get("cluster"), rec.get("error", ""), flush=True)


def summary(path: str) -> None:
    def fam(label: str) -> str:
        return label.split("@")[0]

    groups = defaultdict(list)
    for r in _lines(path):
        if "error" in r:
            groups["errors"].append((False, False, 0, r))
            continue
        want = {fam(e) for e in r["expected"]} | {fam(e) for e in r.get("equivalent") or []}
        if r["primary"] == "none":
            top1 = inside = r["effect"] == "none"
        else:
            top1 = r["effect"] in want
            inside = top1 or bool(want & set(r["cluster"]))
        layout = "rig" if (r.get("layout") or r["case"].split("-")[1]) == "rig" else "paper"
        groups[(fam(r["primary"]), layout)].append((top1, inside, len(r["cluster"]), r))
    for key, v in sorted(groups.items(), key=str):
        n = len(v)
        print(f"{key}: n {n}, top-1 {sum(x[0] for x in v) / n:.2f}, in-cluster {sum(x[1] for x in v) / n:.2f}, "
              f"median cluster size {statistics.median(x[2] for x in v)}")
        for x in v:
            if not x[1]:
                r = x[3]
                print(f"    missed {r['case']}: {r.get('effect')} {r.get('status')} {r.get('cluster')} {r.get('error', '')}")


def full(root: str, cases: list[str], drop_translations: bool, report_undetermined: bool = False) -> None:
    for case in cases:
        d = f"{root}/{case}"
        model = fj.load(f"{d}/model.json")
        truth = _load(f"{d}/truth.json")
        meas = _readings(d, {truth["geometry"]["joint_node"]}, "drop" if drop_translations else "each")
        lengths = [b["region_length"] for b in truth["geometry"]["branches"]] if truth["variant"] == "coarse" else None
        try:
            res = fj.identify(fj.with_joint_model(model, "full", region_length=lengths), meas,
                              refuse_undetermined=not report_undetermined)
            print(f"{case}: chi2 {res['chi2']:.1f} on {res['dof']} dof, chi2/dof {res['chi2'] / res['dof']:.3f}, "
                  f"converged {res['converged']}, {len(res['not_determined'])} not determined")
        except fj.FlexjointError as e:
            print(f"{case}: {type(e).__name__}: {str(e)[:160]}")


def _chi2_at(pred: dict, path: str) -> tuple[float, int]:
    """chi2 of the readings file `path` against the responses `pred` (by case, node, branch, dof)."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    total = 0.0
    for r in rows:
        key = (r["case"], r["node"], r["branch"], r["dof"])
        # the uncoupled joint has one translation: a branch-labelled one is the joint's
        y = pred[key] if key in pred else pred[(r["case"], r["node"], "", r["dof"])]
        total += ((float(r["value"]) - y) / float(r["sigma"])) ** 2
    return total, len(rows)


def truth(root: str) -> None:
    """For each `control-none` case (the truth is the beam model with other springs, listed in
    truth.json): chi2 of meas.csv at the true springs (a forward solve, every reading) and its
    p-value on n readings, beside the noise-free misfit. A diagnosis alarm on such a case is a
    false alarm; one whose noise draw has a small p here is an alarm the data themselves raise."""
    import io

    from scipy import stats

    for c in _load(f"{root}/manifest.json")["cases"]:
        if not c["case"].split("/")[-1].startswith("control-none"):
            continue
        d = f"{root}/{c['case']}"
        model = fj.load(f"{d}/model.json")
        springs = [_load(f"{d}/truth.json")["true_springs"]]
        pred = {(r["case"], r["node"], r["branch"], r["dof"]): float(r["value"])
                for r in csv.DictReader(io.StringIO(model.responses_csv(parameters=springs)))}

        x, n = _chi2_at(pred, f"{d}/meas.csv")
        x0, _ = _chi2_at(pred, f"{d}/exact.csv")
        print(f"{c['case']}: chi2 at the true springs {x:.1f} on {n} readings, p {stats.chi2.sf(x, n):.4f} "
              f"(noise-free {x0:.1e})")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    a = sub.add_parser("diagnose")
    a.add_argument("data")
    a.add_argument("--out", required=True)
    a = sub.add_parser("summary")
    a.add_argument("results")
    a = sub.add_parser("full")
    a.add_argument("data")
    a.add_argument("cases", nargs="+")
    a.add_argument("--drop-translations", action="store_true",
                   help="leave out the joint's translations (a full joint reads them at each branch's end)")
    a.add_argument("--report-undetermined", action="store_true",
                   help="fit what the readings determine where the design cannot determine every entry "
                        "(identify(refuse_undetermined=False)) instead of refusing it")
    a = sub.add_parser("truth", help="chi2 of each control-none case at its true springs, and its p-value")
    a.add_argument("data")
    args = ap.parse_args(argv)
    if args.cmd == "truth":
        truth(args.data)
    elif args.cmd == "diagnose":
        diagnose(args.data, args.out)
    elif args.cmd == "summary":
        summary(args.results)
    else:
        full(args.data, args.cases, args.drop_translations, args.report_undetermined)
    return 0


if __name__ == "__main__":
    sys.exit(main())
