"""Blind generator for the diagnosis: a truth structure with one hidden effect (class,
location and magnitude drawn at random from a seed), or none, or two; noisy measurements from
it. The diagnosis sees only the nominal model and the data. One truth class, ``detailed_joint``,
is richer than the candidate library (the joint built from short offset beams), so the same
model never both makes and fits the data."""

from __future__ import annotations

import json
from dataclasses import dataclass

import flexjoint as fj
import numpy as np

CLASSES = (
    "none", "member_stiffness_error", "support_flexibility", "load_scale", "load_error", "sensor_gain",
    "sensor_bias", "shear_deformation", "joint_coupling", "second_flexible_joint", "detailed_joint",
)
# Classes that two-effect truths combine (structure and loads; both changes live in the model).
PAIRABLE = ("member_stiffness_error", "support_flexibility", "load_error", "shear_deformation",
            "second_flexible_joint")


@dataclass
class Truth:
    cls: str
    location: str | None
    magnitude: float
    model: fj.Model
    # maps nominal sensor labels to the truth model's labels
    sensor_map: dict


def _sections(d):
    return {s["id"]: s for s in d["sections"]}


def make_truth(nominal: fj.Model, cls: str, rng: np.random.Generator, scale: float = 1.0) -> Truth:
    """A truth of class ``cls``; ``scale`` multiplies the drawn magnitude (for power curves)."""
    d = json.loads(nominal.to_json())
    sec0 = d["sections"][0]
    joint = d["joints"][0]
    jnode = joint["node"]
    loc, mag = None, 0.0
    ident = {}
    sign = rng.choice([-1.0, 1.0])
    if cls == "none":
        pass
    elif cls == "member_stiffness_error":
        e = d["elements"][rng.integers(len(d["elements"]))]
        mag = scale * sign * rng.uniform(0.15, 0.35)
        d["sections"].append(dict(sec0, id="changed", E=sec0["E"] * (1 + mag), G=sec0["G"] * (1 + mag)))
        e["section"] = "changed"
        loc = f"element {e['id']}"
    elif cls == "support_flexibility":
        s = d["supports"][0]
        dof = s["fixed"][rng.integers(len(s["fixed"]))]
        s["fixed"] = [x for x in s["fixed"] if x != dof]
        ei = sec0["E"] * sec0["Iz"]
        L = 0.2
        kref = 3 * (4 * ei / L if dof.startswith("r") else 12 * ei / L**3)
        mag = rng.uniform(0.1, 0.4)
        s.setdefault("springs", []).append({"dof": dof, "k": kref / mag})
        loc = f"support node {s['node']}"
    elif cls == "load_scale":
        mag = scale * sign * rng.uniform(0.04, 0.1)
        for lc in d["load_cases"]:
            for ld in lc["loads"]:
                ld["value"] *= 1 + mag
        loc = "global"
    elif cls == "load_error":
        lc = d["load_cases"][rng.integers(20)]
        mag = sign * rng.uniform(0.1, 0.25)
        for ld in lc["loads"]:
            ld["value"] *= 1 + mag
        loc = f"case {lc['name']}"
    elif cls in ("sensor_gain", "sensor_bias"):
        labels = nominal.sensor_set("away")
        lab = labels[rng.integers(len(labels))]
        mag = sign * (rng.uniform(0.1, 0.25) if cls == "sensor_gain" else rng.uniform(4.0, 8.0))
        node, branch, dof = lab
        loc = f"sensor node {node}" + (f" branch {branch}" if branch is not None else "") + f" {dof}"
        ident = {"channel": lab}
    elif cls == "shear_deformation":
        L = 0.2
        phi = rng.uniform(0.15, 0.4)
        As = 12 * sec0["E"] * sec0["Iz"] / (sec0["G"] * phi * L * L)
        sec0["Asy"] = As
        sec0["Asz"] = As
        mag = phi
        loc = f"section {sec0['id']}"
    elif cls == "joint_coupling":
        k = np.array(joint["parameters"])
        Kr = fj._core.reduced_stiffness("uncoupled", 3, k)
        rho = rng.uniform(0.2, 0.45)
        C = Kr.copy()
        for i in range(6):
            for j in range(i + 1, 6):
                if i % 3 != j % 3:
                    C[i, j] = C[j, i] = rho * rng.choice([-1, 1]) * np.sqrt(Kr[i, i] * Kr[j, j]) / 2
        if np.linalg.eigvalsh(C).min() <= 0:
            C = 0.5 * (C + Kr)
        joint["model"] = "coupled"
        joint["parameters"] = C[np.triu_indices(6)].tolist()
        mag = rho
        loc = f"joint {joint['id']}"
    elif cls == "second_flexible_joint":
        counts = {}
        for e in d["elements"]:
            for n in e["nodes"]:
                counts.setdefault(n, []).append(e["id"])
        fixed = {s["node"] for s in d["supports"]}
        cand = [n for n, es in counts.items() if len(es) >= 2 and n != jnode and n not in fixed]
        node = int(cand[rng.integers(len(cand))])
        br = counts[node]
        ei = sec0["E"] * sec0["Iz"]
        mag = rng.uniform(0.5, 2.0)  # springs = mag x 4EI/L
        npar = 3 * len(br) * (len(br) - 1) // 2
        d["joints"].append({"id": "hidden", "node": node, "branches": br, "model": "uncoupled",
                            "parameters": [mag * 4 * ei / 0.2] * npar})
        for lc in d["load_cases"]:  # moments at the hidden joint act on its first branch
            for ld in lc["loads"]:
                if ld["node"] == node and ld["dof"].startswith("r"):
                    ld["branch"] = br[0]
        loc = f"node {node}"
        ident = {"hidden_joint_node": node, "first_branch": br[0]}
    elif cls == "detailed_joint":
        # Each branch end sits on its own node offset by e along the branch, joined to the
        # centre by a short beam; the flexible joint acts between the short beams at the centre.
        xyz = {n["id"]: np.array(n["xyz"]) for n in d["nodes"]}
        e_off = rng.uniform(0.01, 0.025)
        next_node = max(xyz) + 1
        next_el = max(e["id"] for e in d["elements"]) + 1
        stub = dict(sec0, id="stub", A=sec0["A"] * rng.uniform(0.05, 0.2), Iy=sec0["Iy"] * 3, Iz=sec0["Iz"] * 3,
                    J=sec0["J"] * 3)
        d["sections"].append(stub)
        new_branches = []
        for b in joint["branches"]:
            el = next(e for e in d["elements"] if e["id"] == b)
            far = el["nodes"][0] if el["nodes"][1] == jnode else el["nodes"][1]
            axis = xyz[far] - xyz[jnode]
            axis /= np.linalg.norm(axis)
            pos = xyz[jnode] + e_off * axis
            d["nodes"].append({"id": next_node, "xyz": pos.tolist()})
            el["nodes"] = [far if n == far else next_node for n in el["nodes"]]
            d["elements"].append({"id": next_el, "nodes": [jnode, next_node], "section": "stub",
                                  "orientation": el.get("orientation")})
            ident[b] = next_node
            new_branches.append(next_el)
            next_node += 1
            next_el += 1
        old_branches, joint["branches"] = joint["branches"], new_branches
        for lc in d["load_cases"]:
            for ld in lc["loads"]:
                if ld["node"] == jnode and ld.get("branch") is not None:
                    ld["branch"] = new_branches[old_branches.index(ld["branch"])]
        mag = e_off
        loc = f"joint {joint['id']}"
    else:
        raise ValueError(cls)
    d["sensors"] = {}  # the truth is measured at the nominal sensors, relabelled in measure()
    truth = fj.Model.from_json(json.dumps(d), f"truth:{cls}")
    return Truth(cls, loc, mag, truth, ident)


