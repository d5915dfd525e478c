"""The full model as a standalone OpenSeesPy script (docs/interop.md, "OpenSees")."""

from __future__ import annotations

import json

from .._core import Model, __version__
from ..errors import JointError, ModelError
from ._common import DOFS, _check_ids, _end_offset, _f, _springs, _vec, _vecxz, with_result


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
    _refuse(d)
    t = _Tags(d)
    _supports(d, t)
    _joints(model, d, t)
    beams = _beams(d, t)
    return _script(d, t, beams, _cases(d, t), _labels(model, t))


def _refuse(d: dict) -> None:
    """What OpenSees' elements cannot carry exactly: a named error."""
    for jt in d.get("joints", []):
        if jt["model"] == "full":
            raise JointError(f"joint {jt['id']}: the full joint model has no exact OpenSees element (a full matrix "
                             "on the 6n DOFs of its branches' far nodes) and no Nastran export either; identify "
                             "the uncoupled model to export")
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


class _Tags:
    """OpenSees node tags: ordinary nodes keep their id; at a joint node the first branch keeps
    the id (without kt; with kt the id is the centre) and every other branch gets a new tag.
    Collects the fixities, zeroLength springs and equalDOF ties the other stages add."""

    def __init__(self, d: dict):
        self.xyz = {n["id"]: [float(x) for x in n["xyz"]] for n in d["nodes"]}
        self.joint_at = {jt["node"]: jt for jt in d.get("joints", [])}
        self.next = max(self.xyz) + 1
        self.of = {(n["id"], None): n["id"] for n in d["nodes"]}   # (node, branch or None) -> tag
        self.nodes = [(n["id"], self.xyz[n["id"]]) for n in d["nodes"]]
        self.fix = {}       # tag -> 6 flags
        self.springs = []   # (i, j, [k], [dir]) zeroLength, global axes
        self.equal = []     # (retained, constrained, dofs)
        for jt in d.get("joints", []):
            node, kt = jt["node"], jt.get("kt") or []
            for k, b in enumerate(jt["branches"]):
                self.of[(node, b)] = node if k == 0 and not kt else self.new(self.xyz[node])

    def new(self, p) -> int:
        self.nodes.append((self.next, p))
        self.next += 1
        return self.next - 1

    def fixed(self, tag, c):
        self.fix.setdefault(tag, [0] * 6)[c] = 1

    def targets(self, node, c):
        """OpenSees tags of a support on flexjoint DOF c at ``node`` (no branch)."""
        jt = self.joint_at.get(node)
        if jt is None or c < 3:
            return [node]  # at a joint: the centre (kt) or the first branch's node (the equalDOF master)
        return [self.of[(node, b)] for b in jt["branches"]]


def _supports(d: dict, t: _Tags) -> None:
    """Fixed DOFs (``fix``) and ground springs (zeroLength to a fixed ground node)."""
    ground = {}
    for s in d.get("supports", []):
        for dof in s.get("fixed", []):
            for tag in t.targets(s["node"], DOFS.index(dof)):
                t.fixed(tag, DOFS.index(dof))
        for sp in s.get("springs", []):
            c = DOFS.index(sp["dof"])
            for tag in t.targets(s["node"], c):
                if tag not in ground:
                    ground[tag] = t.new(t.xyz[s["node"]])
                    t.fix[ground[tag]] = [1] * 6
                t.springs.append((ground[tag], tag, [float(sp["k"])], [c + 1]))


def _joints(model: Model, d: dict, t: _Tags) -> None:
    """Per joint: equalDOF (or kt springs to the centre) and one rotational zeroLength per
    branch pair carrying its springs (the core's layout, ``_springs``)."""
    for ji, jt in enumerate(d.get("joints", [])):
        node, branches, kt = jt["node"], jt["branches"], jt.get("kt") or []
        btags = [t.of[(node, b)] for b in branches]
        if kt:
            for tag, k in zip(btags, kt):
                t.springs.append((node, tag, [float(x) for x in k], [1, 2, 3]))
            for c in (3, 4, 5):  # the centre carries translations only
                t.fixed(node, c)
        else:
            for tag in btags[1:]:
                t.equal.append((btags[0], tag, (1, 2, 3)))
        by_pair = {}
        for (a, b, c), k in zip(_springs(model, ji, len(branches)), jt["parameters"]):
            ks, dirs = by_pair.setdefault((a, b), ([], []))
            ks.append(float(k))
            dirs.append(4 + c)
        for (a, b), (ks, dirs) in by_pair.items():
            t.springs.append((btags[a], btags[b], ks, dirs))


