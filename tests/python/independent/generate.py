"""Independent blind test-data generator for flexjoint's sim-to-real gap diagnosis.

Every truth response is computed with OpenSeesPy from a "physical" description of the
structure (nominal model + true joint springs + one or two hidden effects). flexjoint is used
only to check that the written nominal model loads and to compute the detectability
noncentrality ``lam = chi2`` of ``fj.identify(nominal, noise-free readings)``.

CLI::

    python tests/python/independent/generate.py --out DIR --set main|hard --seed S

writes ``DIR/<case>/model.json`` (nominal model), ``DIR/<case>/meas.csv`` (noisy readings with
sigma), ``DIR/truth.json`` (the hidden answers) and ``DIR/_truth/<case>_exact.csv`` (noise-free
readings with the same sigma). See README.md beside this file.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import os
import sys

import numpy as np

DOFS = ["ux", "uy", "uz", "rx", "ry", "rz"]
TRANS = {"ux", "uy", "uz"}
ROTS = {"rx", "ry", "rz"}
FLOOR_FRACTION = 1e-4  # sigma floor: this fraction of the largest |true response| of the same kind
DETECT_LEVEL = 30.0  # lam >= this: detectable
CONSTRAINTS = "Transformation"
STIFF_LINK = 1e4  # rigid-zone links: section A, I, J times this (the link is also ~10x shorter)
E_STEEL, G_STEEL = 206e9, 80e9

FAMILIES = [
    "joint_coupling", "joint_translational_flexibility", "joint_offset", "support_flexibility",
    "member_stiffness_error", "shear_deformation", "load_scale", "load_error", "sensor_gain",
    "sensor_bias", "second_flexible_joint",
]
OOL_KINDS = ["node_offset", "weak_weld", "rigid_zone", "sensor_cross_axis", "load_eccentricity"]


# ----------------------------------------------------------------------------------------------
# sections and geometry helpers


def rect_tube(b, h, t, E=E_STEEL, G=G_STEEL):
    """Thin-walled rectangular tube, midline dimensions: b along local y, h along local z."""
    return {"E": E, "G": G, "A": 2 * t * (b + h), "Iy": t * h**3 / 6 + t * b * h**2 / 2,
            "Iz": t * b**3 / 6 + t * h * b**2 / 2, "J": 2 * b**2 * h**2 * t / (b + h)}


def circ_tube(d, t, E=E_STEEL, G=G_STEEL):
    r = (d - t) / 2
    return {"E": E, "G": G, "A": 2 * math.pi * r * t, "Iy": math.pi * r**3 * t,
            "Iz": math.pi * r**3 * t, "J": 2 * math.pi * r**3 * t}


def local_axes(xi, xj, orient):
    x = np.asarray(xj, float) - np.asarray(xi, float)
    L = float(np.linalg.norm(x))
    x /= L
    y = np.cross(np.asarray(orient, float), x)
    y /= np.linalg.norm(y)
    z = np.cross(x, y)
    return L, x, y, z


def uncoupled_pairs(n):
    """Branch pairs (0-based) in flexjoint's uncoupled parameter order (docs/model-format.md)."""
    out = [(a, a + 1) for a in range(n - 1)]
    if n > 2:
        out.append((n - 1, 0))
    for a in range(n):
        for b in range(a + 2, n):
            if not (a == 0 and b == n - 1):
                out.append((a, b))
    return out


def loguniform(rng, lo, hi):
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def random_unit_perp(rng, axis):
    v = rng.normal(size=3)
    v -= v.dot(axis) * axis
    return v / np.linalg.norm(v)


# ----------------------------------------------------------------------------------------------
# structures: nominal flexjoint dicts (without loads and sensors) plus metadata


def _finish(name, nodes, secs, elems, supports, joint, base_k, F0, M0, second_candidates):
    d = {
        "format": "flexjoint.model/1", "name": name,
        "nodes": [{"id": i, "xyz": [float(c) for c in xyz]} for i, xyz in nodes.items()],
        "sections": [{"id": k, **v, "Iyz": 0.0} for k, v in secs.items()],
        "elements": [{"id": e, "nodes": list(n), "section": s, "orientation": list(map(float, o))}
                     for e, (n, s, o) in elems.items()],
        "supports": [{"node": n, "fixed": list(f), "springs": []} for n, f in supports.items()],
        "joints": [{"id": "J1", "node": joint[0], "branches": list(joint[1]), "model": "uncoupled",
                    "parameters": [float(base_k)] * (3 * len(uncoupled_pairs(len(joint[1]))))}],
        "load_cases": [], "sensors": {},
    }
    meta = {"joint_node": joint[0], "branches": list(joint[1]), "base_k": base_k, "F0": F0, "M0": M0,
            "second_candidates": second_candidates}
    return d, meta


def cube():
    """The paper's cube (Fig. 3, Table 1): 0.2 m edges, node 1 clamped, joint at node 7."""
    a = 0.2
    pts = [(0, 0, 0), (a, 0, 0), (a, a, 0), (0, a, 0)]
    nodes = {i + 1: p for i, p in enumerate(pts)}
    nodes.update({i + 5: (p[0], p[1], a) for i, p in enumerate(pts)})
    sec = {"E": 200e9, "G": 80e9, "A": 4.0e-4, "Iy": 1.333e-8, "Iz": 1.333e-8, "J": 0.4e-8}
    conn = [(1, 2), (2, 3), (3, 4), (4, 1), (5, 6), (6, 7), (7, 8), (8, 5), (1, 5), (2, 6), (3, 7), (4, 8)]
    elems = {}
    for k, (i, j) in enumerate(conn, start=1):
        o = (1, 0, 0) if k >= 9 else (0, 0, 1)
        elems[k] = ((i, j), "table1", o)
    return _finish("cube", nodes, {"table1": sec}, elems, {1: DOFS}, (7, [6, 7, 11]), 1.0e4, 100.0, 20.0,
                   [2, 3, 4, 5, 6, 8])


