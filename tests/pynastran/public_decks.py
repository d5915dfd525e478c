"""The public frame decks of pyNastran's and Alneos/vega's repositories against flexjoint's import
(issue 25, done-when 3): each deck either imports with a solve equal to an OpenSees model built
from pyNastran's parse (to 1e-8), or is refused by flexjoint with a named error.

Two steps in two environments (pyNastran 1.4.1 pins numpy < 2, flexjoint runs on numpy 2):

    PYN/bin/python tests/pynastran/public_decks.py parse DECKS.txt ROOT OUT   # pyNastran's
    python tests/pynastran/public_decks.py compare ROOT OUT TABLE.md         # flexjoint's + openseespy

``DECKS.txt`` lists deck paths relative to ``ROOT`` (one a line). ``parse`` reads each deck with
``BDF.read_bdf(xref=True)`` and writes ``OUT/<n>.json``: what pyNastran parsed, in the basic
system — GRID positions and CD rotations, the CBAR/CBEAM (orientation vector, offsets in the basic
system, section A, I1, I2, I12, J, K1, K2 and E, G from pyNastran's property and material
objects), CBUSH, CELAS1/2, RBE2, the SPC components of the set the case control selects, and each
load set's forces and moments. Nothing in ``parse`` imports flexjoint.

``compare`` imports each deck with ``flexjoint.interop.from_bdf``: a refusal is recorded with its
error class and message; an imported model is solved (``Model.solve``) and compared with an
OpenSeesPy model built from ``OUT/<n>.json`` alone (elasticBeamColumn or ElasticTimoshenkoBeam,
offsets as rigidLink beams, CBUSH and CELAS as zeroLength springs, a CBUSH with a length as a
zeroLength at its spring location on rigid links, RBE2 as equalDOF or rigidLink): every flexjoint
DOF that is a GRID's DOF (a plain node's six; a joint branch's rotations at its GRID; a joint
node's translations where the node is a GRID of the deck), relative to the case's largest OpenSees
displacement. The checker builds only what it knows; anything else is recorded as "checker cannot
build" (never compared loosely). The decks are not in the repository (GPL-2.0 for vega; the
results are in docs/interop.md); fetch the two repositories and list their decks to rerun."""

from __future__ import annotations

import json
import os
import sys
import traceback

TOL = 1e-8
FRAME = ("CBAR", "CBEAM", "CBUSH", "CELAS1", "CELAS2")


# ---------------------------------------------------------------------------------------------
# parse (pyNastran's environment)


def _R(coord):
    """Columns = the system's unit axes in the basic system."""
    import numpy as np

    if coord is None:
        return np.eye(3)
    return np.asarray(coord.beta(), dtype=float).T


