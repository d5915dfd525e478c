"""The deterministic approach (section VI-A) on the cube, for comparing two builds
(docs/reliability.md): 20 and 10 load cases, seeds 1-20, start 1.5 x truth, the `joint` sensors;
each run's convergence, iterations, values and selected readings as JSON. Run it with each
build's Python, then compare the two files:

    python benches/python/deterministic_driver.py --out A.json   # one build
    python benches/python/deterministic_driver.py --out B.json   # the other
    python benches/python/deterministic_driver.py --compare A.json B.json
"""

from __future__ import annotations

import argparse
import json

import flexjoint as fj


def run(out: str) -> None:
    cube = fj.example("cube")
    runs = []
    for cases in (20, 10):
        for seed in range(1, 21):
            meas = fj.simulate(cube, "joint", seed=seed, cases=cases)
            d = fj.deterministic(cube, meas, initial=1.5)
            runs.append({"cases": cases, "seed": seed, "converged": d["converged"], "iterations": d["iterations"],
                         "values": [float(v) for v in d["values"]], "selected": list(d["selected"])})
    with open(out, "w", encoding="utf-8") as f:
        json.dump(runs, f)


def compare(a: str, b: str) -> None:
    with open(a, encoding="utf-8") as f:
        ra = json.load(f)
    with open(b, encoding="utf-8") as f:
        rb = json.load(f)
    worst = max(abs(u - v) / abs(u) for x, y in zip(ra, rb) for u, v in zip(x["values"], y["values"]))
    print(json.dumps({
        "runs": len(ra),
        "same_readings": all(x["selected"] == y["selected"] for x, y in zip(ra, rb)),
        "worst_relative_difference": worst,
        "converged": [sum(x["converged"] for x in ra), sum(y["converged"] for y in rb)],
        "iterations": [sorted({x["iterations"] for x in ra}), sorted({y["iterations"] for y in rb})],
    }))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", help="write this build's runs here")
    ap.add_argument("--compare", nargs=2, metavar=("A", "B"), help="compare two files written by --out")
    args = ap.parse_args()
    if args.compare:
        compare(*args.compare)
    elif args.out:
        run(args.out)
    else:
        ap.error("give --out or --compare")


if __name__ == "__main__":
    main()