def ladder():
    """Ladder chassis: rails 2.5 m along x at y = 0 and 0.9 m, 4 cross members, corner supports."""
    xs = [0.0, 0.45, 0.9, 1.3, 1.7, 2.1, 2.5]
    nodes, elems = {}, {}
    for i, x in enumerate(xs):
        nodes[1 + i] = (x, 0.0, 0.0)
        nodes[11 + i] = (x, 0.9, 0.0)
    eid = 1
    for base in (1, 11):
        for i in range(len(xs) - 1):
            elems[eid] = ((base + i, base + i + 1), "rail", (0, 0, 1))
            eid += 1
    for k, ix in enumerate([0, 2, 4, 6]):
        mid = 21 + k
        nodes[mid] = (xs[ix], 0.45, 0.0)
        elems[eid] = ((1 + ix, mid), "cross", (0, 0, 1))
        elems[eid + 1] = ((mid, 11 + ix), "cross", (0, 0, 1))
        eid += 2
    secs = {"rail": rect_tube(0.05, 0.10, 0.003), "cross": circ_tube(0.06, 0.0025)}
    supports = {1: ["ux", "uy", "uz"], 7: ["uy", "uz"], 11: ["ux", "uz"], 17: ["uz"]}
    # joint: node 3 (x = 0.9 on rail y = 0): rail elements 2 (2-3) and 3 (3-4), cross element 15 (3-22)
    return _finish("ladder", nodes, secs, elems, supports, (3, [2, 3, 15]), 2.0e5, 500.0, 100.0,
                   [5, 13, 15])


def portal():
    """Two-storey, two-bay 3-D portal frame (lab scale); 4-branch joint at the interior node 8."""
    xs, ys, zs = [0.0, 0.8, 1.6], [0.0, 0.6], [0.0, 0.7, 1.4]

    def nid(ix, iy, iz):
        return 1 + ix + 3 * iy + 6 * iz

    nodes = {nid(ix, iy, iz): (xs[ix], ys[iy], zs[iz]) for iz in range(3) for iy in range(2) for ix in range(3)}
    elems, eid = {}, 1
    for iz in range(2):
        for iy in range(2):
            for ix in range(3):
                elems[eid] = ((nid(ix, iy, iz), nid(ix, iy, iz + 1)), "column", (1, 0, 0))
                eid += 1
    for iz in (1, 2):
        for iy in range(2):
            for ix in range(2):
                elems[eid] = ((nid(ix, iy, iz), nid(ix + 1, iy, iz)), "beam", (0, 0, 1))
                eid += 1
        for ix in (0, 2):
            elems[eid] = ((nid(ix, 0, iz), nid(ix, 1, iz)), "tie", (0, 0, 1))
            eid += 1
    secs = {"column": rect_tube(0.06, 0.06, 0.003), "beam": rect_tube(0.04, 0.08, 0.003),
            "tie": circ_tube(0.05, 0.002)}
    supports = {nid(ix, iy, 0): DOFS for iy in range(2) for ix in range(3)}
    j = nid(1, 0, 1)
    br = [e for e, (n, _s, _o) in elems.items() if j in n]
    # order: column below, beam left, column above, beam right
    below = next(e for e in br if elems[e][0][1] == j and elems[e][1] == "column")
    above = next(e for e in br if elems[e][0][0] == j and elems[e][1] == "column")
    left = next(e for e in br if elems[e][0][1] == j and elems[e][1] == "beam")
    right = next(e for e in br if elems[e][0][0] == j and elems[e][1] == "beam")
    cands = [n for n in nodes if n > 6 and n != j]
    return _finish("portal", nodes, secs, elems, supports, (j, [below, left, above, right]), 2.0e5, 1000.0,
                   200.0, cands)


STRUCTURES = {"cube": cube, "ladder": ladder, "portal": portal}


# ----------------------------------------------------------------------------------------------
# loads and sensors


def _free_dofs(d):
    fixed = {s["node"]: set(s["fixed"]) for s in d["supports"]}
    return {n["id"]: [x for x in DOFS if x not in fixed.get(n["id"], set())] for n in d["nodes"]}


def make_loads(d, meta, rng, n_cases):
    jn, branches = meta["joint_node"], meta["branches"]
    free = _free_dofs(d)
    away = [n for n in free if n != jn and free[n]]
    cases = []
    for c in range(n_cases):
        loads = []
        n_loads = int(rng.integers(1, 4))
        kinds = ["joint_moment", "joint_force", "away_force", "away_moment"]
        p = [0.35, 0.15, 0.35, 0.15]
        picked = list(rng.choice(4, size=n_loads, p=p))
        if c % 2 == 0 and 0 not in picked and 1 not in picked:
            picked[0] = 0
        if c % 2 == 1 and 2 not in picked and 3 not in picked:
            picked[0] = 2
        for k in picked:
            kind = kinds[k]
            sgn = rng.choice([-1.0, 1.0])
            if kind == "joint_moment":
                ld = {"node": jn, "branch": int(rng.choice(branches)), "dof": str(rng.choice(["rx", "ry", "rz"])),
                      "value": float(sgn * meta["M0"] * rng.uniform(0.5, 1.5))}
            elif kind == "joint_force":
                ld = {"node": jn, "dof": str(rng.choice(["ux", "uy", "uz"])),
                      "value": float(sgn * meta["F0"] * rng.uniform(0.5, 1.5))}
            else:
                want = TRANS if kind == "away_force" else ROTS
                cand = [(n, x) for n in away for x in free[n] if x in want]
                n, x = cand[int(rng.integers(len(cand)))]
                scale = meta["F0"] if x in TRANS else meta["M0"]
                ld = {"node": int(n), "dof": x, "value": float(sgn * scale * rng.uniform(0.5, 1.5))}
            loads.append(ld)
        cases.append({"name": f"lc{c + 1:02d}", "loads": loads})
    return cases


def make_sensors(d, meta, rng, layout):
    """Joint branch rotations (all 3n) plus away channels: sparse 3-5, normal 6-10, rich 12-20."""
    jn, branches = meta["joint_node"], meta["branches"]
    labels = [(jn, b, x) for b in branches for x in ("rx", "ry", "rz")]
    if layout != "sparse" or rng.random() < 0.5:
        labels.append((jn, None, str(rng.choice(["ux", "uy", "uz"]))))
    free = _free_dofs(d)
    cand = [(n, x) for n in free for x in free[n] if n != jn]
    w = np.array([0.7 if x in TRANS else 0.3 for _n, x in cand])
    k = {"sparse": (3, 6), "normal": (6, 11), "rich": (12, 21)}[layout]
    k = min(int(rng.integers(*k)), len(cand))
    idx = rng.choice(len(cand), size=k, replace=False, p=w / w.sum())
    labels += [(int(cand[i][0]), None, cand[i][1]) for i in sorted(idx)]
    return labels


# ----------------------------------------------------------------------------------------------
# physical (truth) description