def _bar(e, model, xyz, Rcd):
    import numpy as np

    ga, gb = e.ga, e.gb
    offt = (getattr(e, "offt", "GGG") or "GGG")
    if not isinstance(offt, str):
        raise NotImplementedError(f"{e.type} {e.eid}: BIT orientation")
    if e.g0 is not None:
        v = np.array(xyz[e.g0]) - np.array(xyz[ga])
    else:
        v = np.asarray(e.x, dtype=float)
        if offt[0] == "G":
            v = Rcd[ga] @ v
    # the offset system (OFFT ?O?): x from GA to GB (the grid points), v in its x-y plane
    xo = np.array(xyz[gb]) - np.array(xyz[ga])
    xo = xo / np.linalg.norm(xo)
    zo = np.cross(xo, v)
    zo = zo / np.linalg.norm(zo)
    Ro = np.column_stack([xo, np.cross(zo, xo), zo])
    w = []
    for end, (g, o) in enumerate(((ga, e.wa), (gb, e.wb))):
        o = np.zeros(3) if o is None else np.asarray(o, dtype=float)
        code = offt[1 + end]
        w.append((Rcd[g] @ o if code == "G" else Ro @ o if code == "O" else o).tolist())
    if getattr(e, "pa", 0) or getattr(e, "pb", 0):
        raise NotImplementedError(f"{e.type} {e.eid}: pin flags")
    p = e.pid_ref
    mat = p.mid_ref
    if mat.type != "MAT1":
        raise NotImplementedError(f"{e.type} {e.eid}: material {mat.type}")
    E, G = float(mat.e or 0.0), float(mat.g or 0.0)
    if p.type == "PBAR":
        sec = {"A": p.A, "I1": p.i1, "I2": p.i2, "I12": p.i12, "J": p.j, "K1": p.k1 or 0.0, "K2": p.k2 or 0.0}
        if sec["I12"]:
            sec["K1"] = sec["K2"] = 0.0  # Nastran ignores K1/K2 when I12 != 0
    elif p.type == "PBEAM":
        sec = {"A": p.A[0], "I1": p.i1[0], "I2": p.i2[0], "I12": p.i12[0], "J": p.j[0], "K1": p.k1, "K2": p.k2}
        for arr in (p.A, p.i1, p.i2, p.i12, p.j):
            if any(abs(float(x) - float(arr[0])) > 1e-12 * abs(float(arr[0]) or 1.0) for x in arr):
                raise NotImplementedError(f"PBEAM {p.pid}: tapered")
    elif p.type in ("PBARL", "PBEAML"):
        if p.type == "PBEAML":
            dims = [list(map(float, d)) for d in p.dim]
            if any(d != dims[0] for d in dims):
                raise NotImplementedError(f"PBEAML {p.pid}: tapered")
        sec = {"A": p.Area(), "I1": p.I11(), "I2": p.I22(), "I12": p.I12(), "J": p.J(), "K1": 0.0, "K2": 0.0,
               "beam_type": p.beam_type, "dim": [float(x) for x in (p.dim if p.type == "PBARL" else p.dim[0])]}
    else:
        raise NotImplementedError(f"{e.type} {e.eid}: property {p.type}")
    sec = {k: (float(x or 0.0) if not isinstance(x, (str, list)) else x) for k, x in sec.items()}  # blank: 0
    return {"eid": e.eid, "type": e.type, "ga": ga, "gb": gb, "v": [float(t) for t in v], "w": w,
            "E": E, "G": G, "pid": p.pid, "ptype": p.type, **sec}


def _bush(e, xyz, Rcd):
    import numpy as np

    ga, gb = e.node_ids
    k = [float(x or 0.0) for x in e.pid_ref.Ki]
    out = {"eid": e.eid, "ga": ga, "gb": gb, "k": k}
    if gb is None:
        if e.cid not in (None, 0) and not np.allclose(_R(e.cid_ref), np.eye(3)):
            out["axes"] = _R(e.cid_ref).tolist()
        else:
            out["axes"] = np.eye(3).tolist()
        return out
    a, b = np.array(xyz[ga]), np.array(xyz[gb])
    if e.cid is not None:
        axes = _R(e.cid_ref) if e.cid != 0 else np.eye(3)
    elif e.g0 is not None or (e.x is not None and e.x[0] is not None):
        v = np.array(xyz[e.g0]) - a if e.g0 is not None else Rcd[ga] @ np.asarray(e.x, dtype=float)
        x = (b - a) / np.linalg.norm(b - a)
        z = np.cross(x, v)
        z = z / np.linalg.norm(z)
        axes = np.column_stack([x, np.cross(z, x), z])
    else:
        if any(k[i] for i in (1, 2, 4, 5)):
            raise NotImplementedError(f"CBUSH {e.eid}: no CID, no orientation and K2/K3/K5/K6")
        x = (b - a) / np.linalg.norm(b - a)
        t = np.eye(3)[int(np.argmin(np.abs(x)))]
        z = np.cross(x, t)
        z = z / np.linalg.norm(z)
        axes = np.column_stack([x, np.cross(z, x), z])
    if e.ocid not in (None, -1):
        raise NotImplementedError(f"CBUSH {e.eid}: OCID {e.ocid}")
    s = 0.5 if e.s is None else float(e.s)
    out["axes"] = axes.tolist()
    out["at"] = (a + s * (b - a)).tolist()
    return out


