"""Shell-element truths of welded thin-walled square-tube joints (OpenSeesPy), written as
flexjoint beam models plus simulated readings.

Written independently of flexjoint's identification, diagnosis and joint code: the truth
responses come from OpenSeesPy only. flexjoint is used only to check that the written files
load (and, in the tests, as the peer solver of the all-beam version).

    python tests/python/shell_joints/generate.py --out /work/shell-data --seed 1

See README.md in this folder for every modelling choice and its limits.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import sys
import time

import numpy as np

E_STEEL = 210e9
NU_STEEL = 0.3
G_STEEL = E_STEEL / (2 * (1 + NU_STEEL))
DOFS = ("ux", "uy", "uz", "rx", "ry", "rz")
AXES = ("x", "y", "z")
NOISE = 0.05  # sigma = 5 % of |exact value|
SIGMA_FLOOR_REL = 1e-6  # floor: 1e-6 x the largest |value| of the same kind in the file
N_CASES = 16
LEVELS = (4, 8, 16)  # shell elements across the narrowest tube wall (mid-line width); the
# structures list their own levels (the corner joints converge more slowly: a fourth level)
CONV_TOL = 0.01


# ---------------------------------------------------------------------------------------------
# Sections
# ---------------------------------------------------------------------------------------------


def square_tube(B, t):
    """Thin-walled square tube, outer width B, wall t, mid-line width b = B - t.

    A  = 4 b t                        (exact for the sharp-cornered tube: B^2 - (B-2t)^2)
    I  = 2 t b^3 / 3                  (mid-line; the walls' own t^3 terms, t^2/(4 b^2) relative,
                                       are neglected)
    J  = b^3 t                        (Bredt, 4 A_m^2 t / perimeter, A_m = b^2)
    As = 5 b t / 3                    (shear area from the thin-walled shear-flow energy,
                                       shear coefficient 5/12 of A)
    """
    b = B - t
    A = 4 * b * t
    Ib = 2.0 * t * b**3 / 3.0
    J = b**3 * t
    As = 5.0 * b * t / 3.0
    return {"B": B, "t": t, "b_mid": b, "E": E_STEEL, "G": G_STEEL, "nu": NU_STEEL,
            "A": A, "Iy": Ib, "Iz": Ib, "J": J, "Asy": As, "Asz": As}


# ---------------------------------------------------------------------------------------------
# Structures
# ---------------------------------------------------------------------------------------------
#
# Every structure has its centre-line intersection (the beam model's joint node) at the origin
# and arms along global axes. An arm: direction (axis index, sign), tube, shell length Ls (from
# the origin to the shell/beam interface), far length L (origin to far end), end "clamp"/"free".


def _arm(name, axis, sign, tube, Ls, L, end):
    return {"name": name, "axis": axis, "sign": sign, "tube": tube, "Ls": Ls, "L": L, "end": end}


def structures():
    chord = square_tube(0.080, 0.003)
    brace = square_tube(0.050, 0.002)
    knee = square_tube(0.060, 0.0025)
    cube = square_tube(0.050, 0.002)
    return {
        "tjoint": {
            "kind": "T",
            "levels": (4, 8, 16),
            "description": "T-joint: through chord 80x80x3 along x (x=-0.5..0.5 m), branch "
                           "50x50x2 along +y (to y=0.6 m) welded onto the chord's +y face; "
                           "chord end x=-0.5 clamped.",
            "arms": [
                _arm("chord-", 0, -1, chord, 0.16, 0.50, "clamp"),
                _arm("chord+", 0, +1, chord, 0.16, 0.50, "free"),
                _arm("branch", 1, +1, brace, 0.14, 0.60, "free"),
            ],
        },
        "knee": {
            "kind": "corner",
            "levels": (4, 8, 16, 32),
            "description": "Mitred corner (knee) joint of two 60x60x2.5 tubes along +x (to 0.7 m, "
                           "clamped) and +y (to 0.6 m, free).",
            "arms": [
                _arm("arm-x", 0, +1, knee, 0.15, 0.70, "clamp"),
                _arm("arm-y", 1, +1, knee, 0.15, 0.60, "free"),
            ],
        },
        "cubecorner": {
            "kind": "corner",
            "levels": (4, 8, 16, 32),
            "description": "Cube-corner joint of three mutually perpendicular 50x50x2 tubes along "
                           "+x (to 0.6 m, clamped), +y (to 0.5 m) and +z (to 0.45 m), mitred into "
                           "one closed corner box.",
            "arms": [
                _arm("arm-x", 0, +1, cube, 0.125, 0.60, "clamp"),
                _arm("arm-y", 1, +1, cube, 0.125, 0.50, "free"),
                _arm("arm-z", 2, +1, cube, 0.125, 0.45, "free"),
            ],
        },
    }


def straight_control(tube, Ls, L):
    """A straight tube along x, clamped at x=-L, free at x=+L, with the same kind of shell
    region |x| <= Ls: measures what the shell/beam coupling alone does (no joint)."""
    return {
        "kind": "straight",
        "description": "straight control tube",
        "arms": [_arm("left", 0, -1, tube, Ls, L, "clamp"), _arm("right", 0, +1, tube, Ls, L, "free")],
    }


# ---------------------------------------------------------------------------------------------
# Shell mesh: axis-aligned rectangular plates on one global tensor grid
# ---------------------------------------------------------------------------------------------
#
# All walls are axis-aligned rectangles at the mid-surface. Every plate is meshed with the
# cells of ONE global grid (one sorted coordinate list per axis, containing every plate edge),
# so plates that meet (welds, folded corners) share their nodes exactly: nodes are keyed by
# integer grid indices, no tolerance merging needed.


def _plates(struct):
    """List of plates (k, c, {axis: (lo, hi)}, t): the plane x_k = c, its extent along the other
    two axes, its wall thickness; and the breakpoints per axis. Corner joints have one tube
    size; in the T-joint the chord walls have the chord's t, the branch walls the branch's."""
    arms = struct["arms"]
    kind = struct["kind"]
    plates = []
    if kind in ("T", "straight"):
        ch = [a for a in arms if a["axis"] == 0]
        a0 = ch[0]["tube"]["b_mid"] / 2
        xlo = -next(a for a in ch if a["sign"] < 0)["Ls"]
        xhi = next(a for a in ch if a["sign"] > 0)["Ls"]
        for k in (1, 2):
            other = 3 - k
            for s in (-1, 1):
                plates.append((k, s * a0, {0: (xlo, xhi), other: (-a0, a0)}, ch[0]["tube"]["t"]))
        if kind == "T":
            br = next(a for a in arms if a["axis"] == 1)
            a1 = br["tube"]["b_mid"] / 2
            assert a1 < a0
            for k in (0, 2):
                other = 2 - k
                for s in (-1, 1):
                    plates.append((k, s * a1, {1: (a0, br["Ls"]), other: (-a1, a1)}, br["tube"]["t"]))
    elif kind == "corner":
        a = arms[0]["tube"]["b_mid"] / 2
        t = arms[0]["tube"]["t"]
        assert all(abs(m["tube"]["b_mid"] / 2 - a) < 1e-15 and m["sign"] > 0 for m in arms)
        S = {m["axis"]: m["Ls"] for m in arms}
        # faces of the corner box [-a, a]^3: closed unless an arm leaves through it
        for k in range(3):
            for s in (-1, 1):
                if s > 0 and k in S:
                    continue
                i, j = [q for q in range(3) if q != k]
                plates.append((k, s * a, {i: (-a, a), j: (-a, a)}, t))
        # arm walls
        for m, Ls in S.items():
            for k in range(3):
                if k == m:
                    continue
                third = 3 - m - k
                for s in (-1, 1):
                    plates.append((k, s * a, {m: (a, Ls), third: (-a, a)}, t))
    else:
        raise ValueError(kind)
    bps = [set(), set(), set()]
    for k, c, rng, _t in plates:
        bps[k].add(c)
        for ax, (lo, hi) in rng.items():
            bps[ax].update((lo, hi))
    return plates, [sorted(b) for b in bps]


GRADE_CAP = 3.0  # element size grows to at most 3 h ...
GRADE_LEN = 1.0  # ... at the rate h per (narrowest mid-line width) of distance from the core


def _grid(breaks, h, core, glen):
    """1-D grid through every breakpoint. Inside the core |s| <= core (the box where the tubes
    meet) the spacing is h (at most); outside, along a tube's axis, it grows linearly with the
    distance d from the core, h(d) = h min(GRADE_CAP, 1 + d / glen), points placed at equal
    steps of the integral of 1/h(s)."""
    pts = [breaks[0]]
    for lo, hi in itertools.pairwise(breaks):
        if lo >= core - 1e-12 or hi <= -core + 1e-12:
            s = np.linspace(lo, hi, 2001)
            d = np.abs(s) - core
            w = 1.0 / (h * np.minimum(GRADE_CAP, 1.0 + np.maximum(d, 0.0) / glen))
            cum = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(s))])
            n = max(1, math.ceil(cum[-1] - 1e-9))
            pts.extend(np.interp(cum[-1] * np.arange(1, n + 1) / n, cum, s))
        else:
            n = max(1, math.ceil((hi - lo) / h - 1e-9))
            pts.extend(lo + (hi - lo) * np.arange(1, n + 1) / n)
        pts[-1] = hi
    return np.array(pts)


def shell_mesh(struct, n_across):
    """Nodes (grid-index key -> xyz), quads (4 node keys, thickness) for a mesh with n_across
    elements across the narrowest wall."""
    plates, bps = _plates(struct)
    bmin = min(a["tube"]["b_mid"] for a in struct["arms"])
    h = bmin / n_across
    core = max(a["tube"]["b_mid"] for a in struct["arms"]) / 2
    grids = [_grid(b, h, core, GRADE_LEN * bmin) for b in bps]

    def idx(ax, v):
        i = int(np.argmin(np.abs(grids[ax] - v)))
        assert abs(grids[ax][i] - v) < 1e-12, (ax, v)
        return i

    nodes = {}
    quads = []
    for k, c, rng, t in plates:
        i, j = sorted(rng)
        ic = idx(k, c)
        ri = range(idx(i, rng[i][0]), idx(i, rng[i][1]))
        rj = range(idx(j, rng[j][0]), idx(j, rng[j][1]))
        for p in ri:
            for q in rj:
                keys = []
                for dp, dq in ((0, 0), (1, 0), (1, 1), (0, 1)):
                    key = [0, 0, 0]
                    key[k], key[i], key[j] = ic, p + dp, q + dq
                    key = tuple(key)
                    if key not in nodes:
                        nodes[key] = np.array([grids[0][key[0]], grids[1][key[1]], grids[2][key[2]]])
                    keys.append(key)
                quads.append((keys, t))
    return nodes, quads, h, grids


def interface_nodes(struct, arm, nodes, grids):
    """Shell-edge node keys of an arm's cross-section at its interface plane."""
    ax = arm["axis"]
    s = arm["sign"] * arm["Ls"]
    iax = int(np.argmin(np.abs(grids[ax] - s)))
    assert abs(grids[ax][iax] - s) < 1e-12
    a = arm["tube"]["b_mid"] / 2
    out = []
    for key, xyz in nodes.items():
        if key[ax] != iax:
            continue
        others = [xyz[q] for q in range(3) if q != ax]
        if max(abs(v) for v in others) <= a + 1e-12:
            out.append(key)
    return sorted(out)