def to_phys(d, true_params, loads, sensors):
    elements = {}
    for e in d["elements"]:
        sec = next(s for s in d["sections"] if s["id"] == e["section"])
        elements[e["id"]] = {"nodes": list(e["nodes"]), "sec": {k: sec[k] for k in ("E", "G", "A", "Iy", "Iz", "J")},
                             "section": e["section"], "orient": list(e["orientation"])}
    jt = d["joints"][0]
    n = len(jt["branches"])
    pairs = [(a, b, np.diag(true_params[3 * p:3 * p + 3])) for p, (a, b) in enumerate(uncoupled_pairs(n))]
    return {
        "nodes": {nd["id"]: list(nd["xyz"]) for nd in d["nodes"]},
        "elements": elements,
        "supports": {s["node"]: {"fixed": list(s["fixed"]), "springs": {}} for s in d["supports"]},
        "joints": [{"node": jt["node"], "branches": list(jt["branches"]), "pairs": pairs, "trans": {},
                    "offset": {}, "weld": {}, "primary": True}],
        "cases": copy.deepcopy(loads),
        "sensors": list(sensors),
        "read": {"gain": {}, "bias_sigma": {}, "cross": {}},
    }


def elem_len_axes(phys, eid):
    e = phys["elements"][eid]
    return local_axes(phys["nodes"][e["nodes"][0]], phys["nodes"][e["nodes"][1]], e["orient"])


def local_stiffness(phys, node, dof):
    """Stiffness scale of the members at ``node`` along/about global ``dof``."""
    k = 0.0
    g = np.eye(3)[DOFS.index(dof) % 3]
    for eid, e in phys["elements"].items():
        if node not in e["nodes"]:
            continue
        L, x, y, z = elem_len_axes(phys, eid)
        s = e["sec"]
        if dof in TRANS:
            k += (s["E"] * s["A"] / L * x.dot(g) ** 2 + 12 * s["E"] * s["Iz"] / L**3 * y.dot(g) ** 2
                  + 12 * s["E"] * s["Iy"] / L**3 * z.dot(g) ** 2)
        else:
            k += (s["G"] * s["J"] / L * x.dot(g) ** 2 + 4 * s["E"] * s["Iy"] / L * y.dot(g) ** 2
                  + 4 * s["E"] * s["Iz"] / L * z.dot(g) ** 2)
    return k


# ----------------------------------------------------------------------------------------------
# OpenSees truth solver


def solve_opensees(phys, labels=None):
    """Solve every load case of ``phys`` in OpenSees; return (labels, Y) with Y[label, case]."""
    import openseespy.opensees as ops

    labels = list(phys["sensors"] if labels is None else labels)
    nodes = phys["nodes"]
    ops.wipe()
    ops.model("basic", "-ndm", 3, "-ndf", 6)
    nxt = [max(nodes) + 1000]

    def new_node(xyz):
        t = nxt[0]
        nxt[0] += 1
        ops.node(t, *map(float, xyz))
        return t

    joint_at = {j["node"]: j for j in phys["joints"]}
    for nid, xyz in nodes.items():
        ops.node(nid, *map(float, xyz))
    centre, branch_tag, end_tag, point_tag = {}, {}, {}, {}
    mat = [1]
    ele = [max(phys["elements"]) + 1000]

    def new_mat(k):
        ops.uniaxialMaterial("Elastic", mat[0], float(k))
        mat[0] += 1
        return mat[0] - 1

    def zero_length(n1, n2, ks, dirs, xv=(1, 0, 0), yv=(0, 1, 0)):
        ms = [new_mat(k) for k in ks]
        ops.element("zeroLength", ele[0], n1, n2, "-mat", *ms, "-dir", *dirs,
                    "-orient", *map(float, xv), *map(float, yv))
        ele[0] += 1

    welds, link_elems = [], []
    for jn, j in joint_at.items():
        xyz = nodes[jn]
        centre[jn] = jn
        if j["trans"]:
            ops.fix(jn, 0, 0, 0, 1, 1, 1)
        # an exact rigid link needs an unconstrained retained node (OpenSees' Transformation handler
        # does not chain constraints): a single offset branch becomes the joint's master node; several
        # offsets (rigid zone) use very stiff short beams instead (STIFF_LINK x the branch section)
        master = next(iter(j["offset"])) if len(j["offset"]) == 1 and not j["trans"] else j["branches"][0]
        for b in j["branches"]:
            if j["trans"]:
                t = new_node(xyz)
                kax, kty, ktz = j["trans"][b]
                _L, x, y, _z = elem_len_axes(phys, b)
                zero_length(jn, t, [kax, kty, ktz], [1, 2, 3], x, y)
            elif b == master:
                t = jn
            else:
                t = new_node(xyz)
                ops.equalDOF(jn, t, 1, 2, 3)
            branch_tag[(jn, b)] = t
            end = t
            if b in j["offset"]:
                e_vec = np.asarray(j["offset"][b], float)
                end = new_node(np.asarray(xyz) + e_vec)
                if t == jn and not j["trans"]:
                    ops.rigidLink("beam", t, end)
                else:
                    sec = dict(phys["elements"][b]["sec"])
                    for key in ("A", "Iy", "Iz", "J"):
                        sec[key] *= STIFF_LINK
                    sec.pop("Asy", None)
                    sec.pop("Asz", None)
                    o = np.asarray(phys["elements"][b]["orient"], float)
                    u = e_vec / np.linalg.norm(e_vec)
                    if np.linalg.norm(np.cross(o, u)) < 1e-3 * np.linalg.norm(o):
                        o = np.array([1.0, 0, 0]) if abs(u[0]) < 0.9 else np.array([0, 1.0, 0])
                    link_elems.append((ele[0], t, end, sec, o))
                    ele[0] += 1
            end_tag[(jn, b)] = end
            point_tag[(jn, b)] = t
            if b in j["weld"]:
                welds.append((jn, b))
        for a, b, S in j["pairs"]:
            w, Q = np.linalg.eigh(S)
            zero_length(branch_tag[(jn, j["branches"][a])], branch_tag[(jn, j["branches"][b])], list(w),
                        [4, 5, 6], Q[:, 0], Q[:, 1])

    for nid, s in phys["supports"].items():
        fixed = [1 if x in s["fixed"] else 0 for x in DOFS]
        if any(fixed):
            ops.fix(nid, *fixed)
        if s["springs"]:
            g = new_node(nodes[nid])
            ops.fix(g, 1, 1, 1, 1, 1, 1)
            dofs = list(s["springs"])
            zero_length(g, nid, [s["springs"][x] for x in dofs], [DOFS.index(x) + 1 for x in dofs])

    def elem(eid, n1, n2, sec, orient):
        ops.geomTransf("Linear", eid, *map(float, orient))
        if "Asy" in sec:
            ops.element("ElasticTimoshenkoBeam", eid, n1, n2, sec["E"], sec["G"], sec["A"], sec["J"], sec["Iy"],
                        sec["Iz"], sec["Asy"], sec["Asz"], eid)
        else:
            ops.element("elasticBeamColumn", eid, n1, n2, sec["A"], sec["E"], sec["G"], sec["J"], sec["Iy"],
                        sec["Iz"], eid)

    for tag, n1, n2, sec, o in link_elems:
        elem(tag, n1, n2, sec, o)
    for eid, e in phys["elements"].items():
        ends = []
        for n in e["nodes"]:
            ends.append(end_tag[(n, eid)] if n in joint_at else n)
        weld = next((jw for jw in welds if jw[1] == eid), None)
        if weld is None:
            elem(eid, *ends, e["sec"], e["orient"])
            continue
        jn = weld[0]
        frac, fac = joint_at[jn]["weld"][eid]
        i_j = e["nodes"].index(jn)
        p_j = ops.nodeCoord(ends[i_j])
        p_o = nodes[e["nodes"][1 - i_j]]
        w_node = new_node(np.asarray(p_j) + frac * (np.asarray(p_o) - np.asarray(p_j)))
        soft = dict(e["sec"])
        soft["E"] *= fac
        soft["G"] *= fac
        seg = [ends[i_j], w_node] if i_j == 0 else [w_node, ends[i_j]]
        rest = [w_node, ends[1]] if i_j == 0 else [ends[0], w_node]
        elem(eid, *rest, e["sec"], e["orient"])
        elem(ele[0], *seg, soft, e["orient"])
        ele[0] += 1

    def tag_of(node, branch, dof):
        if node in joint_at:
            j = joint_at[node]
            if dof in TRANS:
                return centre[node]
            if branch is None:
                assert not j["primary"], "rotation at the joint needs a branch"
                branch = j["branches"][0]
            return point_tag[(node, branch)]
        return node

    ops.constraints(CONSTRAINTS)
    ops.numberer("Plain")
    ops.system("FullGeneral")
    ops.algorithm("Linear")
    ops.integrator("LoadControl", 1.0)
    ops.analysis("Static")
    ops.timeSeries("Constant", 1)
    Y = np.zeros((len(labels), len(phys["cases"])))
    for c, case in enumerate(phys["cases"]):
        f = {}
        for ld in case["loads"]:
            t = tag_of(ld["node"], ld.get("branch"), ld["dof"])
            f.setdefault(t, np.zeros(6))[DOFS.index(ld["dof"])] += ld["value"]
        ops.pattern("Plain", c + 1, 1)
        for t, v in f.items():
            ops.load(t, *map(float, v))
        if ops.analyze(1) != 0:
            raise RuntimeError(f"OpenSees analysis failed in case {case['name']}")
        for i, (n, b, x) in enumerate(labels):
            Y[i, c] = ops.nodeDisp(tag_of(n, b, x), DOFS.index(x) + 1)
        ops.remove("loadPattern", c + 1)
        ops.reset()
    ops.wipe()
    return labels, Y