def _param(sc, name):
    """A case control parameter's integer value in a subcase, None when absent."""
    if name not in sc.params:
        return None
    v = sc.params[name][0]
    return int(v) if isinstance(v, int) or str(v).strip().isdigit() else None


def _spc_sets(model):
    """The SPC set ids applied: the case control's SPC = n (with SPCADD), none when it has case
    control without one, every set of a deck of bulk data only."""
    cc = model.case_control_deck
    ids = set(model.spcs) | set(model.spcadds)
    if cc is None or not cc.subcases or all(not s.params for s in cc.subcases.values()):
        return sorted(model.spcs), "every set (no case control)"
    chosen = {_param(sc, "SPC") for sc in cc.subcases.values()} - {None}
    if not chosen:
        return [], "none (case control without SPC)"
    if len(chosen) > 1:
        raise NotImplementedError(f"several SPC sets {sorted(chosen)}")
    sid = chosen.pop()
    sets = {sid}
    for add in model.spcadds.get(sid, []):
        sets |= set(add.sets)
    return sorted(s for s in sets if s in ids), f"SPC = {sid}"


def _load_sets(model):
    cc = model.case_control_deck
    chosen = []
    if cc is not None:
        for isc, sc in sorted(cc.subcases.items()):
            sid = _param(sc, "LOAD")
            if isc > 0 and sid is not None and sid not in chosen:
                chosen.append(sid)
        if not chosen and 0 in cc.subcases and _param(cc.subcases[0], "LOAD") is not None:
            chosen.append(_param(cc.subcases[0], "LOAD"))
    combos = model.load_combinations
    if not chosen:
        inner = {lid for cs in combos.values() for c in cs for lid in c.load_ids}
        chosen = sorted(set(combos) | (set(model.loads) - inner))
    out = {}
    for sid in chosen:
        parts = []
        if sid in combos:
            for c in combos[sid]:
                parts += [(c.scale * s, lid) for s, lid in zip(c.scale_factors, c.load_ids)]
        else:
            parts = [(1.0, sid)]
        vec = []
        for scale, lid in parts:
            for ld in model.loads.get(lid, []):
                if ld.type not in ("FORCE", "MOMENT"):
                    raise NotImplementedError(f"load set {lid}: {ld.type}")
                R = _R(ld.cid_ref) if ld.cid else __import__("numpy").eye(3)
                f = scale * ld.mag * (R @ __import__("numpy").asarray(ld.xyz, dtype=float))
                vec.append([ld.node, 0 if ld.type == "FORCE" else 3, [float(t) for t in f]])
        out[str(sid)] = vec
    return out


