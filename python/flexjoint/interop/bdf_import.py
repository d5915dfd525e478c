"""A Nastran deck of the cards the exporter writes, read back as a model (docs/interop.md,
"Import")."""

from __future__ import annotations

import json
import math
import os

import numpy as np

from .._core import Model
from ._common import DOFS, _springs, _unlabel


def _bdf_cards(text: str, source: str):
    """[(card name, [fields 2..], line number)] of the bulk data of ``text``: small-field (8),
    large-field (16, ``NAME*``) and free-field (commas) cards with their continuations; the
    bulk data starts after ``BEGIN BULK`` when the deck has one and ends at ``ENDDATA``."""
    from ..errors import FileFormatError

    lines = text.splitlines()
    start = next((i + 1 for i, ln in enumerate(lines) if ln.strip().upper().startswith("BEGIN BULK")), 0)
    cards = []
    for no, raw in enumerate(lines[start:], start=start + 1):
        line = raw.split("$", 1)[0].rstrip()
        if not line.strip():
            continue
        if line.strip().upper().startswith("ENDDATA"):
            break
        if line.strip().upper().startswith("INCLUDE"):
            raise FileFormatError(f"{source}, line {no}: INCLUDE is not followed; give the deck as one file")
        if "," in line:
            cells = [c.strip() for c in line.split(",")]
            head, cells = cells[0], cells[1:]
        elif line[:1] == "*" or line[:8].rstrip().endswith("*"):
            head = line[:8].strip()
            cells = [line[8 + 16 * i:8 + 16 * (i + 1)].strip() for i in range(4)]
        else:
            head = line[:8].strip()
            cells = [line[8 + 8 * i:8 + 8 * (i + 1)].strip() for i in range(8)]
        if head == "" or head.startswith(("+", "*")):
            if not cards:
                raise FileFormatError(f"{source}, line {no}: a continuation line before any card")
            cards[-1][1].extend(cells)
        else:
            cards.append((head.rstrip("*").upper(), cells, no))
    return cards


def _real_in(text: str, where: str) -> float:
    import re

    from ..errors import FileFormatError

    t = text.strip().upper().replace("D", "E")
    m = re.fullmatch(r"([+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+))([+-][0-9]+)", t)
    try:
        v = float(f"{m.group(1)}e{m.group(2)}") if m else float(t)
    except ValueError:
        raise FileFormatError(f"{where}: '{text}' is not a real number") from None
    if not math.isfinite(v):
        raise FileFormatError(f"{where}: '{text}' is not finite")
    return v


def _int_in(text: str, where: str) -> int:
    from ..errors import FileFormatError

    try:
        return int(text.strip())
    except ValueError:
        raise FileFormatError(f"{where}: '{text}' is not an integer") from None