def apply_reading_effects(phys, Y, sigma, extra):
    """Gain, bias and cross-axis of single channels (after the structural solve)."""
    R = Y.copy()
    for i, g in phys["read"]["gain"].items():
        R[i] = g * Y[i]
    for i, (other, ang) in phys["read"]["cross"].items():
        R[i] = math.cos(ang) * Y[i] + math.sin(ang) * extra[other]
    for i, m in phys["read"]["bias_sigma"].items():
        R[i] = R[i] + m * float(np.median(sigma[i]))
    return R


def sigmas(labels, Y, noise):
    kind = np.array([x in TRANS for _n, _b, x in labels])
    S = noise * np.abs(Y)
    for k in (True, False):
        if np.any(kind == k):
            floor = FLOOR_FRACTION * np.max(np.abs(Y[kind == k]))
            S[kind == k] = np.maximum(S[kind == k], max(floor, 1e-300))
    return S


# ----------------------------------------------------------------------------------------------
# hidden effects: draw(rng, ctx) -> params (fixed random choices); apply(phys, params, s)
# ``s`` scales the deviation from the nominal (s = 1: the drawn magnitude).


def _primary(phys):
    return phys["joints"][0]


def draw_effect(family, rng, ctx):
    d, meta, phys = ctx["nominal"], ctx["meta"], ctx["phys0"]
    jn, branches = meta["joint_node"], meta["branches"]
    p = {"family": family}
    if family == "joint_coupling":
        offs = []
        for _ in uncoupled_pairs(len(branches)):
            while True:
                r = rng.uniform(0.2, 0.5, size=3) * rng.choice([-1, 1], size=3)
                C = np.eye(3)
                C[0, 1] = C[1, 0] = r[0]
                C[0, 2] = C[2, 0] = r[1]
                C[1, 2] = C[2, 1] = r[2]
                if np.linalg.eigvalsh(C).min() > 0.15:
                    break
            offs.append(C - np.eye(3))
        p.update(offdiag=offs, location=f"joint at node {jn}", nodes=[jn], elements=list(branches))
    elif family == "joint_translational_flexibility":
        p.update(f=loguniform(rng, 2, 20), location=f"joint at node {jn} (all branch ends)", nodes=[jn],
                 elements=list(branches))
    elif family == "joint_offset":
        b = int(rng.choice(branches))
        _L, x, _y, _z = elem_len_axes(phys, b)
        p.update(branch=b, length=rng.uniform(0.010, 0.040), dir=random_unit_perp(rng, x).tolist(),
                 location=f"branch element {b} at joint node {jn}", nodes=[jn], elements=[b])
    elif family == "support_flexibility":
        sup = sorted(phys["supports"])
        group = ctx.get("variant") == "all" and len(sup) > 1
        chosen = sup if group else [int(rng.choice(sup))]
        p.update(f=loguniform(rng, 2, 20), supports=chosen, group=group,
                 location="all supports" if group else f"support at node {chosen[0]}", nodes=chosen, elements=[])
    elif family == "member_stiffness_error":
        variant = ctx.get("variant") or str(rng.choice(["E_one", "EI_plane", "E_section"]))
        f = 1 + rng.choice([-1, 1]) * rng.uniform(0.15, 0.40)
        secs = sorted({e["section"] for e in d["elements"]})
        if variant == "E_section" and len(secs) > 1:
            sec = str(rng.choice(secs))
            els = [e["id"] for e in d["elements"] if e["section"] == sec]
            loc = f"all members of section '{sec}' (E)"
        else:
            if variant == "E_section":
                variant = "E_one"
            near = rng.random() < 0.5
            pool = branches if near else [e["id"] for e in d["elements"] if e["id"] not in branches]
            els = [int(rng.choice(pool))]
            sec = None
            loc = f"member {els[0]} ({'E' if variant == 'E_one' else 'EI of one plane'})"
        plane = str(rng.choice(["Iy", "Iz"])) if variant == "EI_plane" else None
        if plane:
            loc = f"member {els[0]} ({plane}, i.e. E*{plane})"
        ends = sorted({n for e in d["elements"] if e["id"] in els for n in e["nodes"]})
        p.update(variant=variant, factor=float(f), elements_changed=els, plane=plane, section=sec, location=loc,
                 nodes=ends, elements=els)
    elif family == "shear_deformation":
        secs = sorted({e["section"] for e in d["elements"]})
        sec = str(rng.choice(secs))
        els = [e["id"] for e in d["elements"] if e["section"] == sec]
        p.update(section=sec, phi=rng.uniform(0.1, 0.5), location=f"all members of section '{sec}'", nodes=[],
                 elements=els)
    elif family == "load_scale":
        p.update(f=1 + rng.choice([-1, 1]) * rng.uniform(0.05, 0.15), location="all loads", nodes=[], elements=[])
    elif family == "load_error":
        c = int(rng.integers(len(phys["cases"])))
        p.update(case=c, f=1 + rng.choice([-1, 1]) * rng.uniform(0.1, 0.3),
                 location=f"load case {phys['cases'][c]['name']}", nodes=[], elements=[])
    elif family in ("sensor_gain", "sensor_bias"):
        i = int(rng.integers(len(phys["sensors"])))
        n, b, x = phys["sensors"][i]
        ch = f"node {n}" + (f" branch {b}" if b is not None else "") + f" {x}"
        if family == "sensor_gain":
            p.update(channel=i, g=1 + rng.choice([-1, 1]) * rng.uniform(0.1, 0.2))
        else:
            p.update(channel=i, m=float(rng.choice([-1, 1]) * rng.uniform(4, 10)))
        p.update(location=f"channel {ch}", nodes=[n], elements=[], channel_label=[n, b, x])
    elif family == "second_flexible_joint":
        node = int(rng.choice(meta["second_candidates"]))
        els = [e["id"] for e in d["elements"] if node in e["nodes"]]
        f = [rng.uniform(0.5, 3.0) for _ in range(3 * len(uncoupled_pairs(len(els))))]
        p.update(node=node, branches=els, f=f, location=f"node {node}", nodes=[node], elements=els)
    elif family == "node_offset":
        cand = [n for n in phys["nodes"] if n != jn and n not in phys["supports"]]
        node = int(rng.choice(cand))
        v = rng.normal(size=3)
        p.update(node=node, length=rng.uniform(0.005, 0.015), dir=(v / np.linalg.norm(v)).tolist(),
                 location=f"node {node} position", nodes=[node],
                 elements=[e["id"] for e in d["elements"] if node in e["nodes"]])
    elif family == "weak_weld":
        b = int(rng.choice(branches))
        p.update(branch=b, frac=rng.uniform(0.05, 0.10), r=rng.uniform(0.2, 0.5),
                 location=f"weld of branch {b} at joint node {jn}", nodes=[jn], elements=[b])
    elif family == "rigid_zone":
        p.update(lengths={b: rng.uniform(0.015, 0.040) for b in branches},
                 location=f"joint at node {jn} (rigid zone on all branches)", nodes=[jn], elements=list(branches))
    elif family == "sensor_cross_axis":
        i = int(rng.integers(len(phys["sensors"])))
        n, b, x = phys["sensors"][i]
        kind = TRANS if x in TRANS else ROTS
        other = str(rng.choice(sorted(kind - {x})))
        p.update(channel=i, other=[n, b, other], angle=math.radians(rng.uniform(5, 15)),
                 location=f"channel node {n}" + (f" branch {b}" if b is not None else "") + f" {x}",
                 nodes=[n], elements=[])
    elif family == "load_eccentricity":
        cnt = {}
        for c in phys["cases"]:
            for ld in c["loads"]:
                if ld["node"] != jn and ld["dof"] in TRANS:
                    cnt[ld["node"]] = cnt.get(ld["node"], 0) + 1
        node = max(cnt, key=lambda k: (cnt[k], -k)) if cnt else None
        v = rng.normal(size=3)
        p.update(node=node, length=rng.uniform(0.020, 0.040), dir=(v / np.linalg.norm(v)).tolist(),
                 location=f"forces at node {node}", nodes=[node] if node is not None else [], elements=[])
    else:
        raise ValueError(family)
    return p


