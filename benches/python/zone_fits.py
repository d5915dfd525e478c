"""The rigid-zone fit over the cases of docs/joint-models.md ("On the driver"): the cube with a
zone truth (uncoupled and coupled springs, six noise seeds; a practically rigid kx12), and the
shell T-joint, knee (n = 8, 12 of 16 load cases) and cube corner (24 of 32) of the independent
shell generator, each with the zone's extensions. One JSON line per fit: chi2, dof, converged,
iterations, at_bound, values, the convergence notes, seconds.

    python benches/python/zone_fits.py --data DIR > fits.jsonl
    python benches/python/zone_fits.py --compare before.jsonl after.jsonl

The shell data are generated into DIR (OpenSeesPy, about 2 min) where they are missing."""

import argparse
import json
import os
import subprocess
import sys
import time

import flexjoint as fj
import numpy as np

ZONE = [0.02, 0.03, 0.015]
GENERATOR = os.path.join(os.path.dirname(__file__), "..", "..", "tests", "python", "shell_joints", "generate.py")
EXTENSIONS = (("zone", "uncoupled", {}), ("offsets", "uncoupled", {"offsets": True}), ("kt", "uncoupled", {"kt": True}),
              ("coupled", "coupled", {}), ("coupled-offsets", "coupled", {"offsets": True}),
              ("all", "coupled", {"offsets": True, "kt": True}))


def _split(meas, cases):
    keep = [i for i, r in enumerate(meas.rows) if r[0] in cases]
    return fj.Measurements([meas.rows[i] for i in keep], None if meas.V_m is None else meas.V_m[np.ix_(keep, keep)])


def _run(tag, model, meas, **kw):
    t = time.perf_counter()
    try:
        r = fj.identify(model, meas, **kw)
        out = {"case": tag, "chi2": r["chi2"], "dof": r["dof"], "converged": r["converged"],
               "iterations": r["iterations"], "at_bound": r["at_bound"], "values": [float(v) for v in r["values"]],
               "notes": [n for n in r["notes"] if "converge" in n or "iteration" in n]}
    except fj.FlexjointError as e:
        out = {"case": tag, "error": f"{type(e).__name__}: {e}"[:300]}
    out["seconds"] = time.perf_counter() - t
    print(json.dumps(out), flush=True)


def _generate(data):
    for sub, args in (("shell", ["--structures", "tjoint,knee"]), ("shell32", ["--structures", "cubecorner", "--cases", "32"])):
        if not os.path.isdir(os.path.join(data, sub)):
            subprocess.run([sys.executable, GENERATOR, "--out", os.path.join(data, sub), *args, "--levels", "4,8",
                            "--seed", "1"], check=True, capture_output=True)


def fits(data):
    _generate(data)
    cube = fj.example("cube")
    for seed in range(1, 7):
        meas = fj.simulate(fj.with_joint_model(cube, "rigid-zone", zone=[ZONE]), "all", noise=0.05, seed=seed)
        _run(f"cube-zone-s{seed}", fj.with_joint_model(cube, "rigid-zone"), meas)
        _run(f"cube-coupled-zone-s{seed}", fj.with_joint_model(fj.with_joint_model(cube, "coupled"), "rigid-zone"), meas)
    c20 = cube.with_load_layout("both", cases=20, seed=1)
    d = json.loads(fj.with_joint_model(c20, "rigid-zone", zone=[ZONE]).to_json())
    d["joints"][0]["parameters"][0] = 1e12
    truth = fj.Model.from_json(json.dumps(d), "rigid kx12")
    _run("cube-rigid-kx12", fj.with_joint_model(c20, "rigid-zone"),
         fj.simulate(truth, "all", noise=0.05, seed=2, floor=(1e-9, 1e-9)))
    for name, sub, n_fit in (("tjoint", "shell", 12), ("knee", "shell", 12), ("cubecorner", "shell32", 24)):
        model = fj.load(os.path.join(data, sub, name, "model.json"))
        for src in ("exact", "meas"):
            meas = _split(fj.read_csv(os.path.join(data, sub, name, f"{src}.csv")), model.case_names[:n_fit])
            for tag, springs, ext in EXTENSIONS:
                m = fj.with_joint_model(fj.with_joint_model(model, springs), "rigid-zone")
                _run(f"{name}-{src}-{tag}", m, meas, **ext)


def compare(before, after):
    def read(path):
        with open(path) as f:
            return {json.loads(x)["case"]: json.loads(x) for x in f}

    a, b = read(before), read(after)
    print("| fit | χ² before → after | converged | iterations | seconds |")
    print("|---|---|---|---|---|")
    for k, o in a.items():
        n = b.get(k, {})
        if "error" in o or "error" in n:
            continue
        print(f"| {k} | {o['chi2']:.6g} → {n['chi2']:.6g} ({n['chi2'] - o['chi2']:+.2g}) | "
              f"{'yes' if o['converged'] else 'no'} → {'yes' if n['converged'] else 'no'} | "
              f"{o['iterations']} → {n['iterations']} | {o['seconds']:.1f} → {n['seconds']:.1f} |")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", help="directory of the shell data (generated where missing)")
    ap.add_argument("--compare", nargs=2, metavar=("BEFORE", "AFTER"))
    a = ap.parse_args()
    if a.compare:
        compare(*a.compare)
    elif a.data:
        fits(a.data)
    else:
        ap.error("--data DIR or --compare BEFORE AFTER")


if __name__ == "__main__":
    main()