def from_bdf(path_or_text, source: str | None = None):
    """A flexjoint model from a Nastran bulk-data deck: ``(Model, notes)``.

    Understood: GRID (basic system only: CP and CD blank or 0), MAT1 (E, G), PBAR (A, I1 -> Iz,
    I2 -> Iy, J, K1/K2 -> Asy/Asz, I12 -> Iyz), CBAR (orientation vector v, or WA/WB at a joint
    branch end -> the joint's ``offsets``), SPC1, CELAS2 (grounded: support springs), RBE2 with
    CM = 123 over coincident GRIDs (a joint: one branch per GRID, its element the one CBAR on
    that GRID, the RBE2's independent GRID branch 1) with CELAS2 between the branch rotations
    (uncoupled) or a GENEL (coupled: UI = branches 1..n-1, UD = branch n, S the stacked
    identities), FORCE/MOMENT grouped by SID into load cases (named by the exporter's header
    comments when present, else ``sid<N>``). Every other card is listed in ``notes`` by card
    and id (never dropped silently); what cannot be represented is a named error."""
    from ..errors import FileFormatError

    if isinstance(path_or_text, str) and "\n" in path_or_text:
        text, src = path_or_text, source or "deck"
    else:
        from .._files import decode_utf8, read_bytes

        src = source or str(path_or_text)
        text = decode_utf8(read_bytes(path_or_text, "Nastran deck"), src)
    import re

    names = {}
    for m in re.finditer(r"^\$\s+load case '([^'\n]*)': LOAD = (\d+)\s*$", text, re.MULTILINE):
        names[int(m.group(2))] = m.group(1)
    # Names the exporter's comments give (joint ids, section ids), used when they fit the cards.
    joint_names = {int(m.group(2)): _unlabel(m.group(1)) for m in
                   re.finditer(r"^\$ joint (\S+) node (\d+) branch 1 element \d+: GRID \d+\s*$", text, re.MULTILINE)}
    section_names = [_unlabel(x) for x in re.findall(r"^\$ section (\S+)\s*$", text, re.MULTILINE)]
    if None in joint_names.values() or None in section_names:
        joint_names, section_names = {}, []
    cards = _bdf_cards(text, src)
    notes = []

    def at(card, no):
        return f"{src}, line {no} ({card})"

    def f(cells, i):
        return cells[i] if i < len(cells) else ""

    def grid(g: int, w: str) -> int:
        if g not in grids:
            raise FileFormatError(f"{w}: GRID {g} is not in the deck")
        return g

    grids, order, mats, props, bars, spc, elas, rbe2, genel, loads = {}, [], {}, {}, [], [], [], [], [], []
    for card, c, no in cards:
        w = at(card, no)
        if card == "GRID":
            g = _int_in(f(c, 0), w)
            if f(c, 1) not in ("", "0") or f(c, 5) not in ("", "0"):
                raise FileFormatError(f"{w}: GRID {g}: coordinate systems (CP, CD) are not imported; give the "
                                      "GRID in the basic system")
            grids[g] = [_real_in(f(c, i) or "0.0", w) for i in (2, 3, 4)]
            order.append(g)
            if f(c, 6):
                notes.append(f"GRID {g}: PS {f(c, 6)} ignored (give supports as SPC1)")
        elif card == "MAT1":
            mats[_int_in(f(c, 0), w)] = (_real_in(f(c, 1), w), _real_in(f(c, 2), w))
        elif card == "PBAR":
            props[_int_in(f(c, 0), w)] = (c, w)
        elif card == "CBAR":
            bars.append((c, w))
        elif card == "SPC1":
            spc.append((c, w))
        elif card == "CELAS2":
            elas.append((c, w))
        elif card == "RBE2":
            rbe2.append((c, w))
        elif card == "GENEL":
            genel.append((c, w))
        elif card in ("FORCE", "MOMENT"):
            loads.append((card, c, w))
        else:
            notes.append(f"not imported: {card} {f(c, 0)} (line {no})")

    # Joints: RBE2 stars over coincident GRIDs.
    bar_at = {}
    for c, w in bars:
        eid = _int_in(f(c, 0), w)
        for g in (grid(_int_in(f(c, 2), w), w), grid(_int_in(f(c, 3), w), w)):
            bar_at.setdefault(g, []).append(eid)
    joint_grids = {}  # branch GRID -> (joint node, branch element)
    joints = []
    for c, w in rbe2:
        gn, cm = grid(_int_in(f(c, 1), w), w), f(c, 2)
        gm = [grid(_int_in(x, w), w) for x in c[3:] if x]
        if cm != "123" or any(grids.get(g) != grids.get(gn) for g in gm):
            notes.append(f"not imported: RBE2 {f(c, 0)} (not a joint: CM {cm} or GRIDs not coincident)")
            continue
        members = [gn, *gm]
        branches = []
        for g in members:
            if len(bar_at.get(g, [])) != 1:
                raise FileFormatError(f"{w}: joint GRID {g} has {len(bar_at.get(g, []))} CBARs; a joint branch "
                                      "GRID carries exactly one")
            branches.append(bar_at[g][0])
            joint_grids[g] = (gn, bar_at[g][0])
        joints.append({"node": gn, "grids": members, "branches": branches})
    gmap = {g: (joint_grids[g][0] if g in joint_grids else g) for g in grids}
    seen = {}
    for g in order:
        if g in joint_grids and joint_grids[g][0] != g:
            continue
        key = tuple(grids[g])
        if key in seen:
            raise FileFormatError(f"{src}: GRIDs {seen[key]} and {g} coincide but are not one joint (an RBE2 with "
                                  "CM = 123 over them); other joint forms (e.g. translational springs, kt) are not "
                                  "imported")
        seen[key] = g

    nodes = [{"id": g, "xyz": grids[g]} for g in order if g not in joint_grids or joint_grids[g][0] == g]
    sections, sec_of = [], {}
    use_names = sorted(props) == list(range(1, len(section_names) + 1)) and len(set(section_names)) == len(section_names)
    for pid, (c, w) in props.items():
        mid = _int_in(f(c, 1), w)
        if mid not in mats:
            raise FileFormatError(f"{w}: PBAR {pid} names MAT1 {mid}, which the deck does not have")
        E, G = mats[mid]
        s = {"id": section_names[pid - 1] if use_names else f"PBAR{pid}", "E": E, "G": G, "A": _real_in(f(c, 2), w), "Iy": _real_in(f(c, 4), w),
             "Iz": _real_in(f(c, 3), w), "Iyz": _real_in(f(c, 18), w) if f(c, 18) else 0.0,
             "J": _real_in(f(c, 5), w)}
        if f(c, 16):
            s["Asy"] = _real_in(f(c, 16), w) * s["A"]
        if f(c, 17):
            s["Asz"] = _real_in(f(c, 17), w) * s["A"]
        sections.append(s)
        sec_of[pid] = s["id"]
    elements, offsets = [], {}
    for c, w in bars:
        eid, pid, ga, gb = (_int_in(f(c, i), w) for i in range(4))
        if pid not in sec_of:
            raise FileFormatError(f"{w}: CBAR {eid} names PBAR {pid}, which the deck does not have")
        if f(c, 4) and not f(c, 5) and not f(c, 6):
            raise FileFormatError(f"{w}: CBAR {eid}: an orientation node G0 is not imported; give the vector v")
        if f(c, 7) not in ("", "GGG"):
            raise FileFormatError(f"{w}: CBAR {eid}: OFFT {f(c, 7)} is not imported (only GGG)")
        if f(c, 8) or f(c, 9):
            raise FileFormatError(f"{w}: CBAR {eid}: pin flags PA/PB are not imported")
        v = np.array([_real_in(f(c, i) or "0.0", w) for i in (4, 5, 6)])
        wab = [_real_in(f(c, i) or "0.0", w) for i in range(10, 16)]
        for end, g in enumerate((ga, gb)):
            o = wab[3 * end:3 * end + 3]
            if any(x != 0.0 for x in o):
                if g not in joint_grids:
                    raise FileFormatError(f"{w}: CBAR {eid}: an offset at GRID {g}, which is not a joint branch "
                                          "GRID, is not imported")
                offsets[(joint_grids[g][0], eid)] = o
        a, b = np.array(grids[ga]) + wab[:3], np.array(grids[gb]) + wab[3:]
        if not np.linalg.norm(b - a) > 0.0:
            raise FileFormatError(f"{w}: CBAR {eid} has zero length")
        x = (b - a) / np.linalg.norm(b - a)
        vecxz = np.cross(x, v)
        if not np.linalg.norm(vecxz) > 0.0:
            raise FileFormatError(f"{w}: CBAR {eid}: the orientation vector v is zero or parallel to the bar")  # v lies in the x-y plane: x × v is local z, in the x-z plane
        elements.append({"id": eid, "nodes": [gmap[ga], gmap[gb]], "section": sec_of[pid],
                         "orientation": [float(t) for t in vecxz]})

    # Supports.
    fixed = {}
    for c, w in spc:
        comps = f(c, 1)
        gs = c[2:]
        if len(gs) >= 3 and gs[1].upper() == "THRU":
            gs = [str(g) for g in range(_int_in(gs[0], w), _int_in(gs[2], w) + 1)]
        if not comps or any(ch not in "123456" for ch in comps):
            raise FileFormatError(f"{w}: SPC1 components '{comps}' are not digits 1-6")
        for g in (grid(_int_in(x, w), w) for x in gs if x):
            for comp in comps:
                fixed.setdefault(g, set()).add(int(comp))
    springs, joint_springs = {}, []
    for c, w in elas:
        k, g1, c1 = _real_in(f(c, 1), w), grid(_int_in(f(c, 2), w), w), _int_in(f(c, 3), w)
        if not 1 <= c1 <= 6 or (f(c, 5) and not 1 <= _int_in(f(c, 5), w) <= 6):
            raise FileFormatError(f"{w}: CELAS2 {f(c, 0)}: components must be 1-6")
        if not f(c, 4):
            springs.setdefault(g1, {}).setdefault(c1, []).append(k)
            continue
        g2, c2 = grid(_int_in(f(c, 4), w), w), _int_in(f(c, 5), w)
        joint_springs.append((f(c, 0), k, g1, c1, g2, c2, w))

    def per_node(table, what, combine):
        out = {}
        for g, comps in table.items():
            node = gmap[g]
            for comp in comps:
                if g in joint_grids and comp >= 4:
                    jt = next(j for j in joints if j["node"] == node)
                    vals = [table.get(b, {} if isinstance(comps, dict) else set()) for b in jt["grids"]]
                    if not all(comp in t for t in vals) or (isinstance(comps, dict) and
                                                            len({tuple(t[comp]) for t in vals}) != 1):
                        raise FileFormatError(f"{src}: {what} on component {comp} of joint GRID {g} but not "
                                              "the same on every branch GRID of the joint (flexjoint holds or "
                                              "springs a joint rotation on every branch)")
                out.setdefault(node, {})[comp] = combine(comps, comp)
        return out

    fix_n = per_node(fixed, "SPC1", lambda t, comp: True)
    spr_n = per_node(springs, "a grounded CELAS2", lambda t, comp: sum(t[comp]))
    supports = []
    for node in sorted(set(fix_n) | set(spr_n), key=[n["id"] for n in nodes].index):
        s = {"node": node, "fixed": [DOFS[c - 1] for c in sorted(fix_n.get(node, {}))]}
        if node in spr_n:
            s["springs"] = [{"dof": DOFS[c - 1], "k": k} for c, k in sorted(spr_n[node].items())]
        supports.append(s)

    # Joint parameters.
    used = set()
    jspecs = []
    for ji, jt in enumerate(joints):
        n = len(jt["grids"])
        spec = {"id": joint_names.get(jt["node"], f"J{jt['node']}"), "node": jt["node"], "branches": jt["branches"]}
        gen = [(c, w) for c, w in genel if any(x and _int_in(x, w) in jt["grids"] for x in c[2:6:2])]
        if gen:
            c, w = gen[0]
            vals = c[2:]
            try:
                iu, ik, is_ = vals.index("UD"), vals.index("K"), vals.index("S")
            except ValueError:
                raise FileFormatError(f"{w}: GENEL {f(c, 0)}: expected the UD, K and S blocks") from None
            ui = [x for x in vals[:iu] if x]
            ud = [x for x in vals[iu + 1:ik] if x]
            pairs_i = [(_int_in(ui[2 * p], w), _int_in(ui[2 * p + 1], w)) for p in range(len(ui) // 2)]
            pairs_d = [(_int_in(ud[2 * p], w), _int_in(ud[2 * p + 1], w)) for p in range(len(ud) // 2)]
            order_g = [g for g, _ in pairs_i[::3]] + [pairs_d[0][0]]
            want_i = [(g, 4 + q) for g in order_g[:-1] for q in range(3)]
            if (pairs_i != want_i or pairs_d != [(order_g[-1], 4 + q) for q in range(3)]
                    or sorted(order_g) != sorted(jt["grids"])):
                raise FileFormatError(f"{w}: GENEL {f(c, 0)}: independent DOFs must be the rotations 4 5 6 of "
                                      "branches 1..n-1 and dependent ones those of branch n, of one joint")
            m = 3 * n - 3
            kv = [_real_in(x, w) for x in vals[ik + 1:is_] if x]
            sv = [_real_in(x, w) for x in vals[is_ + 1:] if x]
            if len(kv) != m * (m + 1) // 2 or not np.array_equal(np.array(sv).reshape(-1),
                                                                   np.tile(np.eye(3), (n - 1, 1)).ravel()):
                raise FileFormatError(f"{w}: GENEL {f(c, 0)}: K must be the {m}x{m} lower triangle and S the "
                                      "stacked identities (a rigid rotation of the joint)")
            Kc = np.zeros((m, m))
            it = iter(kv)
            for j in range(m):
                for i in range(j, m):
                    Kc[i, j] = Kc[j, i] = next(it)
            spec["branches"] = [joint_grids[g][1] for g in order_g]
            spec["model"] = "coupled"
            spec["parameters"] = [float(Kc[i, j]) for i in range(m) for j in range(i, m)]
            genel.remove(gen[0])
        else:
            spec["model"] = "uncoupled"
            spec["parameters"] = [1.0] * (3 * n * (n - 1) // 2)
        jt["spec"] = spec
        jspecs.append(spec)
    for c, w in genel:
        notes.append(f"not imported: GENEL {f(c, 0)} (not on the rotations of one joint)")
    if offsets:
        for spec in jspecs:
            spec["offsets"] = [offsets.get((spec["node"], b), [0.0, 0.0, 0.0]) for b in spec["branches"]]

    cases = {}
    for card, c, w in loads:
        sid, g, cid = _int_in(f(c, 0), w), grid(_int_in(f(c, 1), w), w), f(c, 2)
        if cid not in ("", "0"):
            raise FileFormatError(f"{w}: {card} in coordinate system {cid} is not imported")
        scale = _real_in(f(c, 3), w)
        comps = [scale * _real_in(f(c, i) or "0.0", w) for i in (4, 5, 6)]
        base = 0 if card == "FORCE" else 3
        for q, val in enumerate(comps):
            if val == 0.0:
                continue
            ld = {"node": gmap[g], "dof": DOFS[base + q], "value": val}
            if g in joint_grids and base == 3:
                ld["branch"] = joint_grids[g][1]
            cases.setdefault(sid, []).append(ld)
    load_cases = [{"name": names.get(sid, f"sid{sid}"), "loads": ls} for sid, ls in sorted(cases.items())]

    doc = {"format": "flexjoint.model/1", "name": os.path.basename(src) if src != "deck" else "deck",
           "nodes": nodes, "sections": sections, "elements": elements, "supports": supports,
           "joints": jspecs, "load_cases": load_cases}
    model = Model.from_json(json.dumps(doc), src)
    # Uncoupled springs: each CELAS2 between two branch GRIDs' rotations is the core's spring
    # (branch pair, axis) of Model.joint_G.
    for ji, jt in enumerate(joints):
        spec = jt["spec"]
        if spec["model"] != "uncoupled":
            continue
        index = {g: p for p, g in enumerate(jt["grids"])}
        layout = {frozenset((a, b)) | {("axis", c)}: i for i, (a, b, c) in
                  enumerate(_springs(model, ji, len(jt["grids"])))}
        values = [None] * len(layout)
        for item in joint_springs:
            eid, k, g1, c1, g2, c2, w = item
            if g1 in index and g2 in index and c1 == c2 and c1 >= 4:
                key = frozenset((index[g1], index[g2])) | {("axis", c1 - 4)}
                if key not in layout or values[layout[key]] is not None:
                    raise FileFormatError(f"{w}: CELAS2 {eid}: a second spring on the same branch pair and axis "
                                          f"of joint {spec['id']}")
                values[layout[key]] = k
                used.add(eid)
        if any(v is None for v in values):
            miss = [nm for nm, v in zip(model.joint_parameter_names(ji), values) if v is None]
            raise FileFormatError(f"{src}: joint {spec['id']}: no CELAS2 for spring(s) {', '.join(miss)} "
                                  "(a missing spring is a zero stiffness, which the uncoupled model does not take)")
        spec["parameters"] = values
    for item in joint_springs:
        if item[0] not in used:
            notes.append(f"not imported: CELAS2 {item[0]} (not a spring between two branch rotations of a joint)")
    return Model.from_json(json.dumps(doc), src), notes