def apply_effect(phys, p, s):
    fam = p["family"]
    j = _primary(phys)
    mag = {}
    if fam == "joint_coupling":
        pairs = []
        for (a, b, S), R in zip(j["pairs"], p["offdiag"]):
            D = np.sqrt(np.diag(np.diag(S)))
            C = np.eye(3) + min(s, 1.9) * R
            if np.linalg.eigvalsh(C).min() <= 1e-3:
                raise ValueError("coupling scale too large (not positive definite)")
            pairs.append((a, b, D @ C @ D))
        j["pairs"] = pairs
        mag = {"offdiag_ratio_max": float(np.max([np.abs(R).max() for R in p["offdiag"]]) * min(s, 1.9)),
               "offdiag_ratio_min": float(np.min([np.abs(R[R != 0]).min() for R in p["offdiag"]]) * min(s, 1.9))}
    elif fam == "joint_translational_flexibility":
        f = p["f"] / s
        for b in j["branches"]:
            L, _x, _y, _z = elem_len_axes(phys, b)
            sec = phys["elements"][b]["sec"]
            j["trans"][b] = (f * sec["E"] * sec["A"] / L, f * 12 * sec["E"] * sec["Iz"] / L**3,
                             f * 12 * sec["E"] * sec["Iy"] / L**3)
        mag = {"factor_vs_EA/L_12EI/L3": f}
    elif fam == "joint_offset":
        e = p["length"] * s
        j["offset"][p["branch"]] = (np.asarray(p["dir"]) * e).tolist()
        mag = {"offset_m": e, "direction": p["dir"]}
    elif fam == "support_flexibility":
        f = p["f"] / s
        for n in p["supports"]:
            sup = phys["supports"][n]
            for x in list(sup["fixed"]):
                sup["springs"][x] = f * local_stiffness(phys, n, x)
            sup["fixed"] = []
        mag = {"factor_vs_local_stiffness": f}
    elif fam == "member_stiffness_error":
        f = 1 + (p["factor"] - 1) * s
        for e in p["elements_changed"]:
            sec = phys["elements"][e]["sec"]
            if p["plane"]:
                sec[p["plane"]] *= f
            else:
                sec["E"] *= f
        mag = {"factor": f}
    elif fam == "shear_deformation":
        phi = p["phi"] * s
        els = [e for e in phys["elements"] if phys["elements"][e]["section"] == p["section"]]
        Lm = float(np.median([elem_len_axes(phys, e)[0] for e in els]))
        for e in els:
            sec = phys["elements"][e]["sec"]
            sec["Asy"] = 12 * sec["E"] * sec["Iz"] / (sec["G"] * phi * Lm**2)
            sec["Asz"] = 12 * sec["E"] * sec["Iy"] / (sec["G"] * phi * Lm**2)
        sec = phys["elements"][els[0]]["sec"]
        mag = {"phi_at_median_length": phi, "median_length": Lm, "Asy": sec["Asy"], "Asz": sec["Asz"],
               "Asy_over_A": sec["Asy"] / sec["A"]}
    elif fam == "load_scale":
        f = 1 + (p["f"] - 1) * s
        for c in phys["cases"]:
            for ld in c["loads"]:
                ld["value"] *= f
        mag = {"factor": f}
    elif fam == "load_error":
        f = 1 + (p["f"] - 1) * s
        for ld in phys["cases"][p["case"]]["loads"]:
            ld["value"] *= f
        mag = {"factor": f, "case": phys["cases"][p["case"]]["name"]}
    elif fam == "sensor_gain":
        g = 1 + (p["g"] - 1) * s
        phys["read"]["gain"][p["channel"]] = g
        mag = {"gain": g}
    elif fam == "sensor_bias":
        phys["read"]["bias_sigma"][p["channel"]] = p["m"] * s
        mag = {"offset_in_median_sigma": p["m"] * s}
    elif fam == "second_flexible_joint":
        node, els = p["node"], p["branches"]
        kref = np.mean([4 * phys["elements"][e]["sec"]["E"] * 0.5 * (phys["elements"][e]["sec"]["Iy"]
                        + phys["elements"][e]["sec"]["Iz"]) / elem_len_axes(phys, e)[0] for e in els])
        ks = [fi / s * kref for fi in p["f"]]
        pairs = [(a, b, np.diag(ks[3 * q:3 * q + 3])) for q, (a, b) in enumerate(uncoupled_pairs(len(els)))]
        phys["joints"].append({"node": node, "branches": list(els), "pairs": pairs, "trans": {}, "offset": {},
                               "weld": {}, "primary": False})
        mag = {"springs_over_4EI/L": [fi / s for fi in p["f"]], "4EI/L": float(kref), "springs": ks}
    elif fam == "node_offset":
        e = p["length"] * s
        phys["nodes"][p["node"]] = (np.asarray(phys["nodes"][p["node"]]) + e * np.asarray(p["dir"])).tolist()
        mag = {"offset_m": e, "direction": p["dir"]}
    elif fam == "weak_weld":
        r = float(np.clip(1 - (1 - p["r"]) * s, 0.02, 1.0))
        j["weld"][p["branch"]] = (p["frac"], r)
        mag = {"segment_fraction": p["frac"], "E_G_factor": r}
    elif fam == "rigid_zone":
        for b, length in p["lengths"].items():
            e = phys["elements"][b]
            other = e["nodes"][1] if e["nodes"][0] == j["node"] else e["nodes"][0]
            u = np.asarray(phys["nodes"][other]) - np.asarray(phys["nodes"][j["node"]])
            j["offset"][b] = (u / np.linalg.norm(u) * length * s).tolist()
        mag = {"zone_m": {str(b): v * s for b, v in p["lengths"].items()}}
    elif fam == "sensor_cross_axis":
        phys["read"]["cross"][p["channel"]] = (tuple(p["other"]), p["angle"] * s)
        mag = {"angle_deg": math.degrees(p["angle"] * s), "other_component": p["other"][2]}
    elif fam == "load_eccentricity":
        e = np.asarray(p["dir"]) * p["length"] * s
        if p["node"] is not None:
            for c in phys["cases"]:
                extra = []
                for ld in c["loads"]:
                    if ld["node"] == p["node"] and ld["dof"] in TRANS:
                        F = np.zeros(3)
                        F[DOFS.index(ld["dof"])] = ld["value"]
                        M = np.cross(e, F)
                        extra += [{"node": p["node"], "dof": r, "value": float(M[k])}
                                  for k, r in enumerate(("rx", "ry", "rz")) if M[k] != 0]
                c["loads"] += extra
        mag = {"eccentricity_m": p["length"] * s, "direction": p["dir"]}
    return mag


