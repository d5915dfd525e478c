"""Realistic static-test generator for the bundled car, and a SciPy maximum-likelihood reference fit.

Written from the user-facing docs only (README.md, docs/car.md, docs/model-format.md and the
public Python API); it does not use flexjoint's estimator or diagnosis. Truth responses come from
``fj.solve`` of the truth model (the nominal rig model with the drawn springs and the effect
written in); the noise is this module's own.

    case = draw(seed, rig="torsion" | "bending" | "any", effect=None | one of EFFECTS)
    fit = ml_fit(case, starts=4)

Command line (writes model.json, readings.csv, truth.json, truth_model.json, reference_fit.json):

    python tests/python/realistic/generate.py --seed 1 --rig torsion --out DIR

The rigs, gauges, noise and effects are described exactly in README.md beside this file.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import os
import sys
from dataclasses import dataclass, field

import flexjoint as fj
import numpy as np
from scipy.optimize import least_squares

# --- the car and its joint (docs/car.md) ---------------------------------------------------------

JOINT_ID = "J1"
JOINT_NODE = 12
JOINT_BRANCHES = (16, 19, 17)  # elements: front sill, lower B-pillar, rear sill
BRANCH_FAR_NODES = (11, 15, 13)
TRANSLATIONS = ("ux", "uy", "uz")
ROTATIONS = ("rx", "ry", "rz")

# --- rigs -----------------------------------------------------------------------------------------

TORSION_LOAD = 5000.0  # N
BENDING_LOAD = 2500.0  # N, downwards

#: rig -> supports {node: fixed DOFs} and load-case variants {case name: [(node, dof, value N)]}
RIGS: dict[str, dict] = {
    "torsion": {
        "description": "torsion rig: rear suspension mounts 25/54 held in ux, uy, uz; front centre "
                       "pivot at node 60 (lower radiator support centre, the centre-line node nearest "
                       "the front suspension line) held in uz; vertical 5 kN loads at the front "
                       "suspension mounts 3 (left) and 32 (right)",
        "supports": {25: ["ux", "uy", "uz"], 54: ["ux", "uy", "uz"], 60: ["uz"]},
        "variants": {
            "twist": [(3, "uz", TORSION_LOAD), (32, "uz", -TORSION_LOAD)],
            "twist-reversed": [(3, "uz", -TORSION_LOAD), (32, "uz", TORSION_LOAD)],
            "left-up": [(3, "uz", TORSION_LOAD)],
            "left-down": [(3, "uz", -TORSION_LOAD)],
            "right-up": [(32, "uz", TORSION_LOAD)],
            "right-down": [(32, "uz", -TORSION_LOAD)],
        },
    },
    "bending": {
        "description": "bending rig: the four suspension mounts supported vertically (3, 32, 25, 54), "
                       "node 3 also in ux, uy and node 32 in ux (the bundled car's supports); 2.5 kN "
                       "downward loads at the seat mounts on the floor rails (28/57 front seats, "
                       "29/58 rear seats) and on the rockers at the seat cross members (11/40, 13/42)",
        "supports": {3: ["ux", "uy", "uz"], 32: ["ux", "uz"], 25: ["uz"], 54: ["uz"]},
        "variants": {
            "all": [(n, "uz", -BENDING_LOAD) for n in (28, 57, 29, 58, 11, 40, 13, 42)],
            "front": [(n, "uz", -BENDING_LOAD) for n in (28, 57, 11, 40)],
            "rear": [(n, "uz", -BENDING_LOAD) for n in (29, 58, 13, 42)],
            "left": [(n, "uz", -BENDING_LOAD) for n in (28, 29, 11, 13)],
            "right": [(n, "uz", -BENDING_LOAD) for n in (57, 58, 40, 42)],
            "seats": [(n, "uz", -BENDING_LOAD) for n in (28, 57, 29, 58)],
            "rockers": [(n, "uz", -BENDING_LOAD) for n in (11, 40, 13, 42)],
        },
    },
}

# --- instrumentation and noise --------------------------------------------------------------------

N_CASES = (2, 6)  # inclusive range; capped by the rig's number of variants
N_GAUGES = (20, 40)  # translational gauges, inclusive
N_INCLINOMETERS = (1, 3)  # inclusive
#: nodes no gauge is put on (the joint node) and no inclinometer on (the joint node and its
#: branches' far ends: a rig reads rotations away from the joint)
GAUGE_EXCLUDED = frozenset({JOINT_NODE})
INCLINOMETER_EXCLUDED = frozenset({JOINT_NODE, *BRANCH_FAR_NODES})
RELATIVE_NOISE = 0.01
FLOOR = {"translation": 1e-5, "rotation": 1e-5}  # m, rad: sigma = 0.01 |y_true| + floor

# --- truth ----------------------------------------------------------------------------------------

SPRING_SPREAD = 1.0  # truth = nominal x 2^U(-1, 1)
EFFECTS = ("modulus", "support", "load_scale", "gauge_bias")
MODULUS_FACTOR = (0.70, 0.85)
SUPPORT_K_LOG10 = (7.5, 8.5)  # N/m: a fixture of 32 ... 316 kN/mm
LOAD_SCALE = (1.03, 1.06)
BIAS_SIGMAS = (5.0, 10.0)
WELL_DETERMINED = 0.5  # std of ln k below this counts as well determined (about 50 %)

# independent random streams per purpose, so that the effects share layout, truth and noise
_LAYOUT, _TRUTH, _EFFECT, _NOISE, _STARTS = range(5)


def _rng(seed: int, purpose: int, *salt: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), purpose, *salt])


@dataclass
class Case:
    """One drawn static test: what the estimator gets (``nominal``, ``readings``) and the truth."""

    seed: int
    rig: str
    effect: str | None
    nominal: fj.Model  # the car on the rig, joint springs nominal: the estimator's input
    readings: fj.Measurements  # rows (case, node, branch, dof, value, sigma), V_m diagonal
    parameter_names: list[str]
    nominal_parameters: np.ndarray
    truth_parameters: np.ndarray  # the 9 drawn springs, in parameter_names order
    truth_model: fj.Model  # nominal + drawn springs + effect: what produced y_true
    y_true: np.ndarray  # noise-free readings (truth model response, plus a gauge bias if any)
    sigma: np.ndarray
    dof_index: np.ndarray  # per reading: the global DOF (same numbering in nominal and truth)
    case_index: np.ndarray  # per reading: the load-case column
    layout: dict = field(default_factory=dict)
    effect_detail: dict | None = None

    @property
    def n_readings(self) -> int:
        return len(self.readings.rows)

    @property
    def dof(self) -> int:
        return self.n_readings - len(self.parameter_names)


def car_json() -> dict:
    return json.loads(fj.example("car").to_json())


def rig_model_json(rig: str, cases: list[str]) -> dict:
    """The car with the rig's supports and the given load-case variants (joint springs nominal)."""
    spec = RIGS[rig]
    d = car_json()
    d["name"] = f"car-{rig}-rig"
    d["description"] = spec["description"]
    d["supports"] = [{"node": n, "fixed": list(f), "springs": []} for n, f in spec["supports"].items()]
    d["load_cases"] = [{"name": c, "loads": [{"node": n, "dof": dof, "value": v}
                                             for n, dof, v in spec["variants"][c]]} for c in cases]
    return d


