"""Models out to other tools (docs/interop.md): a standalone OpenSeesPy script, a Nastran deck.

These are text writers only. Everything numerical that the core owns comes from the bindings:
the model document (``Model.to_json``), the DOF numbering (``Model.dof_labels``), the joint's
spring matrices G_i (``Model.joint_G``: which branch pair and axis each uncoupled spring
joins) and the identified parameters (``compare.read_result``, put into the model by
``compare.with_joint_model``). What a format cannot carry exactly is refused with a named
error, never approximated."""

from __future__ import annotations

import json
import math

import numpy as np

from ._core import Model, __version__
from .errors import JointError, ModelError

__all__ = ["FORMATS", "export", "to_bdf", "to_opensees", "with_result"]

FORMATS = ("json", "opensees", "bdf")
DOFS = ("ux", "uy", "uz", "rx", "ry", "rz")


def with_result(model: Model, result) -> Model:
    """``model`` with the joint models and parameters of a RESULT.json (a path or a parsed
    document of ``flexjoint identify``), and its rigid zones if it has any. The result is read
    by name (``compare.read_result``): a joint it does not know is a :class:`JointError`, a
    malformed file a :class:`FileFormatError`."""
    from .compare import _with_result, read_result, read_zones

    if not isinstance(result, dict):
        from .compare import _load_result_file

        result = _load_result_file(result, "--result")
    res = read_result(result, model)
    missing = [j for j in model.joint_ids if j not in res]
    if missing:
        raise JointError(f"the result has no parameters for joint(s) {', '.join(missing)} of model '{model.name}'")
    kinds = {k for k, _ in res.values()}
    if len(kinds) != 1:
        raise JointError(f"the result mixes joint models ({', '.join(sorted(kinds))}); export takes one joint "
                         "model for every joint")
    return _with_result(model, kinds.pop(), res, read_zones(result, model))


def _f(x: float) -> str:
    """A float literal that reads back to the same double."""
    return repr(float(x))


def _vec(v) -> str:
    """A tuple literal of floats (a 1-tuple keeps its comma)."""
    items = [_f(x) for x in v]
    return "(" + ", ".join(items) + ("," if len(items) == 1 else "") + ")"