# ----------------------------------------------------------------------------------------------
# flexjoint form of a physical description (for the peer check and for the nominal model)


def phys_to_fj(phys, name="truth"):
    """flexjoint.model/1 dict of ``phys`` (only effects that flexjoint can express)."""
    for j in phys["joints"]:
        if j["trans"] or j["offset"] or j["weld"]:
            raise ValueError("not expressible in flexjoint")
    secs, elems = [], []
    for eid, e in phys["elements"].items():
        secs.append({"id": f"s{eid}", **e["sec"], "Iyz": 0.0})
        elems.append({"id": eid, "nodes": e["nodes"], "section": f"s{eid}", "orientation": e["orient"]})
    joints = []
    for k, j in enumerate(phys["joints"]):
        n = len(j["branches"])
        if all(np.count_nonzero(S - np.diag(np.diag(S))) == 0 for _a, _b, S in j["pairs"]):
            params = [float(v) for _a, _b, S in j["pairs"] for v in np.diag(S)]
            joints.append({"id": f"J{k + 1}", "node": j["node"], "branches": j["branches"], "model": "uncoupled",
                           "parameters": params})
        else:
            KJ = np.zeros((3 * n, 3 * n))
            for a, b, S in j["pairs"]:
                for (p, q, sg) in ((a, a, 1), (b, b, 1), (a, b, -1), (b, a, -1)):
                    KJ[3 * p:3 * p + 3, 3 * q:3 * q + 3] += sg * S
            m = 3 * n - 3
            Kc = KJ[:m, :m]
            joints.append({"id": f"J{k + 1}", "node": j["node"], "branches": j["branches"], "model": "coupled",
                           "parameters": [float(Kc[r, c]) for r in range(m) for c in range(r, m)]})
    first = {j["node"]: j["branches"][0] for j in phys["joints"] if not j["primary"]}
    cases = []
    for c in phys["cases"]:
        loads = []
        for ld in c["loads"]:
            ld = dict(ld)
            if ld["node"] in first and ld["dof"] in ROTS:
                ld["branch"] = first[ld["node"]]
            loads.append(ld)
        cases.append({"name": c["name"], "loads": loads})
    sups = [{"node": n, "fixed": s["fixed"], "springs": [{"dof": x, "k": float(k)} for x, k in s["springs"].items()]}
            for n, s in phys["supports"].items()]
    return {"format": "flexjoint.model/1", "name": name,
            "nodes": [{"id": n, "xyz": [float(v) for v in xyz]} for n, xyz in phys["nodes"].items()],
            "sections": secs, "elements": elems, "supports": sups, "joints": joints, "load_cases": cases,
            "sensors": {}}