# ---------------------------------------------------------------------------------------------
# The beam model (flexjoint) of a structure
# ---------------------------------------------------------------------------------------------


def _unit(axis, sign):
    e = np.zeros(3)
    e[axis] = sign
    return e


def _orient(axis):
    return [1.0, 0.0, 0.0] if axis == 2 else [0.0, 0.0, 1.0]


def beam_layout(struct):
    """Node ids, positions and element list of the beam model. Joint node 1 at the origin; arm i
    (1-based): interface node 10i+1, mid-point node 10i+2, far end 10i+3; elements 10i+1 (joint
    -> interface, inside the shell region), 10i+2, 10i+3 (the beam part)."""
    nodes = {1: np.zeros(3)}
    elems = []  # (id, n1, n2, arm index, inside?)
    for i, arm in enumerate(struct["arms"], start=1):
        e = _unit(arm["axis"], arm["sign"])
        Ls, L = arm["Ls"], arm["L"]
        nodes[10 * i + 1] = Ls * e
        nodes[10 * i + 2] = 0.5 * (Ls + L) * e
        nodes[10 * i + 3] = L * e
        elems.append((10 * i + 1, 1, 10 * i + 1, i - 1, True))
        elems.append((10 * i + 2, 10 * i + 1, 10 * i + 2, i - 1, False))
        elems.append((10 * i + 3, 10 * i + 2, 10 * i + 3, i - 1, False))
    return nodes, elems


