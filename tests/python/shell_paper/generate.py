"""Shell-element truths of welded joints in whole frames, in the paper's layout (issue 24 item 4).

Four structures (the paper's cube, a ladder chassis, a two-storey frame, the bundled car), each
with ONE welded joint region modelled with shell elements (OpenSeesPy ShellDKGQ) and beams
(ElasticTimoshenkoBeam) everywhere else, tied by rigidLink beam at the region's edge. Loads at
the far ends of the joint's branch members, readings at the joint (the paper's section VI
layout) or a rig layout; two flexjoint beam models per structure (with interface nodes / whole
members); control cases (all-beam truth, added known effects) listed in manifest.json.

Written without reading flexjoint's identification, diagnosis, joint or design code. Every
truth comes from OpenSeesPy; flexjoint is used only to check that the written files load.

    python tests/python/shell_paper/generate.py --out /work/shell-paper-data --seed 1

See README.md in this folder for every choice and its limits.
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

DOFS = ("ux", "uy", "uz", "rx", "ry", "rz")
N_CASES = 12
NOISE = 0.05
NOISE_LOW = 0.01
SIGMA_FLOOR_REL = 1e-4  # floor: 1e-4 x the largest |value| of the same kind in the case set
CONV_TOL = 0.01
E_FACTOR = 0.75  # member-stiffness control: E and G of one member away from the joint x 0.75
LOAD_SCALE = 0.9  # load-cell control: every applied load is 0.9 x the load in model.json
LAYOUT_CODE = {"paper": 0, "paper_away": 1, "rig": 2}
K_NOMINAL_ALPHA = 25.0  # nominal springs: 25 E I / L (EC3's rigid-joint classification bound)


# ---------------------------------------------------------------------------------------------
# Sections
# ---------------------------------------------------------------------------------------------


def _shear_area(ws, wn, t, along):
    """Thin-walled shear area of a closed rectangular tube (mid-line widths ws, wn, uniform t)
    for shear along `along` ('s' or 'n'), from the shear-flow strain energy:
    A_s = V^2 / int(q^2 / t), q from the open-section formula started where the contour crosses
    the load axis (q = 0 there by symmetry)."""
    if along == "n":
        ws, wn = wn, ws  # shear along the second width: swap
    # shear V along s; I about the n axis: int s^2 dA
    Ival = t * ws**3 / 6 + t * wn * ws**2 / 2
    # quarter contour from (s = ws/2, n = 0), where q = 0 by symmetry, up the wall s = ws/2 to
    # the corner (ws/2, wn/2), then along the wall n = wn/2 to s = 0 (q largest there)
    npts = 4001
    v = np.linspace(0, wn / 2, npts)
    q1 = (t / Ival) * (ws / 2) * v
    u = np.linspace(0, ws / 2, npts)
    q2 = q1[-1] + (t / Ival) * ((ws / 2) ** 2 - (ws / 2 - u) ** 2) / 2
    e = np.trapezoid(q1**2, v) + np.trapezoid(q2**2, u)
    return 1.0 / (4 * e / t)


def rect_tube(wy, wz, t, E, nu, name):
    """Thin-walled rectangular tube, mid-line widths wy (along member local y) and wz (local z),
    wall t, sharp corners.  A = 2 t (wy + wz); Iz = int y^2 = t wy^3/6 + t wz wy^2/2;
    Iy = int z^2 = t wz^3/6 + t wy wz^2/2 (walls' own t^3 terms neglected); J = Bredt
    4 (wy wz)^2 t / (2 (wy + wz)); Asy, Asz thin-walled shear-flow energy."""
    G = E / (2 * (1 + nu))
    return {"id": name, "E": E, "G": G, "nu": nu, "t": t, "wy": wy, "wz": wz,
            "A": 2 * t * (wy + wz),
            "Iy": t * wz**3 / 6 + t * wy * wz**2 / 2,
            "Iz": t * wy**3 / 6 + t * wz * wy**2 / 2,
            "J": 2 * (wy * wz) ** 2 * t / (wy + wz),
            "Asy": _shear_area(wy, wz, t, "s"), "Asz": _shear_area(wy, wz, t, "n")}


def square_tube(B, t, E, nu):
    b = B - t
    return rect_tube(b, b, t, E, nu, f"SHS{round(B * 1000)}x{t * 1000:g}")


# ---------------------------------------------------------------------------------------------
# Structures
# ---------------------------------------------------------------------------------------------
#
# A structure: beam nodes {id: xyz}, members [(id, n1, n2, section id, vecxz)], sections,
# supports {node: fixed dofs}, and one shell joint:
#   node: the joint node (centre-line intersection), kind "corner" (equal square tubes, arms
#   along +local axes) or "T" (through chord along local x, branch along +local y),
#   R: 3x3 signed permutation, columns = the global images of the local axes,
#   arms: [(local axis, sign, member id, Ls)] (Ls: shell region length from the joint node),
#   tubes in local terms: half-widths per local axis.
# Members are listed with the joint node first or second; the branch members are those at the
# joint node. "controls": member scaled in the member-stiffness control.


def _R(*cols):
    R = np.array(cols, dtype=float).T
    assert abs(abs(np.linalg.det(R)) - 1) < 1e-12
    return R


def structures():
    out = {}
    # --- the paper's cube (Table 1, Fig. 3); geometry = flexjoint's bundled cube -----------
    E, nu = 200e9, 0.25  # Table 1: E = 200 GPa, G = 80 GPa -> nu = 0.25
    cube_t = square_tube(0.025, 0.0015, E, nu)
    X = {1: (0, 0, 0), 2: (0.2, 0, 0), 3: (0.2, 0.2, 0), 4: (0, 0.2, 0), 5: (0, 0, 0.2),
         6: (0.2, 0, 0.2), 7: (0.2, 0.2, 0.2), 8: (0, 0.2, 0.2)}
    conn = [(1, 1, 2), (2, 2, 3), (3, 3, 4), (4, 4, 1), (5, 5, 6), (6, 6, 7), (7, 7, 8), (8, 8, 5),
            (9, 1, 5), (10, 2, 6), (11, 3, 7), (12, 4, 8)]
    out["cube"] = {
        "description": "The paper's cube frame (section VI-A, Fig. 3): 0.2 m members, node 1 "
                       "clamped, welded corner joint at node 7 (branches 6, 7, 11). Members "
                       "SHS 25x1.5 (steel-like E = 200 GPa, G = 80 GPa as Table 1).",
        "nodes": X, "sections": [cube_t],
        "members": [(i, a, b, cube_t["id"], [1.0, 0.0, 0.0] if i >= 9 else [0.0, 0.0, 1.0])
                    for i, a, b in conn],
        "supports": {1: list(DOFS)},
        "joint": {"node": 7, "kind": "corner", "R": _R((-1, 0, 0), (0, -1, 0), (0, 0, -1)),
                  "tube": cube_t, "branches": [6, 7, 11],
                  # local +x -> global -x: member 7 (7-8); +y -> -y: member 6; +z -> -z: 11
                  "arms": [(0, 1, 7, 0.05), (1, 1, 6, 0.05), (2, 1, 11, 0.05)]},
        "levels": (4, 8, 16, 32),
        "E_member": 1, "F0": 100.0, "M0": 10.0,
        "rig": {"translations": [2, 3, 4, 5, 6, 8], "inclinometers": [(7, 6, "rz"), (7, 11, "rx"), (8, None, "ry")]},
    }
    # --- ladder chassis --------------------------------------------------------------------
    E, nu = 210e9, 0.3
    rail = square_tube(0.080, 0.003, E, nu)
    cross = square_tube(0.050, 0.002, E, nu)
    X = {}
    for i, x in enumerate((0.0, 1.0, 2.0, 3.0)):
        X[1 + i] = (x, 0.0, 0.0)
        X[5 + i] = (x, 0.8, 0.0)
    mem = [(1, 1, 2, rail["id"]), (2, 2, 3, rail["id"]), (3, 3, 4, rail["id"]),
           (4, 5, 6, rail["id"]), (5, 6, 7, rail["id"]), (6, 7, 8, rail["id"]),
           (7, 1, 5, cross["id"]), (8, 2, 6, cross["id"]), (9, 3, 7, cross["id"]),
           (10, 4, 8, cross["id"])]
    out["ladder"] = {
        "description": "Ladder chassis: two side rails SHS 80x3 (y = 0 and 0.8 m, x = 0..3 m), "
                       "four cross members SHS 50x2 at x = 0, 1, 2, 3 m, welded onto the rails' "
                       "inner faces; the T joint at node 2 (x = 1 m, rail y = 0) shell-modelled. "
                       "Supports at the rail ends: node 1 ux uy uz, node 4 uy uz, nodes 5, 8 uz.",
        "nodes": X, "sections": [rail, cross],
        "members": [(i, a, b, s, [0.0, 0.0, 1.0]) for i, a, b, s in mem],
        "supports": {1: ["ux", "uy", "uz"], 4: ["uy", "uz"], 5: ["uz"], 8: ["uz"]},
        "joint": {"node": 2, "kind": "T", "R": _R((1, 0, 0), (0, 1, 0), (0, 0, 1)),
                  "chord": rail, "branch_tube": cross, "branches": [1, 2, 8],
                  "arms": [(0, -1, 1, 0.16), (0, 1, 2, 0.16), (1, 1, 8, 0.14)]},
        "levels": (4, 8, 16),
        "E_member": 5, "F0": 500.0, "M0": 50.0,
        "rig": {"translations": [1, 3, 4, 5, 6, 7, 8], "inclinometers": [(2, 8, "rx"), (3, None, "ry")]},
    }
    # --- two-storey frame --------------------------------------------------------------------
    col = square_tube(0.080, 0.003, E, nu)
    X = {1: (0, 0, 0), 2: (0, 0, 1.5), 3: (0, 0, 3.0), 4: (2.0, 0, 0), 5: (2.0, 0, 1.5), 6: (2.0, 0, 3.0)}
    mem = [(1, 1, 2), (2, 2, 3), (3, 4, 5), (4, 5, 6), (5, 2, 5), (6, 3, 6)]
    out["twostorey"] = {
        "description": "Two-storey one-bay frame in the x-z plane: columns at x = 0 and 2 m, "
                       "floors at z = 1.5 and 3.0 m, all SHS 80x3, column bases clamped; the "
                       "welded (mitred, unstiffened) knee at the top-left corner, node 3, "
                       "shell-modelled.",
        "nodes": X, "sections": [col],
        "members": [(i, a, b, col["id"], [1.0, 0.0, 0.0] if i <= 4 else [0.0, 0.0, 1.0])
                    for i, a, b in mem],
        "supports": {1: list(DOFS), 4: list(DOFS)},
        # local +x -> global +x (beam 6, 3-6); local +y -> global -z (column 2, 2-3)
        "joint": {"node": 3, "kind": "corner", "R": _R((1, 0, 0), (0, 0, -1), (0, 1, 0)),
                  "tube": col, "branches": [2, 6],
                  "arms": [(0, 1, 6, 0.19), (1, 1, 2, 0.19)]},
        "levels": (4, 8, 16, 32),
        "E_member": 3, "F0": 500.0, "M0": 50.0,
        "rig": {"translations": [2, 5, 6], "inclinometers": [(3, 2, "ry"), (6, None, "ry")]},
    }
    return out


def straight_control(tube, Ls=0.15, L=0.6, vecxz=(0.0, 0.0, 1.0)):
    """A straight tube along x, clamped at x = -L, free at x = +L, with a shell region
    |x| <= Ls around node 2: what the shell tube and its rigid-link couplings do alone."""
    return {"description": "straight control tube", "nodes": {1: (-L, 0, 0), 2: (0, 0, 0), 3: (L, 0, 0)},
            "sections": [tube], "members": [(1, 1, 2, tube["id"], list(vecxz)), (2, 2, 3, tube["id"], list(vecxz))],
            "supports": {1: list(DOFS)},
            "joint": {"node": 2, "kind": "straight", "R": _R((1, 0, 0), (0, 1, 0), (0, 0, 1)),
                      "chord": tube, "branches": [1, 2], "arms": [(0, -1, 1, Ls), (0, 1, 2, Ls)]},
            "levels": (4, 8), "E_member": None, "F0": 1.0, "M0": 1.0,
            "rig": {"translations": [3], "inclinometers": []}}


def add_car(out):
    """The bundled car (flexjoint's example), joint J1 at node 12 (left B-pillar foot): the sill
    (through chord along x) and the B-pillar (+z). Its one section is replaced by the thin-walled
    rectangular tube that reproduces Table 3's A, Iy, Iz (J then follows Bredt)."""
    import flexjoint as fj

    m = json.loads(fj.example("car").to_json())
    sec = m["sections"][0]
    E, G = sec["E"], sec["G"]
    nu = E / (2 * G) - 1
    # strong axis (Iz = int y^2, member local y = global y for sills and pillars): wide wall wy
    wy, wz, t = 0.14222, 0.05208, 0.000769
    tube = rect_tube(wy, wz, t, E, nu, "car_tube")
    X = {n["id"]: tuple(n["xyz"]) for n in m["nodes"]}
    members = [(e["id"], e["nodes"][0], e["nodes"][1], "car_tube", e.get("orientation") or [0.0, 0.0, 1.0])
               for e in m["elements"]]
    sup = {s["node"]: s["fixed"] for s in m["supports"]}
    # chord local x = global x, branch local +y = global +z, local z = x cross y = -global y
    out["car"] = {
        "description": "flexjoint's bundled car (paper section VI-B, Fig. 7), joint J1 at node "
                       "12 (left B-pillar foot: sill 16 (front), 17 (rear), pillar 19) as a "
                       "shell region; every member the thin-walled rectangular tube "
                       "142.2 x 52.1 x 0.77 mm (mid-line) that reproduces Table 3's A, Iy, Iz.",
        "nodes": X, "sections": [tube], "members": members, "supports": sup,
        "joint": {"node": 12, "kind": "T", "R": _R((1, 0, 0), (0, 0, 1), (0, -1, 0)),
                  "chord": tube, "branch_tube": tube, "branches": [16, 19, 17],
                  "arms": [(0, -1, 16, 0.15), (0, 1, 17, 0.15), (1, 1, 19, 0.15)],
                  "spot_welds": True},
        "levels": (4, 8, 16),
        "E_member": 40, "F0": 500.0, "M0": 50.0,
        "rig": {"translations": [11, 13, 15, 14, 10, 20], "inclinometers": [(12, 19, "rx"), (15, None, "ry")]},
        "car_section_table3": sec,
    }
    return out


# ---------------------------------------------------------------------------------------------
# Shell mesh in the joint's local frame (one global tensor grid, nodes keyed by grid indices)
# ---------------------------------------------------------------------------------------------


def _local_half_widths(tube, member_axis_local, R, vecxz):
    """Half mid-line widths of a member's tube along the joint's local axes (dict axis -> a)."""
    ex = R[:, member_axis_local]
    y = np.cross(np.asarray(vecxz, float), ex)
    y /= np.linalg.norm(y)
    z = np.cross(ex, y)
    out = {}
    for k in range(3):
        if k == member_axis_local:
            continue
        ek = R[:, k]
        if abs(abs(ek @ y) - 1) < 1e-9:
            out[k] = tube["wy"] / 2
        elif abs(abs(ek @ z) - 1) < 1e-9:
            out[k] = tube["wz"] / 2
        else:
            raise ValueError("member axes not aligned with the joint frame")
    return out


def joint_plates(S):
    """Plates (k, c, {axis: (lo, hi)}, t, part) in the joint's local frame, extra breakpoints,
    and spot-weld patches [(k, c, {axis: (lo, hi)})] (part 1 tied to part 0 over each patch)."""
    J = S["joint"]
    R = J["R"]
    vec = {m[0]: m[4] for m in S["members"]}
    plates, extra, spots = [], [[], [], []], []
    if J["kind"] == "corner":
        tube = J["tube"]
        hw = [_local_half_widths(tube, ax, R, vec[mid]) for ax, _s, mid, _L in J["arms"]]
        a = hw[0][next(iter(hw[0]))]
        assert all(abs(v - a) < 1e-15 for h in hw for v in h.values()), "corner: square tubes"
        t = tube["t"]
        Ls = {ax: L for ax, s, _m, L in J["arms"]}
        assert all(s > 0 for _a, s, _m, _L in J["arms"])
        for k in range(3):
            for s in (-1, 1):
                if s > 0 and k in Ls:
                    continue
                i, j = [q for q in range(3) if q != k]
                plates.append((k, s * a, {i: (-a, a), j: (-a, a)}, t, 0))
        for m, L in Ls.items():
            for k in range(3):
                if k == m:
                    continue
                third = 3 - m - k
                for s in (-1, 1):
                    plates.append((k, s * a, {m: (a, L), third: (-a, a)}, t, 0))
    elif J["kind"] in ("T", "straight"):
        ch = J["chord"]
        arms = J["arms"]
        cm = next(m for m in arms if m[0] == 0)
        c = _local_half_widths(ch, 0, R, vec[cm[2]])  # {1: cy, 2: cz}
        cy, cz = c[1], c[2]
        xlo = -next(m for m in arms if m[0] == 0 and m[1] < 0)[3]
        xhi = next(m for m in arms if m[0] == 0 and m[1] > 0)[3]
        t0 = ch["t"]
        for s in (-1, 1):
            plates.append((1, s * cy, {0: (xlo, xhi), 2: (-cz, cz)}, t0, 0))
            plates.append((2, s * cz, {0: (xlo, xhi), 1: (-cy, cy)}, t0, 0))
        if J["kind"] == "straight":  # control: a straight tube, no branch
            return plates, extra, spots
        br = J["branch_tube"]
        bm = next(m for m in arms if m[0] == 1)
        b = _local_half_widths(br, 1, R, vec[bm[2]])  # {0: bx, 2: bz}
        bx, bz = b[0], b[2]
        assert bz <= cz + 1e-15
        Lb = bm[3]
        t1 = br["t"]
        spot = J.get("spot_welds", False)
        p = 1 if spot else 0
        for s in (-1, 1):
            plates.append((0, s * bx, {1: (cy, Lb), 2: (-bz, bz)}, t1, p))
            plates.append((2, s * bz, {1: (cy, Lb), 0: (-bx, bx)}, t1, p))
        if spot:
            # flanges (part 1) of the pillar: the x walls fold outwards onto the chord face y = cy
            # (width F); the z walls (flush with the chord's side walls when bz = cz) continue
            # down over the chord's side walls (depth F). Spot welds: square patches of side D at
            # pitch P along the flanges' centre lines, each a rigid tie of part 1 to part 0.
            F, D, P = J.get("flange", 0.02), J.get("spot_d", 0.006), J.get("pitch", 0.03)
            J["spot_rule"] = {"flange_width": F, "spot_patch_side": D, "pitch": P}
            for s in (-1, 1):
                plates.append((1, cy, {0: tuple(sorted((s * bx, s * (bx + F)))), 2: (-bz, bz)}, t1, 1))
                assert abs(bz - cz) < 1e-12, "spot-welded T: flush pillar only"
                plates.append((2, s * cz, {1: (cy - F, cy), 0: (-bx, bx)}, t1, 1))
            nz = max(1, round(2 * bz / P))
            zc = [-bz + 2 * bz * (i + 0.5) / nz for i in range(nz)]
            nx = max(1, round(2 * bx / P))
            xc = [-bx + 2 * bx * (i + 0.5) / nx for i in range(nx)]
            for s in (-1, 1):
                xm = s * (bx + F / 2)
                for z0 in zc:
                    spots.append((1, cy, {0: (xm - D / 2, xm + D / 2), 2: (z0 - D / 2, z0 + D / 2)}))
                for x0 in xc:
                    spots.append((2, s * cz, {1: (cy - F / 2 - D / 2, cy - F / 2 + D / 2),
                                              0: (x0 - D / 2, x0 + D / 2)}))
            for _k, _c, rng in spots:
                for ax, (lo, hi) in rng.items():
                    extra[ax] += [lo, hi]
    else:
        raise ValueError(J["kind"])
    return plates, extra, spots


GRADE_CAP = 3.0
GRADE_LEN = 1.0


def _grid(breaks, h, core, glen):
    """As tests/python/shell_joints: spacing h in the core |s| <= core, growing linearly with
    the distance d from it, h min(GRADE_CAP, 1 + d/glen), outside."""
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


def shell_mesh(S, n_across):
    """Nodes {(part, i, j, k): local xyz}, quads [(4 keys, t)], h, grids, spot ties [(key0, key1)]
    for n_across elements across the narrowest wall."""
    plates, extra, spots = joint_plates(S)
    bps = [set(), set(), set()]
    widths = []
    for k, c, rng, _t, _p in plates:
        bps[k].add(round(c, 12))
        for ax, (lo, hi) in rng.items():
            bps[ax].update((round(lo, 12), round(hi, 12)))
            if hi - lo < 0.5 and lo * hi < 0:  # a wall across the tube (spans the centre line)
                widths.append(hi - lo)
    for ax in range(3):
        bps[ax].update(round(v, 12) for v in extra[ax])
    bmin = min(widths)
    h = bmin / n_across
    core = max(widths) / 2
    grids = [_grid(sorted(b), h, core, GRADE_LEN * bmin) for b in bps]

    def idx(ax, v):
        i = int(np.argmin(np.abs(grids[ax] - v)))
        assert abs(grids[ax][i] - v) < 1e-9, (ax, v)
        return i

    nodes, quads = {}, []
    for k, c, rng, t, part in plates:
        i, j = sorted(rng)
        ic = idx(k, c)
        for p in range(idx(i, rng[i][0]), idx(i, rng[i][1])):
            for q in range(idx(j, rng[j][0]), idx(j, rng[j][1])):
                keys = []
                for dp, dq in ((0, 0), (1, 0), (1, 1), (0, 1)):
                    key = [0, 0, 0]
                    key[k], key[i], key[j] = ic, p + dp, q + dq
                    key = (part, *key)
                    if key not in nodes:
                        nodes[key] = np.array([grids[0][key[1]], grids[1][key[2]], grids[2][key[3]]])
                    keys.append(key)
                quads.append((keys, t))
    ties = []
    for k, c, rng in spots:
        i, j = sorted(rng)
        ic = idx(k, c)
        for p in range(idx(i, rng[i][0]), idx(i, rng[i][1]) + 1):
            for q in range(idx(j, rng[j][0]), idx(j, rng[j][1]) + 1):
                key = [0, 0, 0]
                key[k], key[i], key[j] = ic, p, q
                k0, k1 = (0, *key), (1, *key)
                assert k0 in nodes and k1 in nodes, (k0, k1)
                ties.append((k0, k1))
    return nodes, quads, h, grids, ties


def interface_keys(S, arm, nodes, grids):
    """Shell node keys of an arm's tube cross-section edge at its interface plane."""
    ax, sign, _mid, Ls = arm
    iax = int(np.argmin(np.abs(grids[ax] - sign * Ls)))
    assert abs(grids[ax][iax] - sign * Ls) < 1e-12
    J = S["joint"]
    if J["kind"] == "corner":
        lim = {k: J["tube"]["wy"] / 2 for k in range(3) if k != ax}
    else:
        vec = {m[0]: m[4] for m in S["members"]}
        tube = J["chord"] if ax == 0 else J["branch_tube"]
        lim = _local_half_widths(tube, ax, J["R"], vec[arm[2]])
    part = 1 if (J.get("spot_welds") and ax == 1) else 0
    out = []
    for key, xyz in nodes.items():
        if key[0] != part or key[1 + ax] != iax:
            continue
        if all(abs(xyz[k]) <= lim[k] + 1e-12 for k in lim):
            out.append(key)
    return sorted(out)


# ---------------------------------------------------------------------------------------------
# Beam models (flexjoint) of a structure
# ---------------------------------------------------------------------------------------------

IFACE_BASE = 900  # interface node of branch member m: node 900 + m; inside element 900 + m


def branch_info(S):
    """Per branch (in the joint's branch order): member id, far node, direction (global),
    region length, interface node id and position."""
    J = S["joint"]
    P = np.array(S["nodes"][J["node"]], float)
    mem = {m[0]: m for m in S["members"]}
    out = []
    for mid in J["branches"]:
        ax, sign, _m, Ls = next(a for a in J["arms"] if a[2] == mid)
        _, n1, n2, _s, _v = mem[mid]
        far = n2 if n1 == J["node"] else n1
        d = J["R"][:, ax] * sign
        Xf = np.array(S["nodes"][far], float)
        L = float(np.linalg.norm(Xf - P))
        assert np.allclose((Xf - P) / L, d), (mid, d)
        out.append({"member": mid, "far": far, "dir": d, "Ls": Ls, "L": L, "arm": (ax, sign, mid, Ls),
                    "iface": IFACE_BASE + mid, "X_iface": P + Ls * d})
    return out


def beam_elements(S, variant):
    """(id, n1, n2, section, vecxz) for variant 'coarse' (whole members) or 'iface' (branch
    member m split at its interface node 900+m: element 900+m joint -> interface, element m
    interface -> far end)."""
    J = S["joint"]
    br = {b["member"]: b for b in branch_info(S)}
    out = []
    for mid, n1, n2, sec, vec in S["members"]:
        if variant == "iface" and mid in br:
            b = br[mid]
            out.append((IFACE_BASE + mid, J["node"], b["iface"], sec, vec))
            out.append((mid, b["iface"], b["far"], sec, vec))
        else:
            out.append((mid, n1, n2, sec, vec))
    return out


def beam_nodes(S, variant):
    X = {k: np.array(v, float) for k, v in S["nodes"].items()}
    if variant == "iface":
        for b in branch_info(S):
            X[b["iface"]] = b["X_iface"]
    return X


def joint_branch_ids(S, variant):
    return [(IFACE_BASE + m if variant == "iface" else m) for m in S["joint"]["branches"]]


def nominal_springs(S):
    """The beam engineer's springs: 25 E I / L of the weakest branch (EC3's bound above which
    a joint counts as rigid), all 3 C(n,2) springs equal."""
    secs = {s["id"]: s for s in S["sections"]}
    mem = {m[0]: m for m in S["members"]}
    vals = []
    for b in branch_info(S):
        s = secs[mem[b["member"]][3]]
        vals.append(K_NOMINAL_ALPHA * s["E"] * min(s["Iy"], s["Iz"]) / b["L"])
    n = len(S["joint"]["branches"])
    return float(min(vals)), 3 * n * (n - 1) // 2


def loaded_dofs(S):
    """(node, dof index) of every unfixed DOF at the far ends of the joint's branch members."""
    out = []
    for b in branch_info(S):
        fixed = S["supports"].get(b["far"], [])
        out += [(b["far"], d) for d in range(6) if DOFS[d] not in fixed]
    return out


def make_cases(S, rng, n_cases):
    loaded = loaded_dofs(S)
    F = np.zeros((len(loaded), n_cases))
    for c in range(n_cases):
        for r, (_n, d) in enumerate(loaded):
            F[r, c] = rng.standard_normal() * (S["F0"] if d < 3 else S["M0"])
    return loaded, F


def cases_json(loaded, F, scale=1.0):
    return [{"name": f"c{c + 1:02d}",
             "loads": [{"node": n, "dof": DOFS[d], "value": float(scale * F[r, c])}
                       for r, (n, d) in enumerate(loaded)]} for c in range(F.shape[1])]


def layouts(S):
    """Reading labels (node, branch or None, dof) per layout, in the flexjoint model's terms."""
    J = S["joint"]
    jn = J["node"]
    paper = []
    for bid in J["branches"]:
        paper += [(jn, bid, d) for d in DOFS]
    away = []
    for b in branch_info(S):
        fixed = S["supports"].get(b["far"], [])
        away += [(b["far"], None, d) for d in DOFS if d not in fixed]
    rig = []
    for n in S["rig"]["translations"]:
        fixed = S["supports"].get(n, [])
        rig += [(n, None, d) for d in DOFS[:3] if d not in fixed]
    rig += [tuple(x) for x in S["rig"]["inclinometers"]]
    return {"paper": paper, "paper_away": paper + away, "rig": rig}


def label_json(lab, variant, S):
    n, b, d = lab
    if b is None:
        return {"node": n, "dof": d}
    return {"node": n, "branch": (IFACE_BASE + b if variant == "iface" else b), "dof": d}


def model_json(S, name, variant, cases, desc_extra=""):
    X = beam_nodes(S, variant)
    k, nk = nominal_springs(S)
    J = S["joint"]
    lay = layouts(S)
    return {
        "format": "flexjoint.model/1",
        "name": f"{name}-{variant}",
        "description": S["description"] + (" Branch members split at the shell region's edge "
                                           "(interface nodes 900+m)." if variant == "iface" else
                                           " Branch members whole from the joint node.") + desc_extra,
        "nodes": [{"id": int(n), "xyz": [float(v) for v in x]} for n, x in X.items()],
        "sections": [{kk: s[kk] for kk in ("id", "E", "G", "A", "Iy", "Iz", "J", "Asy", "Asz")}
                     for s in S["sections"]],
        "elements": [{"id": int(e), "nodes": [int(a), int(b)], "section": s, "orientation": list(v)}
                     for e, a, b, s, v in beam_elements(S, variant)],
        "supports": [{"node": int(n), "fixed": list(f)} for n, f in S["supports"].items()],
        "joints": [{"id": f"J{J['node']}", "node": J["node"], "branches": joint_branch_ids(S, variant),
                    "model": "uncoupled", "parameters": [k] * nk}],
        "load_cases": cases,
        "sensors": {name_: [label_json(lab, variant, S) for lab in labs] for name_, labs in lay.items()},
    }


# ---------------------------------------------------------------------------------------------
# OpenSees truths
# ---------------------------------------------------------------------------------------------


def _ops():
    import openseespy.opensees as ops
    return ops


def opensees_version():
    ops = _ops()
    try:
        v = ops.version()
    except (AttributeError, RuntimeError):  # pragma: no cover
        v = None
    from importlib.metadata import version
    return {"opensees": v, "openseespy": version("openseespy")}


BRANCH_NODE_BASE = 800  # all-beam truth: branch b's own node at the joint: 800 + b (b >= 2)


def build(S, mode, n_across=8, springs=None, e_scale=None):
    """mode 'shell': the joint region as shells (the iface beam layout without the inside
    elements; rigidLink beam from each interface node to its section's shell edge nodes).
    mode 'beam': the all-beam frame; the joint rigid (springs None) or the uncoupled joint with
    these springs (flexjoint order), as per-branch nodes at the joint, translations tied by
    equalDOF, zeroLength rotational springs between branch pairs. e_scale (member, factor):
    that member's E and G scaled."""
    ops = _ops()
    ops.wipe()
    ops.model("basic", "-ndm", 3, "-ndf", 6)
    J = S["joint"]
    jn = J["node"]
    X = beam_nodes(S, "iface")
    for n, x in X.items():
        if n == jn and mode == "shell":
            continue
        ops.node(int(n), *[float(v) for v in x])
    secs = {s["id"]: s for s in S["sections"]}
    brs = J["branches"]
    bnode = {m: jn for m in brs}
    if mode == "beam" and springs is not None:
        for q, m in enumerate(brs):
            if q > 0:
                bnode[m] = BRANCH_NODE_BASE + q
                ops.node(bnode[m], *[float(v) for v in X[jn]])
                ops.equalDOF(jn, bnode[m], 1, 2, 3)
    info = {"mode": mode}
    for q, (eid, a, b, sid, vec) in enumerate(beam_elements(S, "iface"), start=1):
        if mode == "shell" and eid >= IFACE_BASE:
            continue
        if eid >= IFACE_BASE:  # inside element: starts at its branch's own joint node
            a = bnode[eid - IFACE_BASE]
        s = secs[sid]
        f = e_scale[1] if (e_scale and eid == e_scale[0]) else 1.0
        ops.geomTransf("Linear", q, *[float(v) for v in vec])
        ops.element("ElasticTimoshenkoBeam", int(eid), int(a), int(b), f * s["E"], f * s["G"], s["A"], s["J"],
                    s["Iy"], s["Iz"], s["Asy"], s["Asz"], q)
    if mode == "beam" and springs is not None:
        n = len(brs)
        pairs = [(i, (i + 1) % n) for i in range(n)] if n > 2 else [(0, 1)]
        pairs += [(i, j) for i in range(n) for j in range(i + 1, n) if (i, j) not in pairs
                  and (j, i) not in pairs]
        assert len(pairs) * 3 == len(springs)
        tag = 1
        for p, (i, j) in enumerate(pairs):
            mats = []
            for c in range(3):
                ops.uniaxialMaterial("Elastic", 1000 + 3 * p + c, float(springs[3 * p + c]))
                mats.append(1000 + 3 * p + c)
            ops.element("zeroLength", 50000 + tag, bnode[brs[i]], bnode[brs[j]], "-mat", *mats,
                        "-dir", 4, 5, 6)
            tag += 1
    if mode == "shell":
        nodes, quads, h, grids, ties = shell_mesh(S, n_across)
        R = J["R"]
        P = np.array(S["nodes"][jn], float)
        tag = {}
        base = 100000
        for q, (key, xyz) in enumerate(sorted(nodes.items())):
            tag[key] = base + q
            ops.node(base + q, *[float(v) for v in P + R @ xyz])
        sect = {}
        for _, t in quads:
            if t not in sect:
                sect[t] = len(sect) + 1
                ops.section("ElasticMembranePlateSection", sect[t], S["sections"][0]["E"],
                            S["sections"][0]["nu"], t, 0.0)
        for e, (keys, t) in enumerate(quads):
            ops.element("ShellDKGQ", base + e, *[tag[k] for k in keys], sect[t])
        n_links = 0
        for b in branch_info(S):
            for key in interface_keys(S, b["arm"], nodes, grids):
                ops.rigidLink("beam", int(b["iface"]), tag[key])
                n_links += 1
        for k0, k1 in ties:
            ops.equalDOF(tag[k0], tag[k1], 1, 2, 3, 4, 5, 6)
        info.update(h=h, n_across=n_across, n_shell_nodes=len(nodes), n_shell_elements=len(quads),
                    n_rigid_links=n_links, n_spot_ties=len(ties))
    for n, fixed in S["supports"].items():
        ops.fix(int(n), *[1 if d in fixed else 0 for d in DOFS])
    return info


def response_nodes(S):
    """Nodes whose 6 DOFs are recorded: every beam node of the iface layout but the joint."""
    return [n for n in beam_nodes(S, "iface") if n != S["joint"]["node"]]


def unit_responses(S, mode, n_across=8, springs=None, e_scale=None):
    """U[(node, dof)] rows x loaded-DOF columns: response to a unit load on each loaded DOF.
    For the beam mode also the joint's branch nodes (joint node = branch 1)."""
    ops = _ops()
    t0 = time.time()
    info = build(S, mode, n_across, springs, e_scale)
    loaded = loaded_dofs(S)
    rn = response_nodes(S)
    J = S["joint"]
    if mode == "beam":
        rn = rn + [J["node"]] + ([BRANCH_NODE_BASE + q for q in range(1, len(J["branches"]))]
                                 if springs is not None else [])
    ops.constraints("Transformation")
    ops.numberer("RCM")
    ops.system("SparseGEN")  # SuperLU: factorised once (UmfPack refactorises every step here)
    ops.test("NormDispIncr", 1e-12, 10)
    ops.algorithm("Linear", "-factorOnce")
    ops.integrator("LoadControl", 1.0)
    ops.analysis("Static")
    ops.timeSeries("Constant", 1)
    U = np.zeros((len(rn) * 6, len(loaded)))
    for col, (n, d) in enumerate(loaded):
        ops.pattern("Plain", col + 1, 1)
        f = [0.0] * 6
        f[d] = 1.0
        ops.load(int(n), *f)
        if ops.analyze(1) != 0:
            raise RuntimeError(f"OpenSees analyze failed ({mode}, n={n_across})")
        for r, nn in enumerate(rn):
            U[6 * r:6 * r + 6, col] = ops.nodeDisp(int(nn))
        ops.remove("loadPattern", col + 1)
        ops.reset()
    ops.wipe()
    info["seconds"] = time.time() - t0
    return {"U": U, "rows": {nn: r for r, nn in enumerate(rn)}, "loaded": loaded, "info": info,
            "mode": mode, "springs": springs}


def readings_matrix(S, R, labels):
    """Rows of the reading labels (node, branch member id or None, dof) from unit responses R.
    Shell truth: a joint label (joint node, branch b) reads branch b's interface section: the
    rotation of its rigid-link master, and its translation carried rigidly to the joint centre
    P, u + theta x (P - X_iface). All-beam truth: the branch end at the joint node."""
    J = S["joint"]
    jn = J["node"]
    P = np.array(S["nodes"][jn], float)
    U, rows = R["U"], R["rows"]
    out = np.zeros((len(labels), U.shape[1]))
    binfo = {b["member"]: b for b in branch_info(S)}
    for i, (n, b, d) in enumerate(labels):
        k = DOFS.index(d)
        if n != jn:
            out[i] = U[6 * rows[n] + k]
            continue
        if R["mode"] == "beam":
            q = J["branches"].index(b)
            node = jn if (q == 0 or R["springs"] is None) else BRANCH_NODE_BASE + q
            out[i] = U[6 * rows[node] + k] if k >= 3 else U[6 * rows[jn] + k]
            continue
        bi = binfo[b]
        r = rows[bi["iface"]]
        u, th = U[6 * r:6 * r + 3], U[6 * r + 3:6 * r + 6]
        if k >= 3:
            out[i] = th[k - 3]
        else:
            arm = P - bi["X_iface"]
            out[i] = (u + np.cross(th.T, arm).T)[k]
    return out


# ---------------------------------------------------------------------------------------------
# Convergence
# ---------------------------------------------------------------------------------------------


def _kinds(labels):
    tr = np.array([d[0] == "u" for _n, _b, d in labels])
    return {"translations": tr, "rotations": ~tr}


def rel_change(Ya, Yb, labels):
    out = {}
    for kind, msk in _kinds(labels).items():
        if not msk.any():
            continue
        a, b = Ya[msk], Yb[msk]
        out[kind] = {"norm": float((np.linalg.norm(a - b, axis=0) / np.linalg.norm(b, axis=0)).max()),
                     "all_cases": float(np.linalg.norm(a - b) / np.linalg.norm(b))}
    return out


# ---------------------------------------------------------------------------------------------
# Output
# ---------------------------------------------------------------------------------------------


def sigmas(labels, Y, rel):
    S = rel * np.abs(Y)
    for msk in _kinds(labels).values():
        if msk.any():
            S[msk] = np.maximum(S[msk], SIGMA_FLOOR_REL * np.abs(Y[msk]).max())
    return S


def write_csv(path, labels, names, Y, Sg, variant, S):
    with open(path, "w") as f:
        f.write("case,node,branch,dof,value,sigma\n")
        for c, cn in enumerate(names):
            for r, lab in enumerate(labels):
                lj = label_json(lab, variant, S)
                f.write(f"{cn},{lj['node']},{lj.get('branch', '')},{lj['dof']},{Y[r, c]:.17e},{Sg[r, c]:.17e}\n")


def _clean(o):
    if isinstance(o, dict):
        return {str(k): _clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    if isinstance(o, np.ndarray):
        return _clean(o.tolist())
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.integer):
        return int(o)
    return o


def write_case(out, cid, S, name, variant, layout, seed, si, Rtruth, truth_doc, expected,
               load_scale=1.0, n_cases=N_CASES):
    """One case directory: model.json (nominal loads), exact.csv, meas.csv (5 %), meas_1pct.csv,
    truth.json. The truth's loads are load_scale x the model's."""
    d = os.path.join(out, cid)
    os.makedirs(d, exist_ok=True)
    loaded, F = make_cases(S, np.random.default_rng([seed, si, 1]), n_cases)
    cases = cases_json(loaded, F)
    assert loaded == Rtruth["loaded"]
    labels = layouts(S)[layout]
    Y = readings_matrix(S, Rtruth, labels) @ (load_scale * F)
    names = [c["name"] for c in cases]
    mj = model_json(S, name, variant, cases)
    with open(os.path.join(d, "model.json"), "w") as f:
        json.dump(mj, f, indent=1)
    S5 = sigmas(labels, Y, NOISE)
    S1 = sigmas(labels, Y, NOISE_LOW)
    z = np.random.default_rng([seed, si, 2, LAYOUT_CODE[layout]]).standard_normal(Y.shape)
    write_csv(os.path.join(d, "exact.csv"), labels, names, Y, S5, variant, S)
    write_csv(os.path.join(d, "meas.csv"), labels, names, Y + S5 * z, S5, variant, S)
    write_csv(os.path.join(d, "meas_1pct.csv"), labels, names, Y + S1 * z, S1, variant, S)
    doc = dict(truth_doc)
    doc.update({"case": cid, "structure": name, "variant": variant, "layout": layout, "seed": seed,
                "expected": expected, "sensor_set": layout, "n_readings": int(Y.size),
                "load_scale_truth_over_model": load_scale,
                "noise": {"meas.csv": f"sigma = {NOISE:g} |exact|", "meas_1pct.csv": f"sigma = {NOISE_LOW:g} |exact|",
                          "floor": f"{SIGMA_FLOOR_REL:g} x max |exact| of the same kind (translations, "
                                   "rotations) over the file", "exact.csv sigma": "the 5 % rule",
                          "rng": "numpy default_rng([seed, structure index, 2, layout code]), one N(0,1) "
                                 "draw per reading shared by meas.csv and meas_1pct.csv"},
                "loads_rng": f"numpy default_rng([seed, {si}, 1]); forces N(0, {S['F0']}^2) N, "
                             f"moments N(0, {S['M0']}^2) N m on every unfixed DOF of the branch far ends"})
    with open(os.path.join(d, "truth.json"), "w") as f:
        json.dump(_clean(doc), f, indent=1)
    return {"case": cid, "structure": name, "variant": variant, "layout": layout, "seed": seed,
            "expected": expected, "primary": expected[0] if expected else "none",
            "equivalent": equivalents(S, expected)}


def equivalents(S, expected):
    """Explanations the data cannot tell from an expected one (exactly, by linearity)."""
    out = []
    if "load_scale" in expected:
        secs = sorted({s["id"] for s in S["sections"]})
        out.append(f"every member's E and G and the joint springs x 1/{LOAD_SCALE} (supports are "
                   "rigid fixes, so this is exactly the load scale)")
        if len({s["E"] for s in S["sections"]}) == 1:
            out.append("a global modulus scale (" + ", ".join(f"section {x}" for x in secs)
                       + f") x 1/{LOAD_SCALE}, with the joint springs refitted")
    return out


# ---------------------------------------------------------------------------------------------
# Driver
# ---------------------------------------------------------------------------------------------

STRUCTURE_ORDER = ("cube", "ladder", "twostorey", "car")


def all_structures(names=None):
    S = structures()
    if names is None or "car" in names:
        add_car(S)
    return {n: S[n] for n in STRUCTURE_ORDER if n in S and (names is None or n in names)}


def true_springs(S, seed, si):
    """The control truths' joint: the uncoupled joint with springs nominal x exp(0.5 N(0,1))."""
    k, nk = nominal_springs(S)
    return k * np.exp(0.5 * np.random.default_rng([seed, si, 5]).standard_normal(nk))


def geometry_doc(S):
    J = S["joint"]
    doc = {"joint_node": J["node"], "kind": J["kind"], "local_to_global_R": J["R"],
           "spot_welds": bool(J.get("spot_welds")), "spot_rule": J.get("spot_rule"),
           "branches": []}
    for b in branch_info(S):
        doc["branches"].append({
            "member": b["member"], "far_node": b["far"], "direction": b["dir"],
            "member_length": b["L"], "region_length": b["Ls"],
            "interface_node_iface_variant": b["iface"], "interface_xyz": b["X_iface"],
            "inside_element_iface_variant": IFACE_BASE + b["member"]})
    doc["sections"] = S["sections"]
    return doc


def generate(out, seed=1, names=None, levels=None, n_seeds=3, verbose=True):
    t_start = time.time()
    os.makedirs(out, exist_ok=True)
    structs = all_structures(names)
    manifest, conv_all = [], {}
    for name, S in structs.items():
        si = STRUCTURE_ORDER.index(name)
        t0 = time.time()
        if verbose:
            print(f"{name}:", flush=True)
        lv = tuple(levels or S["levels"])
        labels = layouts(S)["paper_away"] + [lab for lab in layouts(S)["rig"]
                                             if lab not in layouts(S)["paper_away"]]
        _, F = make_cases(S, np.random.default_rng([seed, si, 1]), N_CASES)
        Rb = unit_responses(S, "beam")
        k_nom, _ = nominal_springs(S)
        Rn = unit_responses(S, "beam", springs=[k_nom] * nominal_springs(S)[1])
        Yb = readings_matrix(S, Rb, labels) @ F
        Yn = readings_matrix(S, Rn, labels) @ F
        Rsh, Y, meshes = {}, {}, {}
        for n in lv:
            Rsh[n] = unit_responses(S, "shell", n)
            Y[n] = readings_matrix(S, Rsh[n], labels) @ F
            info = Rsh[n]["info"]
            info["response_norms"] = {k: float(np.linalg.norm(Y[n][m])) for k, m in _kinds(labels).items()}
            meshes[str(n)] = info
            if verbose:
                print(f"    n={n:3d} h={info['h'] * 1000:.2f} mm  {info['n_shell_elements']} shells  "
                      f"{info['seconds']:.1f} s", flush=True)
        table = []
        for a, b in itertools.pairwise(lv):
            ch = rel_change(Y[a], Y[b], labels)
            chj = rel_change(Y[a] - Yb, Y[b] - Yb, labels)
            table.append({"from": a, "to": b, "response_change": ch, "joint_part_change": chj,
                          "criterion": max(v["norm"] for v in ch.values())})
        fin = lv[-1]
        gap = {"vs_rigid_beam": rel_change(Y[fin], Yb, labels),
               "vs_nominal_springs": rel_change(Y[fin], Yn, labels)}
        conv = {"levels": list(lv), "meshes": meshes, "table": table, "threshold": CONV_TOL,
                "criterion": "max over load cases of ||Y_h - Y_h/2|| / ||Y_h/2|| over the readings "
                             "of paper_away + rig, translations and rotations separately",
                "converged": bool(table and table[-1]["criterion"] < CONV_TOL),
                "data_mesh": fin, "shell_vs_beam_gap": gap}
        conv_all[name] = conv
        if verbose:
            for row in table:
                print(f"    {row['from']}->{row['to']}: {row['criterion'] * 100:.3f} %  joint part "
                      f"{max(v['norm'] for v in row['joint_part_change'].values()) * 100:.2f} %")
            print(f"    gap vs rigid beam: {gap['vs_rigid_beam']}")
        em = S["E_member"]
        assert em not in S["joint"]["branches"]
        ks = true_springs(S, seed, si)
        R_shellE = unit_responses(S, "shell", fin, e_scale=(em, E_FACTOR))
        R_beam = unit_responses(S, "beam", springs=ks)
        R_beamE = unit_responses(S, "beam", springs=ks, e_scale=(em, E_FACTOR))
        geo = geometry_doc(S)
        ver = opensees_version()
        shell_doc = {
            "cause": "the joint region is a welded shell region; no other effect",
            "truth_model": "OpenSees: ShellDKGQ shells (ElasticMembranePlateSection) in the joint "
                           "region, ElasticTimoshenkoBeam elsewhere, rigidLink beam from each "
                           "interface node to its section's shell edge nodes"
                           + ("; pillar joined to the sill by spot welds only (square patches "
                              "tied by equalDOF)" if S["joint"].get("spot_welds") else
                              "; continuous weld (shared nodes)"),
            "geometry": geo, "mesh": {"n_across": fin, **meshes[str(fin)]},
            "convergence": conv, "opensees": ver,
            "joint_readings": "(joint node, branch b): rotation = the rigid-link master (interface "
                              "node) of branch b; translation = that section's translation carried "
                              "rigidly to the joint centre, u_I + theta_I x (P - X_I)",
        }
        beam_doc = {
            "cause": "the joint region is the beam model's own: all-beam OpenSees model "
                     "(ElasticTimoshenkoBeam) with the uncoupled joint at the joint node "
                     "(zeroLength rotational springs between per-branch nodes, translations "
                     "tied by equalDOF); true springs = nominal x exp(0.5 N(0,1)), "
                     f"numpy default_rng([seed, {si}, 5])",
            "true_springs": ks, "nominal_spring": k_nom, "geometry": geo, "opensees": ver,
            "joint_readings": "(joint node, branch b): branch b's end at the joint node",
        }
        ecause = f"member_stiffness_error@element {em}"
        edoc = {"member_scaled": em, "factor_E_and_G": E_FACTOR}
        seeds = [seed + q for q in range(n_seeds)]
        for sd in seeds:
            for variant in ("iface", "coarse"):
                for layout in ("paper", "paper_away", "rig"):
                    manifest.append(write_case(out, f"{name}/{variant}-{layout}-s{sd}", S, name, variant,
                                               layout, sd, si, Rsh[fin], shell_doc, ["joint_region"]))
        sd = seed
        ctl = [("none", "iface", "paper_away", R_beam, beam_doc, ["none"], 1.0),
               ("none", "coarse", "paper_away", R_beam, beam_doc, ["none"], 1.0),
               ("none", "coarse", "paper", R_beam, beam_doc, ["none"], 1.0),
               ("beam-E", "coarse", "paper_away", R_beamE, {**beam_doc, "added_effect": edoc}, [ecause], 1.0),
               ("beam-loadscale", "coarse", "paper_away", R_beam,
                {**beam_doc, "added_effect": {"load_scale": LOAD_SCALE}}, ["load_scale"], LOAD_SCALE),
               ("shell-E", "coarse", "paper_away", R_shellE, {**shell_doc, "added_effect": edoc},
                ["joint_region", ecause], 1.0),
               ("shell-E", "iface", "paper_away", R_shellE, {**shell_doc, "added_effect": edoc},
                ["joint_region", ecause], 1.0),
               ("shell-loadscale", "coarse", "paper_away", Rsh[fin],
                {**shell_doc, "added_effect": {"load_scale": LOAD_SCALE}}, ["joint_region", "load_scale"],
                LOAD_SCALE)]
        for tag, variant, layout, R, doc, exp, ls in ctl:
            manifest.append(write_case(out, f"{name}/control-{tag}-{variant}-{layout}-s{sd}", S, name,
                                       variant, layout, sd, si, R, doc, exp, load_scale=ls))
        conv["seconds_structure"] = time.time() - t0
        if verbose:
            print(f"    {name}: {time.time() - t0:.0f} s", flush=True)
        cpath = os.path.join(out, "convergence.json")
        old = {}
        if os.path.exists(cpath):
            with open(cpath) as f:
                old = json.load(f)
        with open(cpath, "w") as f:
            json.dump(_clean({**old, **conv_all}), f, indent=1)
        write_manifest(out, structs, manifest, seed)
    check_files(out, manifest)
    if verbose:
        print(f"total {time.time() - t_start:.0f} s, {len(manifest)} cases")
    return manifest


def write_manifest(out, structs, manifest, seed):
    """manifest.json: every case with its expected causes (cases of other structures kept)."""
    path = os.path.join(out, "manifest.json")
    old = []
    if os.path.exists(path):
        with open(path) as f:
            old = [c for c in json.load(f)["cases"] if c["structure"] not in structs]
    with open(path, "w") as f:
        json.dump(_clean({"format": "shell_paper.manifest/1", "seed": seed,
                          "labels": {"joint_region": "the joint region (a welded shell region) is what "
                                                     "the beam model's joint lacks",
                                     "none": "no gap: the truth is the beam model with other springs",
                                     "member_stiffness_error@element N": f"E and G of element N x {E_FACTOR}",
                                     "load_scale": f"every applied load x {LOAD_SCALE} (a load-cell scale)"},
                          "equivalent": "per case: explanations exactly equivalent to an expected one "
                                        "(a diagnosis should hold them in its cluster)",
                          "cases": old + manifest}), f, indent=1)


def check_files(out, manifest):
    """The written files load with flexjoint (only a format check)."""
    import flexjoint as fj
    for c in manifest:
        d = os.path.join(out, c["case"])
        fj.load(os.path.join(d, "model.json"))
        for f in ("exact.csv", "meas.csv", "meas_1pct.csv"):
            fj.read_csv(os.path.join(d, f))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", required=True)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--seeds", type=int, default=3, help="seeds per structure: seed, seed+1, ...")
    p.add_argument("--structures", default=None, help="comma-separated subset of " + ",".join(STRUCTURE_ORDER))
    p.add_argument("--levels", default=None, help="mesh levels (elements across the narrowest wall), "
                   "coarse to fine; data at the finest")
    a = p.parse_args(argv)
    names = a.structures.split(",") if a.structures else None
    levels = tuple(int(v) for v in a.levels.split(",")) if a.levels else None
    generate(a.out, a.seed, names, levels, a.seeds)


if __name__ == "__main__":
    sys.exit(main())