def label_json(n, b, x):
    return {"node": n, "dof": x} if b is None else {"node": n, "branch": b, "dof": x}


def readings_rows(labels, cases, V, S):
    rows = []
    for c, name in enumerate(cases):
        for i, (n, b, x) in enumerate(labels):
            rows.append((name, int(n), None if b is None else int(b), x, float(V[i, c]), float(S[i, c])))
    return rows


def write_csv(path, rows):
    with open(path, "w", encoding="utf-8") as f:
        f.write("case,node,branch,dof,value,sigma\n")
        f.writelines(f"{case},{n},{'' if b is None else b},{x},{v:.17e},{s:.17e}\n" for case, n, b, x, v, s in rows)


# ----------------------------------------------------------------------------------------------
# one case


def build_case(spec, seed):
    """spec: {id, structure, families: [...], noise, layout, variant?, target_lam?}."""
    rng = np.random.default_rng([seed, spec["index"], 7919])
    d, meta = STRUCTURES[spec["structure"]]()
    n_spr = len(d["joints"][0]["parameters"])
    true_k = [meta["base_k"] * loguniform(rng, 0.5, 2.0) for _ in range(n_spr)]
    n_cases = int(rng.integers(10, 21))
    d["load_cases"] = make_loads(d, meta, rng, n_cases)
    sensors = make_sensors(d, meta, rng, spec["layout"])
    d["sensors"] = {"meas": [label_json(*lab) for lab in sensors]}
    d["name"] = spec["id"]
    d["description"] = "Nominal model; joint J1 parameters are an initial guess."
    phys0 = to_phys(d, true_k, d["load_cases"], sensors)
    ctx = {"nominal": d, "meta": meta, "phys0": phys0, "variant": spec.get("variant")}
    fams = [f for f in spec["families"] if f != "none"]
    params = [draw_effect(f, rng, ctx) for f in fams]
    noise_rng = np.random.default_rng([seed, spec["index"], 104729])

    def truth(s):
        phys = copy.deepcopy(phys0)
        mags = [apply_effect(phys, p, s) for p in params]
        extra_labels = [tuple(p["other"]) for p in params if p["family"] == "sensor_cross_axis"]
        _labels, Y = solve_opensees(phys, sensors + extra_labels)
        Yp = Y[:len(sensors)]
        S = sigmas(sensors, Yp, spec["noise"])
        extra = {lab: Y[len(sensors) + k] for k, lab in enumerate(extra_labels)}
        R = apply_reading_effects(phys, Yp, S, extra)
        return phys, mags, Yp, R, S

    import flexjoint as fj

    model = fj.Model.from_json(json.dumps(d))
    names = [c["name"] for c in d["load_cases"]]

    def lam_of(R, S):
        rows = readings_rows(sensors, names, R, S)
        try:
            r = fj.identify(model, fj.Measurements(rows))
            return float(r["chi2"]), int(r["dof"]), bool(r["converged"]), None
        except Exception as e:  # noqa: BLE001 - recorded in the truth notes
            return None, None, False, f"{type(e).__name__}: {e}"

    s = 1.0
    phys, mags, Yp, R, S = truth(s)
    lam, dof, conv, err = lam_of(R, S)
    tuning = None
    if spec.get("target_lam") and fams and lam is not None:
        target = spec["target_lam"]
        hist = [(s, lam)]
        for _ in range(8):
            if lam is not None and abs(lam / target - 1) < 0.08:
                break
            ratio = math.sqrt(target / max(lam, 1e-12)) if lam is not None else 0.7
            s = s * float(np.clip(ratio, 0.05, 20.0))
            try:
                phys, mags, Yp, R, S = truth(s)
            except ValueError:
                s = s / float(np.clip(ratio, 0.05, 20.0))
                phys, mags, Yp, R, S = truth(s)
                break
            lam, dof, conv, err = lam_of(R, S)
            hist.append((s, lam))
        tuning = {"target_lam": target, "history": [[float(a), b] for a, b in hist], "scale": s}
    Rn = R + S * noise_rng.normal(size=R.shape)
    notes = list(spec.get("notes", []))
    if err:
        notes.append(f"fj.identify raised: {err}")
    if lam is not None and not conv:
        notes.append("fj.identify did not report convergence")
    for p in params:
        if p["family"] in OOL_KINDS:
            notes.append(OOL_NOTES[p["family"]])
    n_joint_loads = sum(1 for c in d["load_cases"] for ld in c["loads"] if ld["node"] == meta["joint_node"])
    n_loads = sum(len(c["loads"]) for c in d["load_cases"])
    fam_label = "+".join(("out_of_library" if f in OOL_KINDS else f) for f in fams) or "none"
    info = {
        "family": fam_label,
        "families": [("out_of_library" if f in OOL_KINDS else f) for f in fams] or ["none"],
        "kinds": fams,
        "location": "; ".join(p["location"] for p in params) or "none",
        "nodes": sorted({int(n) for p in params for n in p["nodes"]}),
        "elements": sorted({int(e) for p in params for e in p["elements"]}),
        "magnitude": mags[0] if len(mags) == 1 else mags,
        "effects": [{k: v for k, v in _jsonable(p).items()} for p in params],
        "structure": spec["structure"],
        "noise": spec["noise"],
        "sigma_floor_fraction": FLOOR_FRACTION,
        "sensors": {"layout": spec["layout"], "n": len(sensors), "labels": [list(lab) for lab in sensors]},
        "loads": {"n_cases": len(names), "n_loads": n_loads, "at_joint": n_joint_loads,
                  "away": n_loads - n_joint_loads},
        "joint": {"node": meta["joint_node"], "branches": meta["branches"], "nominal": d["joints"][0]["parameters"],
                  "true": true_k},
        "noncentrality": lam,
        "identify_dof": dof,
        "detectable": bool(lam is not None and lam >= DETECT_LEVEL),
        "n_readings": int(R.size),
        "notes": notes,
    }
    if tuning:
        info["tuning"] = tuning
    return {"nominal": d, "rows": readings_rows(sensors, names, Rn, S),
            "exact_rows": readings_rows(sensors, names, R, S), "truth": info, "phys": phys, "Yphys": Yp}