def free_end_nodes(struct):
    return [10 * i + 3 for i, a in enumerate(struct["arms"], start=1) if a["end"] == "free"]


def sensor_labels(struct):
    """Translations and rotations at every beam node that exists in the shell truth and moves:
    the interface nodes, the mid-points of the beam parts and the free far ends."""
    labels = []
    for i, arm in enumerate(struct["arms"], start=1):
        ids = [10 * i + 1, 10 * i + 2] + ([10 * i + 3] if arm["end"] == "free" else [])
        for n in ids:
            for d in DOFS:
                labels.append((n, d))
    return labels


def make_loads(struct, rng, n_cases, F0, M0):
    cases = []
    for c in range(n_cases):
        loads = []
        for n in free_end_nodes(struct):
            f = rng.standard_normal(3) * F0
            m = rng.standard_normal(3) * M0
            for d, v in zip(DOFS, list(f) + list(m)):
                loads.append({"node": n, "dof": d, "value": float(v)})
        cases.append({"name": f"c{c + 1:02d}", "loads": loads})
    return cases


def section_id(arm):
    t = arm["tube"]
    return f"SHS{round(t['B'] * 1000)}x{t['t'] * 1000:g}"


def model_json(name, struct, cases, k_nominal=1e5):
    nodes, elems = beam_layout(struct)
    secs = {}
    for arm in struct["arms"]:
        t = arm["tube"]
        secs[section_id(arm)] = {"id": section_id(arm), "E": t["E"], "G": t["G"], "A": t["A"],
                                 "Iy": t["Iy"], "Iz": t["Iz"], "J": t["J"],
                                 "Asy": t["Asy"], "Asz": t["Asz"]}
    arms = struct["arms"]
    n_br = len(arms)
    branches = [e[0] for e in elems if e[4]]
    labels = sensor_labels(struct)
    interface = [lab for lab in labels if lab[0] % 10 == 1]
    return {
        "format": "flexjoint.model/1",
        "name": name,
        "description": struct["description"] + " Beam model of a shell-element truth (see truth.json).",
        "nodes": [{"id": n, "xyz": [float(v) for v in x]} for n, x in nodes.items()],
        "sections": list(secs.values()),
        "elements": [{"id": eid, "nodes": [n1, n2], "section": section_id(arms[ai]),
                      "orientation": _orient(arms[ai]["axis"])} for eid, n1, n2, ai, _ in elems],
        "supports": [{"node": 10 * i + 3, "fixed": list(DOFS)}
                     for i, a in enumerate(arms, start=1) if a["end"] == "clamp"],
        "joints": [{"id": "J1", "node": 1, "branches": branches, "model": "uncoupled",
                    "parameters": [k_nominal] * (3 * n_br * (n_br - 1) // 2)}],
        "load_cases": cases,
        "sensors": {
            "meas": [{"node": n, "dof": d} for n, d in labels],
            "interfaces": [{"node": n, "dof": d} for n, d in interface],
        },
    }


# ---------------------------------------------------------------------------------------------
# OpenSees
# ---------------------------------------------------------------------------------------------


def _ops():
    import openseespy.opensees as ops
    return ops


def opensees_version():
    ops = _ops()
    try:
        v = ops.version()
    except (AttributeError, RuntimeError):  # pragma: no cover (older openseespy)
        v = None
    try:
        from importlib.metadata import version
        pv = version("openseespy")
    except ImportError:  # pragma: no cover (PackageNotFoundError is an ImportError)
        pv = None
    return {"opensees": v, "openseespy": pv}


def build_opensees(struct, mode="shell", n_across=8, element="ShellDKGQ", link="beam"):
    """Build the OpenSees domain. mode "shell": shell region as shells, beam parts as
    ElasticTimoshenkoBeam, each interface beam node tied to its tube's cross-section edge nodes
    by rigidLink beam. mode "beam": everything as beams meeting rigidly at node 1 (the beam
    model with a rigid joint). Returns info."""
    ops = _ops()
    ops.wipe()
    ops.model("basic", "-ndm", 3, "-ndf", 6)
    bnodes, elems = beam_layout(struct)
    arms = struct["arms"]
    for nid, x in bnodes.items():
        if nid == 1 and mode == "shell":
            continue
        ops.node(nid, *[float(v) for v in x])
    transf = {}
    for ax in range(3):
        transf[ax] = ax + 1
        ops.geomTransf("Linear", ax + 1, *_orient(ax))
    for eid, n1, n2, ai, inside in elems:
        if inside and mode == "shell":
            continue
        t = arms[ai]["tube"]
        ops.element("ElasticTimoshenkoBeam", eid, n1, n2, t["E"], t["G"], t["A"], t["J"],
                    t["Iy"], t["Iz"], t["Asy"], t["Asz"], transf[arms[ai]["axis"]])
    info = {"mode": mode}
    if mode == "shell":
        nodes, quads, h, grids = shell_mesh(struct, n_across)
        tag = {}
        base = 100000
        for q, (key, xyz) in enumerate(sorted(nodes.items())):
            tag[key] = base + q
            ops.node(base + q, *[float(v) for v in xyz])
        secs = {}
        for _, t in quads:
            if t not in secs:
                secs[t] = len(secs) + 1
                ops.section("ElasticMembranePlateSection", secs[t], E_STEEL, NU_STEEL, t, 0.0)
        for e, (keys, t) in enumerate(quads):
            ops.element(element, base + e, *[tag[k] for k in keys], secs[t])
        n_links = 0
        for i, arm in enumerate(arms, start=1):
            for key in interface_nodes(struct, arm, nodes, grids):
                ops.rigidLink(link, 10 * i + 1, tag[key])
                n_links += 1
        info.update(h=h, n_shell_nodes=len(nodes), n_shell_elements=len(quads),
                    n_rigid_links=n_links, n_across=n_across, element=element)
    for i, arm in enumerate(arms, start=1):
        if arm["end"] == "clamp":
            ops.fix(10 * i + 3, 1, 1, 1, 1, 1, 1)
    return info


def unit_responses(struct, mode="shell", n_across=8, element="ShellDKGQ", link="beam"):
    """Flexibility block G: response at the sensor labels to a unit load on every DOF of every
    free end (columns ordered node by node, ux..rz). By linearity a load case's response is G f."""
    ops = _ops()
    t0 = time.time()
    info = build_opensees(struct, mode, n_across, element, link)
    labels = sensor_labels(struct)
    loaded = [(n, d) for n in free_end_nodes(struct) for d in range(6)]
    ops.constraints("Transformation")
    ops.numberer("RCM")
    ops.system("UmfPack")
    ops.test("NormDispIncr", 1e-12, 10)
    ops.algorithm("Linear", "-factorOnce")
    ops.integrator("LoadControl", 1.0)
    ops.analysis("Static")
    ops.timeSeries("Constant", 1)
    G = np.zeros((len(labels), len(loaded)))
    for col, (n, d) in enumerate(loaded):
        ops.pattern("Plain", col + 1, 1)
        f = [0.0] * 6
        f[d] = 1.0
        ops.load(n, *f)
        ok = ops.analyze(1)
        if ok != 0:
            raise RuntimeError(f"OpenSees analyze failed ({mode}, n={n_across})")
        for r, (nn, dd) in enumerate(labels):
            G[r, col] = ops.nodeDisp(nn, DOFS.index(dd) + 1)
        ops.remove("loadPattern", col + 1)
        ops.reset()
    ops.wipe()
    info["seconds"] = time.time() - t0
    return G, loaded, info


def load_matrix(struct, cases):
    loaded = [(n, d) for n in free_end_nodes(struct) for d in range(6)]
    pos = {(n, DOFS[d]): q for q, (n, d) in enumerate(loaded)}
    F = np.zeros((len(loaded), len(cases)))
    for c, case in enumerate(cases):
        for ld in case["loads"]:
            F[pos[(ld["node"], ld["dof"])], c] += ld["value"]
    return F


# ---------------------------------------------------------------------------------------------
# Convergence
# ---------------------------------------------------------------------------------------------


def _kinds(labels):
    tr = np.array([d[0] == "u" for _, d in labels])
    return {"translations": tr, "rotations": ~tr}


def rel_change(Ya, Yb, labels):
    """Per kind (translations, rotations): "norm", max over load cases of ||Ya - Yb|| / ||Yb||
    over the sensors; "all_cases", the same over all cases at once (Frobenius); "component",
    the largest change of one reading relative to the reading, over readings >= 5 % of the
    case's largest of that kind."""
    out = {}
    for kind, msk in _kinds(labels).items():
        a, b = Ya[msk], Yb[msk]
        norm = np.linalg.norm(a - b, axis=0) / np.linalg.norm(b, axis=0)
        big = np.abs(b) >= 0.05 * np.abs(b).max(axis=0, keepdims=True)
        comp = np.abs(a - b)[big] / np.abs(b)[big]
        out[kind] = {"norm": float(norm.max()), "component": float(comp.max()),
                     "all_cases": float(np.linalg.norm(a - b) / np.linalg.norm(b))}
    return out


def convergence(struct, cases, levels, element="ShellDKGQ", verbose=True):
    labels = sensor_labels(struct)
    F = load_matrix(struct, cases)
    Gb, _, _ = unit_responses(struct, "beam")
    Yb = Gb @ F
    Y, infos = {}, {}
    for n in levels:
        G, _, info = unit_responses(struct, "shell", n, element)
        Y[n] = G @ F
        info["response_norms"] = {k: float(np.linalg.norm(Y[n][m])) for k, m in _kinds(labels).items()}
        infos[n] = info
        if verbose:
            print(f"    n={n:3d} h={info['h'] * 1000:.2f} mm  {info['n_shell_elements']} shells  "
                  f"{info['seconds']:.1f} s", flush=True)
    table = []
    for a, b in itertools.pairwise(levels):
        ch = rel_change(Y[a], Y[b], labels)
        chj = rel_change(Y[a] - Yb, Y[b] - Yb, labels)
        table.append({"from": a, "to": b, "h_from": infos[a]["h"], "h_to": infos[b]["h"],
                      "response_change": ch, "joint_part_change": chj,
                      "criterion": max(ch["translations"]["norm"], ch["rotations"]["norm"])})
    # how much the shell joint differs from the rigid all-beam model at all
    gap = {k: float((np.linalg.norm((Y[levels[-1]] - Yb)[m], axis=0) / np.linalg.norm(Yb[m], axis=0)).max())
           for k, m in _kinds(labels).items()}
    converged = [row["from"] for row in table if row["criterion"] < CONV_TOL]
    return {"levels": list(levels), "meshes": {str(n): infos[n] for n in levels}, "table": table,
            "threshold": CONV_TOL, "converged_level": converged[0] if converged else None,
            "shell_vs_rigid_beam_gap": gap}, Y, Yb


# ---------------------------------------------------------------------------------------------
# Output
# ---------------------------------------------------------------------------------------------


def sigmas(labels, Y):
    S = NOISE * np.abs(Y)
    for msk in _kinds(labels).values():
        floor = SIGMA_FLOOR_REL * np.abs(Y[msk]).max()
        S[msk] = np.maximum(S[msk], floor)
    return S


def write_csv(path, labels, cases, Y, S):
    with open(path, "w") as f:
        f.write("case,node,branch,dof,value,sigma\n")
        for c, case in enumerate(cases):
            f.writelines(f"{case['name']},{n},,{d},{Y[r, c]:.17e},{S[r, c]:.17e}\n" for r, (n, d) in enumerate(labels))


def _round(o):
    if isinstance(o, dict):
        return {k: _round(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_round(v) for v in o]
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, (np.integer,)):
        return int(o)
    return o


def generate(out, seed=1, levels=None, names=None, n_cases=N_CASES, all_beam=False,
             element="ShellDKGQ", verbose=True):
    os.makedirs(out, exist_ok=True)
    structs = structures()
    names = names or list(structs)
    conv_all = {}
    for si, name in enumerate(structs):
        if name not in names:
            continue
        struct = structs[name]
        if verbose:
            print(f"{name}:", flush=True)
        rng = np.random.default_rng([seed, si, 1])
        F0, M0 = 500.0, 50.0
        cases = make_loads(struct, rng, n_cases, F0, M0)
        labels = sensor_labels(struct)
        if all_beam:
            Gb, _, _ = unit_responses(struct, "beam")
            Y = Gb @ load_matrix(struct, cases)
            conv = None
            chosen = None
        else:
            lv = tuple(levels or struct.get("levels", LEVELS))
            conv, Ys, _ = convergence(struct, cases, lv, element, verbose)
            chosen = lv[-1]
            Y = Ys[chosen]
        S = sigmas(labels, Y)
        noise_rng = np.random.default_rng([seed, si, 2])
        Ym = Y + S * noise_rng.standard_normal(Y.shape)
        d = os.path.join(out, name)
        os.makedirs(d, exist_ok=True)
        with open(os.path.join(d, "model.json"), "w") as f:
            json.dump(model_json(name, struct, cases), f, indent=1)
        write_csv(os.path.join(d, "exact.csv"), labels, cases, Y, S)
        write_csv(os.path.join(d, "meas.csv"), labels, cases, Ym, S)
        truth = {
            "structure": name,
            "kind": struct["kind"],
            "description": struct["description"],
            "truth_model": "beam (all-beam, rigid joint)" if all_beam else
                           f"OpenSees {element} shells (ElasticMembranePlateSection) in the shell "
                           "region, ElasticTimoshenkoBeam beyond, rigidLink beam couplings",
            "material": {"E": E_STEEL, "nu": NU_STEEL, "G": G_STEEL},
            "arms": [{
                "arm": i, "name": a["name"], "direction": _unit(a["axis"], a["sign"]).tolist(),
                "joint_branch_element": 10 * i + 1,
                "interface_node": 10 * i + 1, "mid_node": 10 * i + 2, "end_node": 10 * i + 3,
                "end": a["end"], "shell_length_from_centre": a["Ls"], "length_from_centre": a["L"],
                "section_id": section_id(a),
                "tube": {"outer_width": a["tube"]["B"], "wall": a["tube"]["t"],
                         "midline_width": a["tube"]["b_mid"]},
                "section": {k: a["tube"][k] for k in ("A", "Iy", "Iz", "J", "Asy", "Asz")},
            } for i, a in enumerate(struct["arms"], start=1)],
            "joint_node": 1,
            "loads": {"cases": n_cases, "force_std_N": F0, "moment_std_Nm": M0,
                      "rule": "every free far-end node, every load case: 3 forces ~ N(0, F0^2) "
                              "and 3 moments ~ N(0, M0^2), global axes",
                      "rng": f"numpy default_rng([seed, {si}, 1])"},
            "noise": {"relative": NOISE, "sigma_floor": f"{SIGMA_FLOOR_REL:g} x max |value| of the "
                      "same kind (translations / rotations) in the file",
                      "rng": f"numpy default_rng([seed, {si}, 2])"},
            "seed": seed,
            "sensors": [{"node": n, "dof": dd} for n, dd in labels],
            "mesh_chosen": None if conv is None else {"n_across": chosen, **conv["meshes"][str(chosen)]},
            "convergence": conv,
            "opensees": opensees_version(),
        }
        with open(os.path.join(d, "truth.json"), "w") as f:
            json.dump(_round(truth), f, indent=1)
        if conv is not None:
            conv_all[name] = conv
        if verbose and conv is not None:
            for row in conv["table"]:
                rc, jc = row["response_change"], row["joint_part_change"]
                print(f"    {row['from']:>3} -> {row['to']:<3}: response change "
                      f"tr {rc['translations']['norm']:.2e} rot {rc['rotations']['norm']:.2e}; "
                      f"joint part tr {jc['translations']['norm']:.2e} rot {jc['rotations']['norm']:.2e}")
            print(f"    shell vs rigid-beam gap: {conv['shell_vs_rigid_beam_gap']}")
    if conv_all:
        path = os.path.join(out, "convergence.json")
        old = {}
        if os.path.exists(path):
            with open(path) as f:
                old = json.load(f)
        old.update(_round(conv_all))
        with open(path, "w") as f:
            json.dump(old, f, indent=1)
    check_files(out, [n for n in structs if n in names])


def check_files(out, names):
    """The written files load with flexjoint (only a format check)."""
    try:
        import flexjoint as fj
    except ImportError:  # pragma: no cover
        return
    for name in names:
        d = os.path.join(out, name)
        fj.load(os.path.join(d, "model.json"))
        fj.read_csv(os.path.join(d, "exact.csv"))
        fj.read_csv(os.path.join(d, "meas.csv"))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", required=True)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--levels", default=None,
                   help="elements across the narrowest wall, coarse to fine, e.g. 4,8,16 (data: "
                        "the finest); default: each structure's own levels")
    p.add_argument("--structures", default=None, help="comma-separated subset of "
                   + ",".join(structures()))
    p.add_argument("--cases", type=int, default=N_CASES)
    p.add_argument("--all-beam", action="store_true",
                   help="truth = the all-beam OpenSees model with a rigid joint (validation)")
    p.add_argument("--element", default="ShellDKGQ", choices=["ShellMITC4", "ShellDKGQ"])
    a = p.parse_args(argv)
    levels = tuple(int(v) for v in a.levels.split(",")) if a.levels else None
    names = a.structures.split(",") if a.structures else None
    generate(a.out, a.seed, levels, names, a.cases, a.all_beam, a.element)


if __name__ == "__main__":
    sys.exit(main())
