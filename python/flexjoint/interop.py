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
import os

import numpy as np

from ._core import Model, __version__
from .errors import JointError, ModelError

__all__ = ["FORMATS", "export", "from_bdf", "to_bdf", "to_opensees", "with_result"]

FORMATS = ("json", "opensees", "bdf")
DOFS = ("ux", "uy", "uz", "rx", "ry", "rz")


def with_result(model: Model, result) -> Model:
    """``model`` with the joint models and parameters of a RESULT.json (a path or a parsed
    document of ``flexjoint identify``), and its rigid zones if it has any. The result is read
    by name (``compare.read_result``): a joint it does not know is a :class:`JointError`, a
    malformed file a :class:`FileFormatError`."""
    from .compare import _with_result, read_result, read_zones

    source = "result"
    if not isinstance(result, dict):
        from .compare import _load_result_file

        source = str(result)
        result = _load_result_file(result, "--result")
    res = read_result(result, model, source=source)
    missing = [j for j in model.joint_ids if j not in res]
    if missing:
        raise JointError(f"the result has no parameters for joint(s) {', '.join(missing)} of model '{model.name}'")
    kinds = {k for k, _ in res.values()}
    if len(kinds) != 1:
        raise JointError(f"the result mixes joint models ({', '.join(sorted(kinds))}); export takes one joint "
                         "model for every joint")
    return _with_result(model, kinds.pop(), res, read_zones(result, model, source=source))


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


def _label(text: str) -> str:
    """An id in a deck comment: a JSON string without spaces (no id can end the comment line)."""
    return json.dumps(text, ensure_ascii=True).replace(" ", "\\u0020")


def _unlabel(text: str):
    """The id of :func:`_label` (None when the comment is not one)."""
    try:
        v = json.loads(text)
    except json.JSONDecodeError:
        return None
    return v if isinstance(v, str) else None


def _check_ids(d: dict, limit: int, what: str, extra: int) -> None:
    """A :class:`ModelError` when a node or element id (or one of the ``extra`` ids the writer
    adds above the largest) does not fit ``what``'s ids (at most ``limit``)."""
    ids = [n["id"] for n in d["nodes"]] + [e["id"] for e in d["elements"]]
    top = max(ids)
    if top + extra > limit:
        kind = "node" if top in {n["id"] for n in d["nodes"]} else "element"
        raise ModelError(f"{kind} id {top} (with the {extra} ids the writer adds above it) exceeds {what}'s largest "
                         f"id {limit}; renumber the model")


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
    n_extra = sum(len(j["branches"]) for j in d.get("joints", [])) + len(d["nodes"]) + 1
    _check_ids(d, 2**31 - 1 - 10 * n_extra, "OpenSees (32-bit tags)", n_extra)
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
          f"# section {sec['id']!r}")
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
    n_extra = 20 * (len(d["nodes"]) + sum(len(j["branches"]) ** 2 for j in joints)) + 1
    _check_ids(d, 99_999_999, "Nastran (8 digits)", n_extra)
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
            comments.append(f"$ joint {_label(jt['id'])} node {node} branch {k + 1} element {b}: "
                            f"GRID {grid_of[(node, b)]}")
        if kt:
            comments.append(f"$ joint {_label(jt['id'])} node {node} centre: GRID {node}")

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
        lines.append(f"$ section {_label(s['id'])}")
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
        lines.append(f"$ joint {_label(jt['id'])} ({jt['model']}, {n} branches)")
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


# ---------------------------------------------------------------------------------------------
# Import: a Nastran bulk-data deck in the cards the exporter writes.

_IMPORTED = ("GRID", "MAT1", "PBAR", "CBAR", "SPC1", "CELAS2", "RBE2", "GENEL", "FORCE", "MOMENT")


def _bdf_cards(text: str, source: str):
    """[(card name, [fields 2..], line number)] of the bulk data of ``text``: small-field (8),
    large-field (16, ``NAME*``) and free-field (commas) cards with their continuations; the
    bulk data starts after ``BEGIN BULK`` when the deck has one and ends at ``ENDDATA``."""
    from .errors import FileFormatError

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

    from .errors import FileFormatError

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
    from .errors import FileFormatError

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
    from .errors import FileFormatError

    if isinstance(path_or_text, str) and "\n" in path_or_text:
        text, src = path_or_text, source or "deck"
    else:
        from .errors import FileError

        src = source or str(path_or_text)
        try:
            with open(path_or_text, encoding="utf-8") as f:
                text = f.read()
        except OSError as e:
            raise FileError(f"cannot read '{src}': {e.strerror or e}") from None
        except UnicodeDecodeError as e:
            raise FileFormatError(f"{src}: not UTF-8 text ({e.reason} at byte {e.start})") from None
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