OOL_NOTES = {
    "node_offset": "out_of_library: a node is 5-15 mm off its nominal position; fair answers: unidentified, or "
                   "member_stiffness_error of the members at that node.",
    "weak_weld": "out_of_library: a soft segment (5-10% of the length, E and G x0.2-0.5) of one branch next to the "
                 "joint; sensors/moments on that branch act at the joint end (before the segment). Fair answers: unidentified, none "
                 "(largely absorbed by the joint springs), joint_translational_flexibility or "
                 "member_stiffness_error of that branch.",
    "rigid_zone": "out_of_library: every branch starts 15-40 mm out along its own axis, rigidly linked to the "
                  "joint centre (welded-joint rigid zone); fair answers: unidentified, joint_offset, "
                  "member_stiffness_error of the branches.",
    "sensor_cross_axis": "out_of_library: one channel is misaligned by 5-15 deg and reads cos(a)*own + "
                         "sin(a)*another component at the same point; fair answers: unidentified, sensor_gain "
                         "or sensor_bias of that channel.",
    "load_eccentricity": "out_of_library: forces at one node act through a 20-40 mm bracket, adding moments "
                         "e x F; fair answers: unidentified, load_error, second_flexible_joint/member error near "
                         "that node.",
}


def _jsonable(o):
    if isinstance(o, dict):
        return {str(k): _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    return o


# ----------------------------------------------------------------------------------------------
# sets


def specs_for(set_name, seed):
    rng = np.random.default_rng([seed, 0 if set_name == "main" else 1])
    structs = ["cube", "ladder", "portal"]
    specs = []
    if set_name == "main":
        fams = [(f, None) for f in FAMILIES for _ in range(2)]
        fams += [("support_flexibility", "all"), ("support_flexibility", "all"), ("joint_coupling", None),
                 ("member_stiffness_error", "E_section")]
        fams += [("none", None)] * 4
        order = rng.permutation(len(fams))
        for k, i in enumerate(order):
            f, var = fams[i]
            st = structs[k % 3]
            if var == "all" and st == "cube":
                st = "ladder" if k % 2 else "portal"
            specs.append({"families": [f], "structure": st, "noise": 0.05, "variant": var,
                          "layout": str(rng.choice(["sparse", "normal", "rich"], p=[0.25, 0.5, 0.25]))})
    else:
        items = []
        near = ["joint_coupling", "joint_translational_flexibility", "joint_offset", "support_flexibility",
                "member_stiffness_error", "shear_deformation", "load_scale", "load_error", "sensor_gain",
                "sensor_bias", "second_flexible_joint", "joint_coupling"]
        for f in near:
            items.append({"families": [f], "noise": 0.05, "target_lam": float(DETECT_LEVEL * rng.uniform(0.7, 1.5))})
        pairs = [("joint_coupling", "sensor_bias"), ("support_flexibility", "load_scale"),
                 ("joint_offset", "member_stiffness_error"), ("joint_translational_flexibility", "sensor_gain"),
                 ("second_flexible_joint", "load_error"), ("shear_deformation", "joint_coupling"),
                 ("member_stiffness_error", "support_flexibility"), ("load_scale", "sensor_bias")]
        for a, b in pairs:
            items.append({"families": [a, b], "noise": 0.05})
        for k in OOL_KINDS + ["node_offset", "weak_weld", "rigid_zone"]:
            items.append({"families": [k], "noise": 0.05})
        for nz in (0.02, 0.02, 0.10, 0.10):
            items.append({"families": ["none"], "noise": nz})
        for k, f in enumerate(["joint_coupling", "support_flexibility", "member_stiffness_error", "sensor_gain",
                               "joint_offset", "load_scale", "second_flexible_joint", "sensor_bias"]):
            items.append({"families": [f], "noise": 0.02 if k % 2 == 0 else 0.10})
        order = rng.permutation(len(items))
        for k, i in enumerate(order):
            it = items[i]
            it["structure"] = structs[k % 3]
            it["layout"] = str(rng.choice(["sparse", "normal", "rich"], p=[0.35, 0.3, 0.35]))
            it.setdefault("variant", None)
            specs.append(it)
    for k, sp in enumerate(specs):
        sp["index"] = k + (0 if set_name == "main" else 1000)
        sp["id"] = f"{'m' if set_name == 'main' else 'h'}{k + 1:02d}"
    return specs


def generate(out, set_name, seed, verbose=True):
    import flexjoint as fj

    os.makedirs(os.path.join(out, "_truth"), exist_ok=True)
    truth = {}
    for sp in specs_for(set_name, seed):
        case = build_case(sp, seed)
        cdir = os.path.join(out, sp["id"])
        os.makedirs(cdir, exist_ok=True)
        with open(os.path.join(cdir, "model.json"), "w", encoding="utf-8") as f:
            json.dump(case["nominal"], f, indent=1)
        write_csv(os.path.join(cdir, "meas.csv"), case["rows"])
        write_csv(os.path.join(out, "_truth", f"{sp['id']}_exact.csv"), case["exact_rows"])
        fj.load(os.path.join(cdir, "model.json"))
        fj.read_csv(os.path.join(cdir, "meas.csv"))
        truth[sp["id"]] = _jsonable(case["truth"])
        if verbose:
            t = case["truth"]
            lam = t["noncentrality"]
            print(f"{sp['id']} {t['structure']:6s} {t['family']:45s} noise={t['noise']:.2f} "
                  f"lam={'ERR' if lam is None else f'{lam:.1f}'} det={t['detectable']}", flush=True)
    with open(os.path.join(out, "truth.json"), "w", encoding="utf-8") as f:
        json.dump({"generator": "tests/python/independent/generate.py", "set": set_name, "seed": seed,
                   "detect_level": DETECT_LEVEL, "cases": truth}, f, indent=1)
    return truth


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--set", choices=["main", "hard"], default="main")
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args(argv)
    generate(a.out, a.set, a.seed)
    return 0


if __name__ == "__main__":
    sys.exit(main())