def _accessible(d: dict, supports: dict, kinds: tuple, excluded: frozenset) -> list[tuple[int, str]]:
    return [(nd["id"], dof) for nd in d["nodes"] if nd["id"] not in excluded
            for dof in kinds if dof not in supports.get(nd["id"], ())]


def _pick(rng, pool, lo, hi):
    n = int(rng.integers(lo, hi + 1))
    idx = rng.choice(len(pool), size=n, replace=False)
    return [pool[i] for i in idx]


def draw(seed: int, rig: str = "torsion", effect: str | None = None) -> Case:
    """Draw one static test of the car on a rig (see README.md); ``rig="any"`` draws the rig."""
    if effect in ("none", ""):
        effect = None
    if effect is not None and effect not in EFFECTS:
        raise ValueError(f"effect must be None or one of {EFFECTS}, not {effect!r}")
    if rig == "any":
        rig = tuple(RIGS)[int(_rng(seed, _LAYOUT).integers(len(RIGS)))]
    if rig not in RIGS:
        raise ValueError(f"rig must be 'torsion', 'bending' or 'any', not {rig!r}")
    salt = tuple(RIGS).index(rig)  # layout, effect and noise streams differ between the rigs
    lay = _rng(seed, _LAYOUT, salt)
    spec = RIGS[rig]
    variants = list(spec["variants"])
    n_cases = int(lay.integers(N_CASES[0], min(N_CASES[1], len(variants)) + 1))
    cases = [variants[i] for i in sorted(lay.choice(len(variants), size=n_cases, replace=False))]
    d = rig_model_json(rig, cases)
    gauges = _pick(lay, _accessible(d, spec["supports"], TRANSLATIONS, GAUGE_EXCLUDED), *N_GAUGES)
    incl = _pick(lay, _accessible(d, spec["supports"], ROTATIONS, INCLINOMETER_EXCLUDED), *N_INCLINOMETERS)
    probe = fj.Model.from_json(json.dumps(d))
    sensors = sorted(gauges + incl, key=lambda s: probe.dof_index(s[0], s[1]))
    d["sensors"] = {"rig": [{"node": n, "dof": dof} for n, dof in sensors]}
    nominal = fj.Model.from_json(json.dumps(d), f"car-{rig}-seed{seed}")
    names = list(nominal.joint_parameter_names(JOINT_ID))
    k_nom = np.asarray(nominal.nominal_parameters()[0], dtype=float)

    k_true = k_nom * 2.0 ** _rng(seed, _TRUTH).uniform(-SPRING_SPREAD, SPRING_SPREAD, len(names))
    t = copy.deepcopy(d)
    t["joints"][0]["parameters"] = [float(v) for v in k_true]
    detail = _apply_effect(t, effect, _rng(seed, _EFFECT, salt)) if effect is not None else None
    truth_model = fj.Model.from_json(json.dumps(t), f"car-{rig}-seed{seed}-truth")

    dof_idx = np.array([nominal.dof_index(n, dof) for _ in cases for n, dof in sensors])
    case_idx = np.repeat(np.arange(len(cases)), len(sensors))
    U = fj.solve(truth_model)["displacements"]
    y_model = U[dof_idx, case_idx]
    is_rot = np.array([dof in ROTATIONS for _ in cases for _, dof in sensors])
    sigma = RELATIVE_NOISE * np.abs(y_model) + np.where(is_rot, FLOOR["rotation"], FLOOR["translation"])
    y_true = y_model.copy()
    if effect == "gauge_bias":
        node, dof = detail["node"], detail["dof"]
        sel = np.array([s == (node, dof) for _ in cases for s in sensors])
        bias = detail["sigmas"] * float(np.median(sigma[sel]))
        detail["bias"] = bias
        y_true[sel] += bias
    value = y_true + sigma * _rng(seed, _NOISE, salt).standard_normal(len(y_true))
    rows = [(c, n, None, dof, float(v), float(s))
            for (c, (n, dof)), v, s in zip(((c, s) for c in cases for s in sensors), value, sigma, strict=True)]
    layout = {
        "rig": rig,
        "rig_description": spec["description"],
        "supports": {str(n): list(f) for n, f in spec["supports"].items()},
        "cases": {c: [list(x) for x in spec["variants"][c]] for c in cases},
        "gauges": [[n, dof] for n, dof in sensors if dof in TRANSLATIONS],
        "inclinometers": [[n, dof] for n, dof in sensors if dof in ROTATIONS],
        "effect": effect,
        "noise": {"relative": RELATIVE_NOISE, "floor_translation_m": FLOOR["translation"],
                  "floor_rotation_rad": FLOOR["rotation"]},
    }
    return Case(seed=int(seed), rig=rig, effect=effect, nominal=nominal,
                readings=fj.Measurements(rows, None, exact=y_true.copy(), source=f"realistic seed {seed}"),
                parameter_names=names, nominal_parameters=k_nom, truth_parameters=k_true,
                truth_model=truth_model, y_true=y_true, sigma=sigma, dof_index=dof_idx, case_index=case_idx,
                layout=layout, effect_detail=detail)