def parse_one(path):
    import numpy as np
    from cpylog import SimpleLogger
    from pyNastran.bdf.bdf import BDF

    last, note = None, ""
    for punch, cend in ((False, False), (True, False), (False, True)):
        model = BDF(debug=None, log=SimpleLogger(level="critical"), mode="msc")
        try:
            if cend:  # executive and case control without CEND (which pyNastran needs): a copy with it
                with open(path, encoding="latin-1") as f:
                    lines = f.read().splitlines()
                at = next((i for i, ln in enumerate(lines) if "=" in ln.split("$")[0] or
                           ln.strip().upper().startswith(("SUBCASE", "BEGIN"))), None)
                if at is None or any(ln.strip().upper() == "CEND" for ln in lines):
                    raise last
                import tempfile

                with tempfile.NamedTemporaryFile("w", suffix=".bdf", delete=False, encoding="latin-1") as f:
                    f.write("\n".join([*lines[:at], "CEND", *lines[at:]]) + "\n")
                try:
                    model.read_bdf(f.name, xref=True, punch=False, validate=False)
                finally:
                    os.unlink(f.name)
                note = "read with CEND inserted (a copy)"
            else:
                model.read_bdf(path, xref=True, punch=punch, validate=False)
            break
        except Exception as exc:  # noqa: BLE001 (pyNastran's own errors are of many kinds)
            last = last or exc  # the error of the plain read (punch=False) is the one to report
    else:
        return {"pynastran": f"cannot read: {type(last).__name__}: {str(last).splitlines()[0][:160] if str(last) else ''}"}
    types = sorted({e.type for e in model.elements.values()} | {e.type for e in model.rigid_elements.values()})
    out = {"pynastran": "read", "types": types, "read_note": note}
    try:
        xyz = {nid: [float(t) for t in n.get_position()] for nid, n in model.nodes.items()}
        Rcd = {nid: (_R(n.cd_ref) if n.cd else np.eye(3)) for nid, n in model.nodes.items()}
        out["nodes"] = xyz
        out["cd"] = {nid: R.tolist() for nid, R in Rcd.items() if not np.allclose(R, np.eye(3), atol=0, rtol=0)}
        gset = model.grdset  # pyNastran keeps GRDSET's PS in ps_ref only, and its CP not at all
        if gset is not None and gset.cp:
            raise NotImplementedError(f"GRDSET CP {gset.cp}")
        ps_default = str(gset.ps) if gset is not None and gset.ps else ""
        out["ps"] = {nid: str(n.ps or ps_default) for nid, n in model.nodes.items() if n.ps or ps_default}
        bars, bush, elas, rbe2, other = [], [], [], [], []
        for e in model.elements.values():
            if e.type in ("CBAR", "CBEAM"):
                bars.append(_bar(e, model, xyz, Rcd))
            elif e.type == "CBUSH":
                bush.append(_bush(e, xyz, Rcd))
            elif e.type in ("CELAS1", "CELAS2"):
                k = e.k if e.type == "CELAS2" else e.pid_ref.k
                n1, n2 = e.nodes if e.type == "CELAS2" else e.node_ids
                elas.append({"eid": e.eid, "g1": n1, "c1": e.c1, "g2": n2, "c2": e.c2, "k": float(k)})
            elif e.type not in ("CONM2", "CONM1", "CMASS1", "CMASS2", "CDAMP1", "CDAMP2", "CVISC"):
                other.append(e.type)
        for e in model.rigid_elements.values():
            if e.type == "RBE2":
                rbe2.append({"eid": e.eid, "gn": e.gn, "cm": str(e.cm), "gm": list(e.Gmi_node_ids)})
            else:
                other.append(e.type)
        out.update(bars=bars, bush=bush, elas=elas, rbe2=rbe2, other=sorted(set(other)))
        sets, how = _spc_sets(model)
        spc = {}
        for sid in sets:
            for c in model.spcs.get(sid, []):
                if c.type == "SPC1":
                    for nid in c.node_ids:
                        spc.setdefault(nid, set()).update(int(ch) for ch in str(c.components))
                elif c.type == "SPC":
                    for nid, comp, en in zip(c.node_ids, c.components, c.enforced):
                        if en:
                            raise NotImplementedError("enforced SPC")
                        spc.setdefault(nid, set()).update(int(ch) for ch in str(comp))
                else:
                    raise NotImplementedError(c.type)
        out["spc"] = {nid: sorted(v) for nid, v in spc.items()}
        out["spc_rule"] = how
        out["loads"] = _load_sets(model)
    except NotImplementedError as exc:
        out["checker"] = f"cannot build: {exc}"
    except Exception as exc:  # noqa: BLE001 (recorded as the checker's failure, never hidden)
        tb = traceback.extract_tb(exc.__traceback__)[-1]
        out["checker"] = f"cannot build: {type(exc).__name__}: {exc} (line {tb.lineno})"[:300]
    return out


def parse(listing, root, out):
    os.makedirs(out, exist_ok=True)
    with open(listing, encoding="utf-8") as f:
        decks = [ln.strip() for ln in f if ln.strip()]
    for i, rel in enumerate(decks):
        try:
            doc = parse_one(os.path.join(root, rel))
        except Exception as exc:  # noqa: BLE001 (recorded per deck)
            doc = {"pynastran": f"checker failed: {type(exc).__name__}: {exc}"[:300],
                   "trace": traceback.format_exc()[-1500:]}
        doc["deck"] = rel
        with open(os.path.join(out, f"{i:04d}.json"), "w", encoding="utf-8") as f:
            json.dump(doc, f, default=lambda o: sorted(o) if isinstance(o, set) else str(o))
        print(f"{i:4d} {rel}: {doc['pynastran']} {doc.get('checker', '')}", flush=True)