def _beams(d: dict, t: _Tags) -> list:
    """(element id, end tags, section, vecxz, end offsets) per element; offsets from the joint
    (``offsets``, or ``zone`` x the member axis away from the node)."""
    sections = {s["id"]: s for s in d["sections"]}
    beams = []
    for e in d["elements"]:
        sec = sections[e["section"]]
        ends = [t.of[(n, e["id"])] if n in t.joint_at else n for n in e["nodes"]]
        offs = [_end_offset(t.joint_at.get(n), e, n, t.xyz) for n in e["nodes"]]
        if sec.get("Asy") is not None and any(v != 0.0 for o in offs for v in o):
            raise ModelError(f"element {e['id']}: a Timoshenko section ({sec['id']}, with Asy/Asz) on a branch "
                             "with a rigid offset or zone is not exported to OpenSees: its ElasticTimoshenkoBeam "
                             "does not apply geomTransf -jntOffset (the OpenSees result differs by ~10%)")
        beams.append((e["id"], ends, sec, [float(v) for v in _vecxz(e, t.xyz, offs)], offs))
    return beams


def _cases(d: dict, t: _Tags) -> list:
    """(name, [(tag, 6 load components)]) per load case; a moment at a joint on its branch's node."""
    cases = []
    for case in d.get("load_cases", []):
        f = {}
        for ld in case["loads"]:
            node, c = ld["node"], DOFS.index(ld["dof"])
            tag = t.of[(node, ld["branch"])] if node in t.joint_at and c >= 3 else node
            f.setdefault(tag, [0.0] * 6)[c] += float(ld["value"])
        cases.append((case["name"], sorted(f.items())))
    return cases


def _labels(model: Model, t: _Tags) -> list:
    """(node, branch, dof, OpenSees tag, dof index) of every flexjoint DOF, in the core's order."""
    labels = []
    for node, branch, dof in model.dof_labels():
        c = DOFS.index(dof)
        jt = t.joint_at.get(node)
        use_branch = jt is not None and (c >= 3 or (jt.get("kt") and branch is not None))
        labels.append((node, branch, dof, t.of[(node, branch)] if use_branch else node, c))
    return labels


def _script(d: dict, t: _Tags, beams, cases, labels) -> str:
    """The script's text: the tables, then :data:`_SCRIPT_BODY`."""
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
    for tag, p in t.nodes:
        w(f"    ({tag}, {_f(p[0])}, {_f(p[1])}, {_f(p[2])}),")
    w("]")
    w("# (tag, fixity ux uy uz rx ry rz)")
    w("FIX = [")
    for tag in sorted(t.fix):
        w(f"    ({tag}, {tuple(t.fix[tag])}),")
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
    for i, j, ks, dirs in t.springs:
        w(f"    ({i}, {j}, {_vec(ks)}, {tuple(dirs)}),")
    w("]")
    w("# equalDOF: (retained node, constrained node, dofs)")
    w("EQUAL = [")
    for r, c, dofs in t.equal:
        w(f"    ({r}, {c}, {dofs}),")
    w("]")
    w("# load cases: (name, [(node tag, (Fx, Fy, Fz, Mx, My, Mz)), ...])")
    w("CASES = [")
    for name, loads in cases:
        w(f"    ({name!r}, [")
        for tag, f in loads:
            w(f"        ({tag}, {_vec(f)}),")
        w("    ]),")
    w("]")
    w("# flexjoint DOF labels in flexjoint's numbering: (node, branch or None, dof, OpenSees node tag, dof index 0-5)")
    w("LABELS = [")
    for node, branch, dof, tag, c in labels:
        w(f"    ({node}, {branch}, {dof!r}, {tag}, {c}),")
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