def _springs(model: Model, j: int, n: int):
    """(branch a, branch b, axis c) of each uncoupled spring of joint ``j``, 0-based, read off
    the core's G_i (entries +1 on the two rotations it joins)."""
    G = np.asarray(model.joint_G(j))
    out = []
    for g in G:
        ends = [i for i in range(3 * n) if g[i, i] != 0.0]
        if len(ends) != 2 or ends[0] % 3 != ends[1] % 3:
            raise JointError(f"joint {model.joint_ids[j]}: spring matrix is not a two-rotation spring; "
                             "cannot export it as a zeroLength element")
        out.append((ends[0] // 3, ends[1] // 3, ends[0] % 3))
    return out


def _end_offset(jt, e, node, xyz):
    """Rigid offset (global) of element ``e``'s end at joint ``jt``'s node: the joint's
    ``offsets`` entry, or its ``zone`` length along the member axis away from the node."""
    if jt is None:
        return [0.0, 0.0, 0.0]
    p = jt["branches"].index(e["id"])
    if jt.get("zone"):
        other = e["nodes"][1] if e["nodes"][0] == node else e["nodes"][0]
        v = np.array(xyz[other]) - np.array(xyz[node])
        u = v / math.sqrt(float(v @ v))
        return [float(jt["zone"][p] * x) for x in u]
    if jt.get("offsets"):
        return [float(x) for x in jt["offsets"][p]]
    return [0.0, 0.0, 0.0]


def _vecxz(e, xyz, offs):
    """The element's vecxz: its ``orientation``, or the format's default (docs/model-format.md)."""
    if e.get("orientation") is not None:
        return [float(v) for v in e["orientation"]]
    a = np.array(xyz[e["nodes"][0]]) + offs[0]
    b = np.array(xyz[e["nodes"][1]]) + offs[1]
    x = (b - a) / np.linalg.norm(b - a)
    return [1.0, 0.0, 0.0] if abs(x[2]) > 1.0 - 1e-9 else [0.0, 0.0, 1.0]


def to_opensees(model: Model, result=None) -> str:
    """The text of a standalone Python script that builds ``model`` (with the parameters of the
    RESULT.json ``result`` when given) in OpenSeesPy, solves every load case linear-statically
    and writes the displacement of every flexjoint DOF as a readings CSV
    (``case,node,branch,dof,value,sigma``, the format of ``flexjoint solve``) to the path given
    as its first argument, or to stdout.

    Each joint node becomes one OpenSees node per branch at the joint's coordinates; the
    branch's element connects to it; translations are tied to the first branch's node by
    ``equalDOF`` (or, with ``kt``, each branch node is tied to a centre node by translational
    ``zeroLength`` springs); each uncoupled spring is a rotational ``zeroLength`` between the
    nodes of its two branches. ``offsets`` and ``zone`` become ``geomTransf -jntOffset`` rigid
    end offsets. Refused (:class:`JointError` / :class:`ModelError`, naming the joint or
    section): the coupled joint model, rigid springs (``rigid``), ``Iyz != 0`` and a shear area
    on one plane only, and a Timoshenko section on a
    branch with an offset or zone (OpenSees' ElasticTimoshenkoBeam ignores ``-jntOffset``)."""
    if result is not None:
        model = with_result(model, result)
    d = json.loads(model.to_json())
    xyz = {n["id"]: [float(x) for x in n["xyz"]] for n in d["nodes"]}
    sections = {s["id"]: s for s in d["sections"]}
    joints = d.get("joints", [])
    joint_at = {jt["node"]: jt for jt in joints}
    for jt in joints:
        if jt["model"] != "uncoupled":
            raise JointError(f"joint {jt['id']}: the {jt['model']} joint model has no exact OpenSees element "
                             "(a full matrix on 3n rotations); export it with --format bdf (GENEL) or identify "
                             "the uncoupled model")
        if jt.get("rigid"):
            raise JointError(f"joint {jt['id']}: rigid springs ({', '.join(jt['rigid'])}) are not exported to "
                             "OpenSees; give them a (large) stiffness instead")
    for s in d["sections"]:
        if float(s.get("Iyz", 0.0)) != 0.0:
            raise ModelError(f"section {s['id']}: Iyz != 0 (principal axes) is not exported to OpenSees; "
                             "give the section in its principal axes")
        if (s.get("Asy") is None) != (s.get("Asz") is None):
            raise ModelError(f"section {s['id']}: a shear area on one plane only has no OpenSees element "
                             "(ElasticTimoshenkoBeam needs both Asy and Asz)")

    # OpenSees node tags: ordinary nodes keep their id; at a joint node the first branch keeps
    # the id (without kt; with kt the id is the centre) and every other branch gets a new tag.
    next_tag = max(xyz) + 1
    tag_of = {}            # (node, branch or None) -> tag
    nodes = [(n["id"], xyz[n["id"]]) for n in d["nodes"]]
    for n in d["nodes"]:
        tag_of[(n["id"], None)] = n["id"]
    for jt in joints:
        node, kt = jt["node"], jt.get("kt") or []
        for k, b in enumerate(jt["branches"]):
            if k == 0 and not kt:
                tag_of[(node, b)] = node
            else:
                tag_of[(node, b)] = next_tag
                nodes.append((next_tag, xyz[node]))
                next_tag += 1

    fix = {}               # tag -> 6 flags

    def fixed(tag, c):
        fix.setdefault(tag, [0] * 6)[c] = 1

    springs = []           # (i, j, [k], [dir]) zeroLength, global axes
    equal = []             # (retained, constrained, dofs)
    ground_tags = {}

    def targets(node, c):
        """OpenSees (tag, dof) of a support or load on flexjoint DOF c at ``node`` (no branch)."""
        jt = joint_at.get(node)
        if jt is None:
            return [node]
        if c >= 3:
            return [tag_of[(node, b)] for b in jt["branches"]]
        return [node]  # the centre (kt) or the first branch's node (the equalDOF master)

    for s in d.get("supports", []):
        for dof in s.get("fixed", []):
            for t in targets(s["node"], DOFS.index(dof)):
                fixed(t, DOFS.index(dof))
        for sp in s.get("springs", []):
            c = DOFS.index(sp["dof"])
            for t in targets(s["node"], c):
                g = ground_tags.get(t)
                if g is None:
                    g = ground_tags[t] = next_tag
                    nodes.append((g, xyz[s["node"]]))
                    fix[g] = [1] * 6
                    next_tag += 1
                springs.append((g, t, [float(sp["k"])], [c + 1]))

    for ji, jt in enumerate(joints):
        node, branches, kt = jt["node"], jt["branches"], jt.get("kt") or []
        btags = [tag_of[(node, b)] for b in branches]
        if kt:
            for t, k in zip(btags, kt):
                springs.append((node, t, [float(x) for x in k], [1, 2, 3]))
            for c in (3, 4, 5):  # the centre carries translations only
                fixed(node, c)
        else:
            for t in btags[1:]:
                equal.append((btags[0], t, (1, 2, 3)))
        by_pair = {}
        for (a, b, c), k in zip(_springs(model, ji, len(branches)), jt["parameters"]):
            by_pair.setdefault((a, b), ([], []))
            by_pair[(a, b)][0].append(float(k))
            by_pair[(a, b)][1].append(4 + c)
        for (a, b), (ks, dirs) in by_pair.items():
            springs.append((btags[a], btags[b], ks, dirs))

    # Elements: end offsets from the joint (offsets, or zone x the member axis away from the node).
    def offset(node, e):
        return _end_offset(joint_at.get(node), e, node, xyz)

    beams = []
    for e in d["elements"]:
        sec = sections[e["section"]]
        ends = [tag_of[(n, e["id"])] if n in joint_at else n for n in e["nodes"]]
        offs = [offset(n, e) for n in e["nodes"]]
        if sec.get("Asy") is not None and any(v != 0.0 for o in offs for v in o):
            raise ModelError(f"element {e['id']}: a Timoshenko section ({sec['id']}, with Asy/Asz) on a branch "
                             "with a rigid offset or zone is not exported to OpenSees: its ElasticTimoshenkoBeam "
                             "does not apply geomTransf -jntOffset (the OpenSees result differs by ~10%)")
        vec = _vecxz(e, xyz, offs)
        beams.append((e["id"], ends, sec, [float(v) for v in vec], offs))

    cases = []
    for case in d.get("load_cases", []):
        f = {}
        for ld in case["loads"]:
            node, c = ld["node"], DOFS.index(ld["dof"])
            if node in joint_at and c >= 3:
                t = tag_of[(node, ld["branch"])]
            else:
                t = node
            f.setdefault(t, [0.0] * 6)[c] += float(ld["value"])
        cases.append((case["name"], sorted(f.items())))

    labels = []
    for node, branch, dof in model.dof_labels():
        c = DOFS.index(dof)
        jt = joint_at.get(node)
        if jt is not None and (c >= 3 or (jt.get("kt") and branch is not None)):
            t = tag_of[(node, branch)]
        else:
            t = node
        labels.append((node, branch, dof, t, c))

    out = []
    w = out.append
    w("#!/usr/bin/env python3")
    w(f"# flexjoint model: {d.get('name', '')!r}")  # a comment: no name can end the docstring
    w(f'"""OpenSeesPy model of a flexjoint model, written by flexjoint {__version__}')
    w("(flexjoint export --format opensees; docs/interop.md).")
    w("")
    w("Run: python THIS.py [OUT.csv]. Builds the model, solves each load case linear-statically and writes")
    w("the displacement of every flexjoint DOF as a readings CSV (case,node,branch,dof,value,sigma) to OUT.csv")
    w("or stdout. Flexible joints: one node per branch, translations tied by equalDOF (or, with kt,")
    w("translational zeroLength springs to the centre node), each rotational spring a zeroLength element")
    w("(global axes) between two branch nodes. Units are the model's (SI).")
    w('"""')
    w("import sys")
    w("")
    w("import openseespy.opensees as ops")
    w("")
    w("# (tag, x, y, z)")
    w("NODES = [")
    for t, p in nodes:
        w(f"    ({t}, {_f(p[0])}, {_f(p[1])}, {_f(p[2])}),")
    w("]")
    w("# (tag, fixity ux uy uz rx ry rz)")
    w("FIX = [")
    for t in sorted(fix):
        w(f"    ({t}, {tuple(fix[t])}),")
    w("]")
    w("# beams: (element id, node i, node j, E, G, A, J, Iy, Iz, Asy or None, Asz or None, vecxz, offset i, offset j)")
    w("BEAMS = [")
    for eid, ends, sec, vec, offs in beams:
        asy, asz = sec.get("Asy"), sec.get("Asz")
        w(f"    ({eid}, {ends[0]}, {ends[1]}, {_f(sec['E'])}, {_f(sec['G'])}, {_f(sec['A'])}, {_f(sec['J'])}, "
          f"{_f(sec['Iy'])}, {_f(sec['Iz'])}, {None if asy is None else _f(asy)}, "
          f"{None if asz is None else _f(asz)}, {_vec(vec)}, {_vec(offs[0])}, {_vec(offs[1])}),  "
          f"# section {sec['id']}")
    w("]")
    w("# zeroLength springs (global axes): (node i, node j, stiffnesses, OpenSees dofs 1-6)")
    w("SPRINGS = [")
    for i, j, ks, dirs in springs:
        w(f"    ({i}, {j}, {_vec(ks)}, {tuple(dirs)}),")
    w("]")
    w("# equalDOF: (retained node, constrained node, dofs)")
    w("EQUAL = [")
    for r, c, dofs in equal:
        w(f"    ({r}, {c}, {dofs}),")
    w("]")
    w("# load cases: (name, [(node tag, (Fx, Fy, Fz, Mx, My, Mz)), ...])")
    w("CASES = [")
    for name, loads in cases:
        w(f"    ({name!r}, [")
        for t, f in loads:
            w(f"        ({t}, {_vec(f)}),")
        w("    ]),")
    w("]")
    w("# flexjoint DOF labels in flexjoint's numbering: (node, branch or None, dof, OpenSees node tag, dof index 0-5)")
    w("LABELS = [")
    for node, branch, dof, t, c in labels:
        w(f"    ({node}, {branch}, {dof!r}, {t}, {c}),")
    w("]")
    w(_SCRIPT_BODY)
    return "\n".join(out)


_SCRIPT_BODY = '''

def build():
    ops.wipe()
    ops.model("basic", "-ndm", 3, "-ndf", 6)
    for tag, x, y, z in NODES:
        ops.node(tag, x, y, z)
    for tag, flags in FIX:
        ops.fix(tag, *flags)
    for eid, i, j, E, G, A, J, Iy, Iz, Asy, Asz, vecxz, oi, oj in BEAMS:
        ops.geomTransf("Linear", eid, *vecxz, "-jntOffset", *oi, *oj)
        if Asy is None:
            ops.element("elasticBeamColumn", eid, i, j, A, E, G, J, Iy, Iz, eid)
        else:
            ops.element("ElasticTimoshenkoBeam", eid, i, j, E, G, A, J, Iy, Iz, Asy, Asz, eid)
    tag = max([b[0] for b in BEAMS] + [0]) + 1
    for i, j, ks, dirs in SPRINGS:
        mats = []
        for k in ks:
            ops.uniaxialMaterial("Elastic", tag, k)
            mats.append(tag)
            tag += 1
        ops.element("zeroLength", tag, i, j, "-mat", *mats, "-dir", *dirs)
        tag += 1
    for r, c, dofs in EQUAL:
        ops.equalDOF(r, c, *dofs)


def solve(loads):
    """Displacements {node tag: 6 values} under one load case."""
    build()
    ops.timeSeries("Linear", 1)
    ops.pattern("Plain", 1, 1)
    for tag, f in loads:
        ops.load(tag, *f)
    ops.system("FullGeneral" if len(NODES) <= 500 else "UmfPack")
    ops.constraints("Transformation")
    ops.numberer("RCM")
    ops.algorithm("Linear")
    ops.integrator("LoadControl", 1.0)
    ops.analysis("Static")
    if ops.analyze(1) != 0:
        raise SystemExit("OpenSees analysis failed")
    out = {tag: ops.nodeDisp(tag) for tag, *_ in NODES}
    ops.wipe()
    return out


def main(argv):
    rows = ["case,node,branch,dof,value,sigma"]
    for name, loads in CASES:
        u = solve(loads)
        for node, branch, dof, tag, c in LABELS:
            rows.append(f"{name},{node},{'' if branch is None else branch},{dof},{u[tag][c]:.17e},")
    text = "\\n".join(rows) + "\\n"
    if len(argv) > 1:
        with open(argv[1], "w", encoding="utf-8") as f:
            f.write(text)
    else:
        sys.stdout.write(text)


if __name__ == "__main__":
    main(sys.argv)
'''


def _f16(x: float) -> str:
    """A real in at most 16 characters (a Nastran large field), with as many digits as fit:
    Python's shortest repr when it fits, else the mantissa with Nastran's implicit exponent
    (``-1.2345678901+5``)."""
    x = float(x)
    if not math.isfinite(x):
        from .errors import NumericalError

        raise NumericalError(f"refusing to write a non-finite value ({x}) to a Nastran deck")
    r = repr(x)
    if len(r) <= 16 and ("e" in r or "." in r):
        return r
    for p in range(15, -1, -1):
        m, ex = f"{x:.{p}e}".split("e")
        t = f"{m}{'-' if int(ex) < 0 else '+'}{abs(int(ex))}"
        if len(t) <= 16:
            return t
    raise AssertionError(x)  # pragma: no cover: p = 0 always fits


def _field(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        raise TypeError(v)
    if isinstance(v, int | np.integer):
        return str(int(v))
    if isinstance(v, str):
        return v
    return _f16(v)


def _card(name: str, fields) -> list[str]:
    """A large-field (16-character) card: ``NAME*`` then fields 2-5, continuation lines ``*``
    with four fields each (fields 6-9, 10-13, ...); blank continuation markers."""
    fields = list(fields)
    while fields and fields[-1] is None:
        fields.pop()
    cells = [_field(v) for v in fields]
    for c in cells:
        if len(c) > 16:
            from .errors import InputError

            raise InputError(f"{name}: field '{c}' is longer than 16 characters")
    lines = []
    for i in range(0, max(len(cells), 1), 4):
        head = f"{name}*" if i == 0 else "*"
        lines.append((head.ljust(8) + "".join(c.ljust(16) for c in cells[i:i + 4])).rstrip())
    return lines


def _logical(fields: list, keyword_fields: list) -> list:
    """``fields`` then, aligned at the start of a new logical (8-field) line, ``keyword_fields``
    (GENEL's UD / K / S blocks start in field 2 of a continuation)."""
    n = len(fields) + 1  # fields used so far, with the card name
    pad = (-(n - 1)) % 8
    return fields + [None] * pad + keyword_fields


def to_bdf(model: Model, result=None) -> str:
    """The text of a Nastran bulk-data deck (no executive or case control: ``INCLUDE`` it)
    of ``model`` (with the parameters of the RESULT.json ``result`` when given), in large-field
    format: GRID, CBAR with its orientation vector (and WA/WB for joint ``offsets``/``zone``),
    PBAR (K1 = Asy/A, K2 = Asz/A when shear areas are given) and MAT1 per section, SPC1 (SID 1)
    and grounded CELAS2 for supports, FORCE/MOMENT with one SID per load case (1, 2, ... in
    the model's order; the comments list the subcases).

    A joint node becomes one coincident GRID per branch (the first keeps the node id, or with
    ``kt`` the node id is a centre GRID with its rotations held by SPC1); their translations are
    tied by an RBE2 (CM = 123) to the first branch, or with ``kt`` joined to the centre by
    translational CELAS2. An uncoupled joint is one CELAS2 per spring between the rotations
    (C = 4, 5, 6, global axes) of its two branch GRIDs; a coupled joint is a GENEL with
    independent DOFs the rotations of branches 1..n-1, dependent DOFs those of branch n,
    K = K_c (the core's K_J on branches 1..n-1) and S the stacked 3x3 identities (a rigid
    rotation of the joint). Refused (:class:`JointError`): rigid springs (``rigid``)."""
    if result is not None:
        model = with_result(model, result)
    d = json.loads(model.to_json())
    xyz = {n["id"]: [float(x) for x in n["xyz"]] for n in d["nodes"]}
    joints = d.get("joints", [])
    joint_at = {jt["node"]: jt for jt in joints}
    for jt in joints:
        if jt.get("rigid"):
            raise JointError(f"joint {jt['id']}: rigid springs ({', '.join(jt['rigid'])}) are not exported to "
                             "Nastran; give them a (large) stiffness instead")
    next_id = max([*xyz, *(e["id"] for e in d["elements"])]) + 1
    grid_of = {}
    grids = [(n["id"], xyz[n["id"]]) for n in d["nodes"]]
    comments = []
    for jt in joints:
        node, kt = jt["node"], jt.get("kt") or []
        for k, b in enumerate(jt["branches"]):
            if k == 0 and not kt:
                grid_of[(node, b)] = node
            else:
                grid_of[(node, b)] = next_id
                grids.append((next_id, xyz[node]))
                next_id += 1
            comments.append(f"$ joint {jt['id']} node {node} branch {k + 1} element {b}: GRID {grid_of[(node, b)]}")
        if kt:
            comments.append(f"$ joint {jt['id']} node {node} centre: GRID {node}")

    def eid():
        nonlocal next_id
        next_id += 1
        return next_id - 1

    lines = [f"$ flexjoint {__version__}: model {d.get('name', '')!r} (flexjoint export --format bdf; docs/interop.md)",
             "$ bulk data only: INCLUDE this file after BEGIN BULK. Units are the model's (SI).",
             "$ case control: SPC = 1 and, per load case, SUBCASE k / LOAD = k:"]
    for k, case in enumerate(d.get("load_cases", []), start=1):
        lines.append(f"$   load case {case['name']!r}: LOAD = {k}")
    lines += comments
    for g, p in grids:
        lines += _card("GRID", [g, None, *p])
    mid = {}
    for i, s in enumerate(d["sections"], start=1):
        mid[s["id"]] = i
        lines.append(f"$ section {s['id']}")
        lines += _card("MAT1", [i, float(s["E"]), float(s["G"])])
        k1 = None if s.get("Asy") is None else float(s["Asy"]) / float(s["A"])
        k2 = None if s.get("Asz") is None else float(s["Asz"]) / float(s["A"])
        i12 = float(s.get("Iyz", 0.0))
        # Nastran's plane 1 is the element x-y plane: I1 = Izz (flexjoint Iz), I2 = Iyy (flexjoint Iy).
        lines += _card("PBAR", [i, i, float(s["A"]), float(s["Iz"]), float(s["Iy"]), float(s["J"]), None, None,
                                *[None] * 8, k1, k2, i12 if i12 != 0.0 else None])
    for e in d["elements"]:
        ends = [grid_of[(n, e["id"])] if n in joint_at else n for n in e["nodes"]]
        offs = [_end_offset(joint_at.get(n), e, n, xyz) for n in e["nodes"]]
        vecxz = np.array(_vecxz(e, xyz, offs))
        a = np.array(xyz[e["nodes"][0]]) + offs[0]
        b = np.array(xyz[e["nodes"][1]]) + offs[1]
        x = (b - a) / np.linalg.norm(b - a)
        y = np.cross(vecxz, x)  # Nastran's v lies in the x-y plane (plane 1): flexjoint's local y
        y /= np.linalg.norm(y)
        fields = [e["id"], mid[e["section"]], *ends, *(float(v) for v in y), None]
        if any(v != 0.0 for o in offs for v in o):
            fields += [None, None, *offs[0], *offs[1]]
        lines += _card("CBAR", fields)
    spc = {}
    for s in d.get("supports", []):
        for dof in s.get("fixed", []):
            c = DOFS.index(dof)
            jt = joint_at.get(s["node"])
            targets = [grid_of[(s["node"], b)] for b in jt["branches"]] if jt is not None and c >= 3 else [s["node"]]
            for g in targets:
                spc.setdefault(g, set()).add(c + 1)
        for sp in s.get("springs", []):
            c = DOFS.index(sp["dof"])
            jt = joint_at.get(s["node"])
            targets = [grid_of[(s["node"], b)] for b in jt["branches"]] if jt is not None and c >= 3 else [s["node"]]
            for g in targets:
                lines += _card("CELAS2", [eid(), float(sp["k"]), g, c + 1])
    for ji, jt in enumerate(joints):
        node, br, kt = jt["node"], jt["branches"], jt.get("kt") or []
        n = len(br)
        g = [grid_of[(node, b)] for b in br]
        lines.append(f"$ joint {jt['id']} ({jt['model']}, {n} branches)")
        if kt:
            for gb, k in zip(g, kt):
                for c in range(3):
                    lines += _card("CELAS2", [eid(), float(k[c]), node, c + 1, gb, c + 1])
            spc.setdefault(node, set()).update({4, 5, 6})
        else:
            lines += _card("RBE2", [eid(), g[0], 123, *g[1:]])
        if jt["model"] == "uncoupled":
            names = model.joint_parameter_names(ji)
            for (a, b, c), k, nm in zip(_springs(model, ji, n), jt["parameters"], names):
                lines.append(f"$ {nm}")
                lines += _card("CELAS2", [eid(), float(k), g[a], 4 + c, g[b], 4 + c])
        else:
            KJ = np.asarray(model.joint_stiffness(ji, np.asarray(jt["parameters"], dtype=float)))
            m = 3 * n - 3
            Kc = KJ[:m, :m]
            ui = [v for b in range(n - 1) for c in range(3) for v in (g[b], 4 + c)]
            fields = [eid(), None, *ui]
            fields = _logical(fields, ["UD", *[v for c in range(3) for v in (g[n - 1], 4 + c)]])
            fields = _logical(fields, ["K", *[float(Kc[i, j]) for j in range(m) for i in range(j, m)]])
            S = np.tile(np.eye(3), (n - 1, 1))
            fields = _logical(fields, ["S", *[float(v) for v in S.ravel()]])
            lines += _card("GENEL", fields)
    for g in sorted(spc):
        lines += _card("SPC1", [1, "".join(str(c) for c in sorted(spc[g])), g])
    for k, case in enumerate(d.get("load_cases", []), start=1):
        f = {}
        for ld in case["loads"]:
            node, c = ld["node"], DOFS.index(ld["dof"])
            gid = grid_of[(node, ld["branch"])] if node in joint_at and c >= 3 else node
            f.setdefault(gid, [0.0] * 6)[c] += float(ld["value"])
        lines.append(f"$ load case {case['name']!r}")
        for gid in sorted(f):
            for card, part in (("FORCE", f[gid][:3]), ("MOMENT", f[gid][3:])):
                if any(v != 0.0 for v in part):  # scale 1.0, the components as given (no rounding)
                    lines += _card(card, [k, gid, 0, 1.0, *part])
    lines.append("")
    return "\n".join(lines)


def export(model: Model, fmt: str = "json", result=None) -> str:
    """The text of ``model`` (with the RESULT.json ``result``'s parameters when given) in format
    ``fmt``: ``json`` (the model file), ``opensees`` (:func:`to_opensees`) or ``bdf`` (:func:`to_bdf`)."""
    from .errors import InputError

    if fmt == "json":
        return (with_result(model, result) if result is not None else model).to_json()
    if fmt == "opensees":
        return to_opensees(model, result)
    if fmt == "bdf":
        return to_bdf(model, result)
    raise InputError(f"unknown export format '{fmt}' (formats: {', '.join(FORMATS)})")
