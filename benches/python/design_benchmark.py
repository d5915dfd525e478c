"""Test design (issue 23, docs/design.md): the designed car test simulated and identified over
many redraws (coverage of identify's 95 % intervals, observed std of ln k against the design's
prediction), and the time of the design on the car with about 1000 candidate channels and 50
candidate load cases.

    python benches/python/design_benchmark.py [--seeds 200] [--speed-only] [--coverage-only]

Prints one JSON object per part."""

import argparse
import json
import time

import flexjoint as fj
import numpy as np

NOISE, FLOOR = 0.05, (1e-6, 1e-5)


# The candidate loads of tests/python/test_design.py: 50 cases of the "both" layout at the car's
# magnitudes (with the car's own 20 cases no layout reaches a worst std of 0.1).
def _car():
    return fj.example("car").with_load_layout("both", cases=50, force=1000.0, moment=100.0)


def coverage(seeds: int) -> dict:
    car = _car()
    plan = fj.design(car, 30, 3, 6, noise=NOISE, floor=FLOOR)
    predicted = np.asarray(plan["figures"]["std"])
    model = fj.designed_model(car, plan)
    truth = np.log(np.concatenate([np.asarray(v) for v in model.nominal_parameters()]))
    xs, covered, converged = [], 0, 0
    t0 = time.perf_counter()
    for seed in range(seeds):
        meas = fj.simulate(model, "design", noise=NOISE, floor=FLOOR, reference=False, seed=seed)
        res = fj.identify(model, meas)
        converged += bool(res["converged"])
        x = np.log(res["values"])
        xs.append(x)
        rel = np.asarray(res["std"], dtype=float) / np.asarray(res["values"])
        covered += int((np.abs(x - truth) <= 1.96 * rel).sum())
    xs = np.array(xs)
    observed = xs.std(axis=0, ddof=1)
    return {
        "part": "coverage", "seeds": seeds, "converged": converged, "names": plan["figures"]["names"],
        "coverage_95": covered / xs.size, "predicted_std": predicted.round(5).tolist(),
        "observed_std": observed.round(5).tolist(),
        "observed_over_predicted": (observed / predicted).round(3).tolist(),
        "mean_bias_over_predicted": ((xs.mean(axis=0) - truth) / predicted).round(3).tolist(),
        "seconds": round(time.perf_counter() - t0, 1), "cases": plan["cases"],
        "channels": [(c["node"], c.get("branch"), c["dof"]) for c in plan["channels"]],
    }


def speed() -> dict:
    """The car with 50 candidate load cases and every unsupported node DOF (translations and rotations) plus the branch rotations as
    candidates."""
    car = _car()
    channels = []
    for node in (n["id"] for n in json.loads(car.to_json())["nodes"]):
        for dof in ("ux", "uy", "uz", "rx", "ry", "rz"):
            channels.append((node, None, dof))
    ok = []
    for c in channels:
        try:
            fj.design_information(car, candidates={"channels": [c], "cases": car.case_names[:1]})
            ok.append(c)
        except fj.FlexjointError:
            pass  # supported DOFs and rotations at the joint node (they need a branch)
    for j in json.loads(car.info_json())["joints"]:
        for b in j["branches"]:
            ok += [(j["node"], b, d) for d in ("rx", "ry", "rz")]
    t0 = time.perf_counter()
    plan = fj.design(car, 30, 3, 6, candidates={"channels": ok}, noise=NOISE, floor=FLOOR, search_budget=False)
    secs = time.perf_counter() - t0
    return {"part": "speed", "candidate_channels": plan["candidate_channels"],
            "candidate_cases": plan["candidate_cases"], "seconds": round(secs, 2),
            "worst_std": plan["figures"]["worst_std"]}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=200)
    ap.add_argument("--speed-only", action="store_true")
    ap.add_argument("--coverage-only", action="store_true")
    a = ap.parse_args()
    if not a.coverage_only:
        print(json.dumps(speed()), flush=True)
    if not a.speed_only:
        print(json.dumps(coverage(a.seeds)), flush=True)


if __name__ == "__main__":
    main()