def _apply_effect(t: dict, effect: str, rng: np.random.Generator) -> dict:
    """Write one effect into the truth model JSON ``t`` (in place); returns its description."""
    if effect == "modulus":
        pool = [e for e in t["elements"] if e["id"] not in JOINT_BRANCHES]
        el = pool[int(rng.integers(len(pool)))]
        f = float(rng.uniform(*MODULUS_FACTOR))
        sec = copy.deepcopy(next(s for s in t["sections"] if s["id"] == el["section"]))
        sec["id"] = f"{sec['id']}-E{f:.4f}-el{el['id']}"
        sec["E"] *= f
        t["sections"].append(sec)
        el["section"] = sec["id"]
        return {"effect": effect, "element": el["id"], "nodes": list(el["nodes"]), "E_factor": f}
    if effect == "support":
        pool = [(i, s["node"]) for i, s in enumerate(t["supports"]) if "uz" in s["fixed"]]
        i, node = pool[int(rng.integers(len(pool)))]
        k = float(10.0 ** rng.uniform(*SUPPORT_K_LOG10))
        t["supports"][i]["fixed"] = [f for f in t["supports"][i]["fixed"] if f != "uz"]
        t["supports"][i]["springs"] = [{"dof": "uz", "k": k}]
        return {"effect": effect, "node": node, "dof": "uz", "k": k}
    if effect == "load_scale":
        f = float(rng.uniform(*LOAD_SCALE))
        for c in t["load_cases"]:
            for ld in c["loads"]:
                ld["value"] *= f
        return {"effect": effect, "factor": f}
    if effect == "gauge_bias":
        gauges = [(s["node"], s["dof"]) for s in t["sensors"]["rig"] if s["dof"] in TRANSLATIONS]
        node, dof = gauges[int(rng.integers(len(gauges)))]
        return {"effect": effect, "node": node, "dof": dof, "sigmas": float(rng.uniform(*BIAS_SIGMAS)),
                "note": "bias = sigmas x median over the load cases of this gauge's sigma, "
                        "added in every load case"}
    raise ValueError(effect)