# ---------------------------------------------------------------------------------------------
# compare (flexjoint's environment, with openseespy)


class CannotBuild(Exception):
    pass


def _opensees_solve(doc, case):
    """{GRID: 6 displacements} of load set ``case`` from the OpenSeesPy model of ``doc``."""
    import numpy as np
    import openseespy.opensees as ops

    ops.wipe()
    ops.model("basic", "-ndm", 3, "-ndf", 6)
    xyz = {int(k): v for k, v in doc["nodes"].items()}
    cd = {int(k): np.array(v) for k, v in doc.get("cd", {}).items()}
    used = set()
    for b in doc["bars"]:
        used |= {b["ga"], b["gb"]}
    for s in doc["bush"]:
        used |= {s["ga"]} | ({s["gb"]} if s["gb"] is not None else set())
    for s in doc["elas"]:
        used |= {g for g in (s["g1"], s["g2"]) if g}
    for r in doc["rbe2"]:
        used |= {r["gn"], *r["gm"]}
    for g in sorted(used):
        ops.node(g, *xyz[g])
    tag = [10**8]

    def new(p):
        tag[0] += 1
        ops.node(tag[0], *p)
        return tag[0]

    def ground_node(p):
        t = new(p)
        ops.fix(t, 1, 1, 1, 1, 1, 1)
        return t

    mat = [0]

    def material(k):
        mat[0] += 1
        ops.uniaxialMaterial("Elastic", mat[0], k)
        return mat[0]

    etag = [10**8]

    def spring(n1, n2, dirs_k, x, yp):
        dirs = [d for d, k in dirs_k if k]
        if not dirs:
            return
        mats = [material(k) for d, k in dirs_k if k]
        etag[0] += 1
        ops.element("zeroLength", etag[0], n1, n2, "-mat", *mats, "-dir", *dirs, "-orient", *x, *yp)

    for s in doc["elas"]:
        for g, c in ((s["g1"], s["c1"]), (s["g2"], s["c2"])):
            if g and g in cd:
                raise CannotBuild(f"CELAS {s['eid']} at GRID {g} with a CD system")
        if s["g2"] and s["g1"] and s["c1"] != s["c2"]:
            raise CannotBuild(f"CELAS {s['eid']} on two components")
        g1, g2 = s["g1"] or s["g2"], (s["g2"] if s["g1"] else None)
        c = s["c1"] if s["g1"] else s["c2"]
        n2 = g2 if g2 else ground_node(xyz[g1])
        spring(g1, n2, [(c, s["k"])], [1, 0, 0], [0, 1, 0])
    for s in doc["bush"]:
        ax = np.array(s["axes"])
        x, yp = ax[:, 0].tolist(), ax[:, 1].tolist()
        dk = [(d + 1, k) for d, k in enumerate(s["k"])]
        if s["gb"] is None:
            spring(s["ga"], ground_node(xyz[s["ga"]]), dk, x, yp)
        elif "at" in s and not np.allclose(xyz[s["ga"]], xyz[s["gb"]], rtol=0, atol=1e-12):
            na, nb = new(s["at"]), new(s["at"])
            ops.rigidLink("beam", s["ga"], na)
            ops.rigidLink("beam", s["gb"], nb)
            spring(na, nb, dk, x, yp)
        else:
            spring(s["ga"], s["gb"], dk, x, yp)
    for r in doc["rbe2"]:
        for g in r["gm"]:
            same = np.allclose(xyz[g], xyz[r["gn"]], rtol=0, atol=1e-12)
            if sorted(r["cm"]) == list("123456"):
                ops.rigidLink("beam", r["gn"], g)
            elif sorted(r["cm"]) == list("123") and same:
                ops.equalDOF(r["gn"], g, 1, 2, 3)
            else:
                raise CannotBuild(f"RBE2 {r['eid']} CM {r['cm']}")
    for tt, b in enumerate(doc["bars"], start=1):
        a, e = np.array(xyz[b["ga"]]) + b["w"][0], np.array(xyz[b["gb"]]) + b["w"][1]
        ends = []
        for g, w, p in ((b["ga"], b["w"][0], a), (b["gb"], b["w"][1], e)):
            if any(w):
                t = new(p.tolist())
                ops.rigidLink("beam", g, t)
                ends.append(t)
            else:
                ends.append(g)
        xl = (e - a) / np.linalg.norm(e - a)
        z = np.cross(xl, np.array(b["v"]))
        z = z / np.linalg.norm(z)
        I1, I2, I12 = b["I1"], b["I2"], b["I12"]
        if I12:
            # principal axes: the inertia tensor [[I2, -I12], [-I12, I1]] on (local y, z) rotated
            y = np.cross(z, xl)
            Iyy, Izz = I1, I2  # Nastran: I1 = ∫y² (about z), I2 = ∫z² (about y)
            th = 0.5 * np.arctan2(2 * I12, Izz - Iyy)
            y2 = np.cos(th) * y + np.sin(th) * z
            z = np.cross(xl, y2)
            c, s_ = np.cos(th), np.sin(th)
            Iz = c * c * Iyy + s_ * s_ * Izz - 2 * s_ * c * I12  # ∫y'² dA, y' = c y + s z
            Iy = s_ * s_ * Iyy + c * c * Izz + 2 * s_ * c * I12  # ∫z'² dA, z' = -s y + c z
            I1, I2 = Iz, Iy
        ops.geomTransf("Linear", tt, *z.tolist())
        etag[0] += 1
        if b["K1"] and b["K2"]:
            ops.element("ElasticTimoshenkoBeam", b["eid"], *ends, b["E"], b["G"], b["A"], b["J"], I2, I1,
                        b["K1"] * b["A"], b["K2"] * b["A"], tt)
        elif b["K1"] or b["K2"]:
            raise CannotBuild(f"{b['type']} {b['eid']}: a shear factor on one plane only")
        else:
            ops.element("elasticBeamColumn", b["eid"], *ends, b["A"], b["E"], b["G"], b["J"], I2, I1, tt)
    fixed = {}
    for g, comps in list(doc.get("ps", {}).items()) + list(doc["spc"].items()):
        g = int(g)
        fixed.setdefault(g, set()).update(int(c) for c in comps)
    for g, comps in fixed.items():
        if g not in used:
            continue
        if g in cd and any(len(set(comps) & part) not in (0, 3) for part in ({1, 2, 3}, {4, 5, 6})):
            raise CannotBuild(f"SPC at GRID {g} on some components of a rotated CD system")
        ops.fix(g, *[1 if c in comps else 0 for c in range(1, 7)])
    ops.timeSeries("Linear", 1)
    ops.pattern("Plain", 1, 1)
    for g, base, f in doc["loads"][case]:
        v = [0.0] * 6
        v[base:base + 3] = f
        ops.load(g, *v)
    ops.constraints("Transformation")
    ops.numberer("RCM")
    ops.system("UmfPack")
    ops.test("NormUnbalance", 1e-30, 1, 0)
    ops.algorithm("Linear")
    ops.integrator("LoadControl", 1.0)
    ops.analysis("Static")
    if ops.analyze(1) != 0:
        raise CannotBuild("OpenSees analysis failed")
    return {g: [ops.nodeDisp(g, d) for d in range(1, 7)] for g in sorted(used)}