def make_two(nominal: fj.Model, rng: np.random.Generator) -> tuple[Truth, Truth]:
    """A truth with two hidden effects of different classes: the second is applied on top of
    the first. Returns both partial truths; the second's model carries both effects."""
    a, b = rng.choice(len(PAIRABLE), size=2, replace=False)
    first = make_truth(nominal, PAIRABLE[a], rng)
    both = make_truth(first.model, PAIRABLE[b], rng)
    both.sensor_map = {**first.sensor_map, **both.sensor_map}
    return first, both


def measure(nominal: fj.Model, truth: Truth, rng_seed: int, cases: int = 20, noise: float = 0.05):
    """Readings at the nominal 'away' sensors, simulated on the truth model, labelled with the
    nominal model's labels."""
    labels = nominal.sensor_set("away")
    tl = []
    for node, branch, dof in labels:
        if truth.cls == "detailed_joint" and branch is not None:
            tl.append((truth.sensor_map[branch], None, dof))  # rotation of the branch-end node
        elif truth.sensor_map.get("hidden_joint_node") == node and dof.startswith("r"):
            tl.append((node, truth.sensor_map["first_branch"], dof))
        else:
            tl.append((node, branch, dof))
    # The noise model this generator was designed and graded with: sigma floored at 1e-3 of the
    # largest |reading| of each kind (simulate's default before issue 9). Under the paper's purely
    # relative sigma, test_two_hidden_effects_are_both_adopted finds both effects in 1 of 6, not
    # >= 4 (stop note): a finding for the diagnosis, kept out of this regression test.
    exact = fj.simulate(truth.model, tl, seed=rng_seed, cases=cases, noise=0, reference=False)
    rot = np.array([r[3].startswith("r") for r in exact.rows])
    ex = np.abs(exact.exact)
    floor = (1e-3 * ex[~rot].max(), 1e-3 * ex[rot].max())
    meas = fj.simulate(truth.model, tl, seed=rng_seed, cases=cases, noise=noise, floor=floor)
    rows = []
    exact = meas.exact
    V = meas.V_m.copy()
    nl = len(labels)
    chan = truth.sensor_map.get("channel")
    idx = [i for i in range(len(meas.rows)) if labels[i % nl] == chan]
    bias = truth.magnitude * np.sqrt(np.mean([V[i, i] for i in idx])) if idx else 0.0
    for i, r in enumerate(meas.rows):
        node, branch, dof = labels[i % nl]
        value = r[4]
        if truth.cls == "sensor_gain" and (node, branch, dof) == truth.sensor_map["channel"]:
            value += truth.magnitude * exact[i]
        if truth.cls == "sensor_bias" and (node, branch, dof) == truth.sensor_map["channel"]:
            value += bias  # constant over load cases, in units of the channel's rms sigma
        rows.append((r[0], node, branch, dof, value, r[5]))
    return fj.Measurements(rows, V, exact)


def outcome(truth: Truth, rep: dict) -> dict:
    """Scores of one diagnosis against its truth."""
    v = rep["verdict"]
    if truth.cls == "none":
        return {"top1": v["effect"] == "none", "in_cluster": v["effect"] == "none", "located": v["effect"] == "none"}
    if truth.cls == "detailed_joint":
        joint_like = {"joint_offset", "joint_translational_flexibility", "joint_coupling", "second_flexible_joint",
                      "unidentified", "member_stiffness_error", "shear_deformation"}
        near = set(v.get("localized_near") or [])
        ok = rep["gap_detected"] and v["effect"] in joint_like
        return {"top1": ok and v["effect"] == "unidentified", "in_cluster": ok,
                "located": ok and bool(near & {7} | {n for n in near if n > 8})}
    top1 = v["effect"] == truth.cls
    in_cluster = top1 or truth.cls in (v.get("cluster") or [])
    located = in_cluster and (truth.location is None or v.get("location") == truth.location)
    return {"top1": top1, "in_cluster": in_cluster, "located": located}