# --- responses and the reference fit ---------------------------------------------------------------


def responses(case: Case, k: np.ndarray, model: fj.Model | None = None) -> np.ndarray:
    """h(k): the readings' noise-free values of ``model`` (default: the nominal) with springs k."""
    model = case.nominal if model is None else model
    U = fj.solve(model, [np.asarray(k, dtype=float)])["displacements"]
    return U[case.dof_index, case.case_index]


def readings_vector(case: Case) -> tuple[np.ndarray, np.ndarray]:
    y = np.array([r[4] for r in case.readings.rows])
    s = np.array([r[5] for r in case.readings.rows])
    return y, s


def chi2(case: Case, k: np.ndarray) -> float:
    y, s = readings_vector(case)
    return float(np.sum(((y - responses(case, k)) / s) ** 2))


def std_from_jacobian(J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Approximate std of x = ln k from the whitened Jacobian: diag((JᵀJ)⁻¹)^½ by SVD; also the
    singular values. A zero singular value gives an infinite std."""
    _, s, Vt = np.linalg.svd(J, full_matrices=False)
    null = s <= s.max() * 1e-15
    var = np.sum(Vt[~null] ** 2 / s[~null, None] ** 2, axis=0)
    var[np.any(np.abs(Vt[null]) > 1e-8, axis=0)] = np.inf
    return np.sqrt(var), s


def design_std(case: Case, k: np.ndarray | None = None, step: float = 1e-4) -> np.ndarray:
    """Approximate std of ln k from the whitened central-difference Jacobian at k (default the
    truth springs): how well this test layout pins each spring, wherever a fit ends."""
    k = case.truth_parameters if k is None else np.asarray(k, dtype=float)
    x = np.log(k)
    cols = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = step
        cols.append((responses(case, np.exp(x + e)) - responses(case, np.exp(x - e))) / (2 * step))
    return std_from_jacobian(np.array(cols).T / case.sigma[:, None])[0]


def ml_fit(case: Case, starts=4, seed: int | None = None, extra_starts=(), jac: str = "3-point",
           tol: float = 1e-12, max_nfev: int = 3000, polish: int = 4) -> dict:
    """SciPy maximum-likelihood reference: ``least_squares(method="trf")`` on r = (y − h(k))/σ in
    x = ln k, bounds ln k_nom ± ln 1e6. Starts: the nominal, then ``starts`` random ones
    k_nom × 2^U(−2, 2) (or, when ``starts`` is a sequence, those k vectors), then ``extra_starts``
    (k vectors, e.g. the truth). Each start is restarted where trf stopped (at most ``polish``
    times) while χ² still falls by more than 1e-10 relative. Keeps the least χ²; ``std_lnk`` is
    diag((JᵀJ)⁻¹)^½ of the whitened finite-difference Jacobian at that optimum."""
    y, s = readings_vector(case)
    k_nom = case.nominal_parameters
    lo, hi = np.log(k_nom) - math.log(1e6), np.log(k_nom) + math.log(1e6)

    def resid(x):
        return (y - responses(case, np.exp(x))) / s

    if isinstance(starts, int):
        r = _rng(case.seed if seed is None else seed, _STARTS)
        k_starts = [k_nom] + [k_nom * 2.0 ** r.uniform(-2, 2, k_nom.size) for _ in range(starts)]
    else:
        k_starts = [k_nom] + [np.asarray(k, dtype=float) for k in starts]
    k_starts += [np.asarray(k, dtype=float) for k in extra_starts]
    runs = []
    for k0 in k_starts:
        x = np.clip(np.log(k0), lo + 1e-9, hi - 1e-9)
        prev, nfev = math.inf, 0
        for _ in range(polish + 1):  # restart where trf stopped until chi2 stops falling
            res = least_squares(resid, x, jac=jac, bounds=(lo, hi), method="trf", ftol=tol, xtol=tol,
                                gtol=tol, max_nfev=max_nfev)
            nfev += res.nfev
            # trf may end exactly on a bound; a restart needs a strictly feasible start.
            x, now = np.clip(res.x, lo + 1e-9, hi - 1e-9), 2.0 * res.cost
            if prev - now <= 1e-10 * now:
                break
            prev = now
        res.nfev = nfev
        runs.append(res)
    chi2s = [float(np.sum(r.fun ** 2)) for r in runs]
    best = runs[int(np.argmin(chi2s))]
    std, sv = std_from_jacobian(best.jac)
    at_bound = (best.x <= lo + 1e-6) | (best.x >= hi - 1e-6)
    return {
        "names": case.parameter_names,
        "chi2": float(np.sum(best.fun ** 2)),
        "dof": case.dof,
        "n_readings": case.n_readings,
        "x": best.x,
        "k": np.exp(best.x),
        "std_lnk": std,
        "singular_values": sv,
        "well_determined": int(np.sum(std < WELL_DETERMINED)),
        "at_bound": at_bound,
        "start_k": k_starts,
        "start_chi2": chi2s,
        "optimality": float(best.optimality),
        "status": int(best.status),
        "message": str(best.message),
        "nfev": int(best.nfev),
    }


# --- files ----------------------------------------------------------------------------------------


def _jsonable(v):
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return _jsonable(v.tolist())
    if isinstance(v, (np.bool_, bool)):
        return bool(v)
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(v) else None
    return v


def truth_json(case: Case) -> dict:
    return {
        "seed": case.seed, "rig": case.rig, "effect": case.effect, "effect_detail": case.effect_detail,
        "joint": JOINT_ID, "names": case.parameter_names,
        "nominal_parameters": case.nominal_parameters, "truth_parameters": case.truth_parameters,
        "log2_truth_over_nominal": np.log2(case.truth_parameters / case.nominal_parameters),
        "layout": case.layout, "n_readings": case.n_readings, "dof": case.dof,
        "y_true": case.y_true, "sigma": case.sigma,
        "chi2_at_truth_springs": chi2(case, case.truth_parameters),
    }


def write(case: Case, out: str, fit: dict | None = None) -> list[str]:
    os.makedirs(out, exist_ok=True)
    paths = {k: os.path.join(out, k) for k in ("model.json", "readings.csv", "truth.json",
                                                "truth_model.json", "reference_fit.json")}
    with open(paths["model.json"], "w") as f:
        f.write(case.nominal.to_json())
    with open(paths["truth_model.json"], "w") as f:
        f.write(case.truth_model.to_json())
    fj.write_csv(case.readings, paths["readings.csv"], covariance=None)
    with open(paths["truth.json"], "w") as f:
        json.dump(_jsonable(truth_json(case)), f, indent=1, allow_nan=False)
    if fit is not None:
        with open(paths["reference_fit.json"], "w") as f:
            json.dump(_jsonable(fit), f, indent=1, allow_nan=False)
    else:
        paths.pop("reference_fit.json")
    return list(paths.values())


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seed", type=int, required=True)
    p.add_argument("--rig", choices=("torsion", "bending", "any"), default="torsion")
    p.add_argument("--effect", choices=("none", *EFFECTS), default="none")
    p.add_argument("--out", required=True)
    p.add_argument("--starts", type=int, default=4, help="random starts of the reference fit (besides nominal)")
    p.add_argument("--no-fit", action="store_true", help="skip the reference fit")
    a = p.parse_args(argv)
    case = draw(a.seed, a.rig, None if a.effect == "none" else a.effect)
    fit = None if a.no_fit else ml_fit(case, starts=a.starts)
    for path in write(case, a.out, fit):
        print(f"wrote {path}", file=sys.stderr)
    if fit is not None:
        print(f"rig {case.rig} effect {case.effect} readings {case.n_readings} dof {fit['dof']} "
              f"chi2 {fit['chi2']:.3f} well determined {fit['well_determined']}/9 "
              "std ln k " + " ".join(f"{v:.2g}" for v in fit["std_lnk"]), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