def _fj_dofs(model, doc):
    """[(flexjoint DOF index, GRID, component 0-5)] of the DOFs that are a GRID's DOF."""
    import numpy as np

    d = json.loads(model.to_json())
    xyz = {int(k): np.array(v) for k, v in doc["nodes"].items()}
    ends = {b["eid"]: (b["ga"], b["gb"]) for b in doc["bars"]}
    # the deck's connector groups (RBE2, CBUSH, CELAS joining two GRIDs): a branch's GRID is the
    # end of its element in the joint node's group
    parent = {}

    def find(g):
        parent.setdefault(g, g)
        while parent[g] != g:
            g = parent[g]
        return g

    pairs = [(r["gn"], g) for r in doc["rbe2"] for g in r["gm"]]
    pairs += [(s["ga"], s["gb"]) for s in doc["bush"] if s["gb"] is not None]
    pairs += [(s["g1"], s["g2"]) for s in doc["elas"] if s["g1"] and s["g2"]]
    for a, b in pairs:
        parent[find(a)] = find(b)
    pos = {n["id"]: np.array(n["xyz"]) for n in d["nodes"]}
    out = []
    names = ("ux", "uy", "uz", "rx", "ry", "rz")
    for i, (node, branch, dof) in enumerate(model.dof_labels()):
        q = names.index(dof)
        if branch is None:
            if node in xyz and np.allclose(xyz[node], pos[node], rtol=0, atol=1e-9 * max(1.0, np.abs(pos[node]).max())):
                out.append((i, node, q))
            continue
        # a joint branch: its element's end GRID in the joint node's connector group
        ga, gb = ends[branch]
        cands = [g for g in (ga, gb) if g == node or find(g) == find(node)]
        if len(cands) != 1:
            raise CannotBuild(f"joint node {node}, branch {branch}: no single GRID of the deck ({cands})")
        g = cands[0]
        if q >= 3 or np.allclose(xyz[g], pos[node], rtol=0, atol=1e-9 * max(1.0, np.abs(pos[node]).max())):
            out.append((i, g, q))  # a translation only where the GRID is at the node
    return out


def compare_one(root, doc):
    import flexjoint as fj
    import numpy as np
    from flexjoint import interop

    path = os.path.join(root, doc["deck"])
    try:
        model, notes = interop.from_bdf(path)
    except fj.errors.FlexjointError as exc:
        return {"flexjoint": "refused", "why": f"{type(exc).__name__}: {exc!s}"}
    except Exception as exc:  # noqa: BLE001 (a builtin error from flexjoint is the failure this looks for)
        return {"flexjoint": "TRACEBACK", "why": f"{type(exc).__name__}: {exc}"[:400]}
    row = {"flexjoint": "imported", "notes": len(notes)}
    try:
        sol = np.asarray(model.solve()["displacements"])
    except fj.errors.FlexjointError as exc:
        row["flexjoint"] = "refused at solve"
        row["why"] = f"{type(exc).__name__}: {exc}"
        return row
    if doc.get("pynastran") != "read":
        row["os"] = f"pyNastran {doc['pynastran']}"
        return row
    if "checker" in doc:
        row["os"] = doc["checker"]
        return row
    try:
        dofs = _fj_dofs(model, doc)
    except CannotBuild as exc:
        row["os"] = f"checker cannot build: {exc}"
        return row
    # a probe case besides the deck's (a modal deck has none): a force and a moment at every
    # plain node, in both models
    d = json.loads(model.to_json())
    joint_nodes = {j["node"] for j in d["joints"]}
    held = {int(g) for g, c in doc["spc"].items() if len(c) == 6} | {int(g) for g, c in doc.get("ps", {}).items()
                                                                   if len(set(c)) == 6}
    plain = sorted({g for _, g, _ in dofs} & {n["id"] for n in d["nodes"]} - joint_nodes - held)
    xyz = np.array([n["xyz"] for n in d["nodes"]])
    size = float(np.max(np.ptp(xyz, axis=0))) or 1.0
    probe_fj, probe_os = [], []
    for i, g in enumerate(plain):
        f = [1.0 + 0.1 * (i % 7), -0.7 + 0.05 * (i % 5), 0.4 - 0.03 * (i % 11)]
        mo = [size * t for t in (0.3, -0.2 + 0.01 * (i % 3), 0.5)]
        probe_fj += [{"node": g, "dof": dof, "value": v} for dof, v in zip(("ux", "uy", "uz", "rx", "ry", "rz"), f + mo)]
        probe_os += [[g, 0, f], [g, 3, mo]]
    if probe_fj:
        d["load_cases"].append({"name": "probe", "loads": probe_fj})
        doc["loads"]["probe"] = probe_os
        model = fj.Model.from_json(json.dumps(d), "probe")
        sol = np.asarray(model.solve()["displacements"])
    worst, worst_probe = 0.0, 0.0
    for k, case in enumerate(model.case_names):
        sid = "probe" if case == "probe" else case[3:] if case.startswith("sid") else None
        if sid not in doc["loads"]:
            row["os"] = f"case {case} not among pyNastran's load sets {sorted(doc['loads'])}"
            return row
        try:
            u = _opensees_solve(doc, sid)
        except CannotBuild as exc:
            row["os"] = f"checker cannot build: {exc}"
            return row
        ref = np.array([u[g][q] for _, g, q in dofs])
        got = sol[[i for i, _, _ in dofs], k]
        scale = np.max(np.abs(ref))
        if not scale > 0:
            row["os"] = f"case {case}: OpenSees did not move"
            return row
        err = float(np.max(np.abs(got - ref)) / scale)
        if case == "probe":
            worst_probe = err
        else:
            worst = max(worst, err)
    if not model.case_names:
        row["os"] = "no load case and no plain node to probe: nothing compared"
        return row
    row.update(os="compared", cases=len(model.case_names), probe=bool(probe_fj), dofs=len(dofs), max_rel=worst,
               probe_rel=worst_probe, read_note=doc.get("read_note", ""))
    return row


def compare(root, out, table):
    import glob

    rows = []
    for p in sorted(glob.glob(os.path.join(out, "[0-9]*.json"))):
        with open(p, encoding="utf-8") as f:
            doc = json.load(f)
        row = compare_one(root, doc)
        row["deck"] = doc["deck"]
        row["pyn"] = doc["pynastran"]
        rows.append(row)
        print(json.dumps(row)[:400], flush=True)
    with open(os.path.join(out, "results.json"), "w", encoding="utf-8") as f:
        json.dump(rows, f, indent=1)
    with open(table, "w", encoding="utf-8") as f:
        f.write("| deck | flexjoint | against OpenSees (from pyNastran's parse) |\n|---|---|---|\n")
        for r in rows:
            if r["flexjoint"] == "imported":
                n = r.get("cases", 0) - r.get("probe", 0)
                if r.get("os") == "compared":
                    deck = f"deck cases {r['max_rel']:.1e}" if n else "no deck case"
                    probe = f"probe {r['probe_rel']:.1e}" if r["probe"] else "no probe"
                    note = f"; {r['read_note']}" if r["read_note"] else ""
                    what = f"{deck} ({n} case(s)), {probe}; {r['dofs']} DOFs{note}"
                else:
                    what = r.get("os", "")
                fjs = "imported"
            else:
                why = r["why"].replace(os.path.join(root, ""), "").replace(r["deck"], "the deck")
                fjs = f"{r['flexjoint']}: {why[:220]}{'…' if len(why) > 220 else ''}".replace("|", "/").replace("\n", " ")
                what = ""
            f.write(f"| {r['deck']} | {fjs} | {what} |\n")
    # the deck's own cases must agree to TOL; the probe case (a load at every node, which can be
    # far worse conditioned than the deck's) is reported, and flagged above TOL in the output
    bad = [r for r in rows if r["flexjoint"] == "TRACEBACK" or
           (r.get("os") == "compared" and not r["max_rel"] <= TOL)]
    for r in rows:
        if r.get("os") == "compared" and not r["probe_rel"] <= TOL:
            print(f"probe above {TOL}: {r['deck']}: {r['probe_rel']:.2e}", file=sys.stderr)
    return bad


def main(argv) -> int:
    if len(argv) == 5 and argv[1] == "parse":
        parse(argv[2], argv[3], argv[4])
        return 0
    if len(argv) == 5 and argv[1] == "compare":
        bad = compare(argv[2], argv[3], argv[4])
        for r in bad:
            print(f"FAILED: {r['deck']}: {r}", file=sys.stderr)
        return 1 if bad else 0
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv))
