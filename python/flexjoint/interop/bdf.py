"""The model as a Nastran bulk-data deck to INCLUDE (docs/interop.md, "Nastran")."""

from __future__ import annotations

import json
import math

import numpy as np

from .._core import Model, __version__
from ..errors import JointError
from ._common import DOFS, _check_ids, _end_offset, _label, _springs, _vecxz, with_result


def _f16(x: float) -> str:
    """A real in at most 16 characters (a Nastran large field), with as many digits as fit:
    Python's shortest repr when it fits, else the mantissa with Nastran's implicit exponent
    (``-1.2345678901+5``); always with a decimal point, which a Nastran real needs (``4.e-09``,
    never ``4e-09``)."""
    x = float(x)
    if not math.isfinite(x):
        from ..errors import NumericalError

        raise NumericalError(f"refusing to write a non-finite value ({x}) to a Nastran deck")
    r = repr(x)
    if "e" in r and "." not in r:  # a Nastran real has a decimal point: 4e-09 -> 4.e-09
        r = r.replace("e", ".e")
    if len(r) <= 16 and ("e" in r or "." in r):
        return r
    for p in range(15, -1, -1):
        m, ex = f"{x:.{p}e}".split("e")
        m = m if "." in m else m + "."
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
            from ..errors import InputError

            raise InputError(f"{name}: field '{c}' is longer than 16 characters")
    lines = []
    for i in range(0, max(len(cells), 1), 4):
        head = f"{name}*" if i == 0 else "*"
        lines.append((head.ljust(8) + "".join(c.ljust(16) for c in cells[i:i + 4])).rstrip())
    return lines


def _logical(fields: list, keyword_fields: list) -> list:
    """``fields`` then, aligned at the start of a new logical (8-field) line, ``keyword_fields``
    (GENEL's UD / K / S blocks start in field 2 of a continuation; UD is followed by a blank
    field, K and S by their first value)."""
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
    rotation of the joint). Refused (:class:`JointError`): rigid springs (``rigid``) and the full
    joint model."""
    if result is not None:
        model = with_result(model, result)
    d = json.loads(model.to_json())
    joints = d.get("joints", [])
    for jt in joints:
        if jt["model"] == "full":
            raise JointError(f"joint {jt['id']}: the full joint model is not exported to Nastran (it would be a GENEL "
                             "on its branches' far nodes, with its branch elements left out; not built)")
        if jt.get("rigid"):
            raise JointError(f"joint {jt['id']}: rigid springs ({', '.join(jt['rigid'])}) are not exported to "
                             "Nastran; give them a (large) stiffness instead")
    n_extra = 20 * (len(d["nodes"]) + sum(len(j["branches"]) ** 2 for j in joints)) + 1
    _check_ids(d, 99_999_999, "Nastran (8 digits)", n_extra)
    w = _Ids(d)
    lines = [f"$ flexjoint {__version__}: model {d.get('name', '')!r} (flexjoint export --format bdf; docs/interop.md)",
             "$ bulk data only: INCLUDE this file after BEGIN BULK. Units are the model's (SI).",
             "$ case control: SPC = 1 and, per load case, SUBCASE k / LOAD = k:"]
    for k, case in enumerate(d.get("load_cases", []), start=1):
        lines.append(f"$   load case {case['name']!r}: LOAD = {k}")
    lines += w.comments
    for g, p in w.grids:
        lines += _card("GRID", [g, None, *p])
    mid = _section_cards(d, lines)
    _element_cards(d, w, mid, lines)
    spc = _support_cards(d, w, lines)
    _joint_cards(model, d, w, spc, lines)
    for g in sorted(spc):
        lines += _card("SPC1", [1, "".join(str(c) for c in sorted(spc[g])), g])
    _load_cards(d, w, lines)
    lines.append("")
    return "\n".join(lines)


class _Ids:
    """GRIDs and new ids: a joint node is one GRID per branch (the first keeps the node id, or
    with ``kt`` the node id is the centre); ``eid()`` numbers the added elements."""

    def __init__(self, d: dict):
        self.xyz = {n["id"]: [float(x) for x in n["xyz"]] for n in d["nodes"]}
        self.joint_at = {jt["node"]: jt for jt in d.get("joints", [])}
        self.next = max([*self.xyz, *(e["id"] for e in d["elements"])]) + 1
        self.grid_of = {}
        self.grids = [(n["id"], self.xyz[n["id"]]) for n in d["nodes"]]
        self.comments = []
        for jt in d.get("joints", []):
            node, kt = jt["node"], jt.get("kt") or []
            for k, b in enumerate(jt["branches"]):
                if k == 0 and not kt:
                    self.grid_of[(node, b)] = node
                else:
                    self.grid_of[(node, b)] = self.eid()
                    self.grids.append((self.grid_of[(node, b)], self.xyz[node]))
                self.comments.append(f"$ joint {_label(jt['id'])} node {node} branch {k + 1} element {b}: "
                                     f"GRID {self.grid_of[(node, b)]}")
            if kt:
                self.comments.append(f"$ joint {_label(jt['id'])} node {node} centre: GRID {node}")

    def eid(self) -> int:
        self.next += 1
        return self.next - 1

    def targets(self, node, c):
        """GRIDs of a support on DOF c at ``node``: a rotation at a joint on every branch GRID."""
        jt = self.joint_at.get(node)
        return [self.grid_of[(node, b)] for b in jt["branches"]] if jt is not None and c >= 3 else [node]


def _section_cards(d: dict, lines: list) -> dict:
    """MAT1 + PBAR per section; {section id: PID}."""
    mid = {}
    for i, s in enumerate(d["sections"], start=1):
        mid[s["id"]] = i
        lines.append(f"$ section {_label(s['id'])}")
        lines += _card("MAT1", [i, float(s["E"]), float(s["G"])])
        k1 = None if s.get("Asy") is None else float(s["Asy"]) / float(s["A"])
        k2 = None if s.get("Asz") is None else float(s["Asz"]) / float(s["A"])
        i12 = float(s.get("Iyz", 0.0))
        if i12 != 0.0 and (k1 or k2):
            from ..errors import InputError

            raise InputError(f"section '{s['id']}': Iyz = {i12:g} with shear areas (Asy/Asz): Nastran ignores a "
                             "PBAR's K1 and K2 when I12 is not 0, so the deck would solve a shear-rigid bar; export "
                             "the section without Asy/Asz, or with Iyz = 0")
        # Nastran's plane 1 is the element x-y plane: I1 = Izz (flexjoint Iz), I2 = Iyy (flexjoint Iy).
        lines += _card("PBAR", [i, i, float(s["A"]), float(s["Iz"]), float(s["Iy"]), float(s["J"]), None, None,
                                *[None] * 8, k1, k2, i12 if i12 != 0.0 else None])
    return mid


def _element_cards(d: dict, w: _Ids, mid: dict, lines: list) -> None:
    """CBAR per element on its branch GRIDs, v = flexjoint's local y, WA/WB for joint offsets."""
    for e in d["elements"]:
        ends = [w.grid_of[(n, e["id"])] if n in w.joint_at else n for n in e["nodes"]]
        offs = [_end_offset(w.joint_at.get(n), e, n, w.xyz) for n in e["nodes"]]
        vecxz = np.array(_vecxz(e, w.xyz, offs))
        a = np.array(w.xyz[e["nodes"][0]]) + offs[0]
        b = np.array(w.xyz[e["nodes"][1]]) + offs[1]
        x = (b - a) / np.linalg.norm(b - a)
        y = np.cross(vecxz, x)  # Nastran's v lies in the x-y plane (plane 1): flexjoint's local y
        y /= np.linalg.norm(y)
        fields = [e["id"], mid[e["section"]], *ends, *(float(v) for v in y), None]
        if any(v != 0.0 for o in offs for v in o):
            fields += [None, None, *offs[0], *offs[1]]
        lines += _card("CBAR", fields)


def _support_cards(d: dict, w: _Ids, lines: list) -> dict:
    """Grounded CELAS2 for support springs; {GRID: fixed components} for SPC1."""
    spc = {}
    for s in d.get("supports", []):
        for dof in s.get("fixed", []):
            c = DOFS.index(dof)
            for g in w.targets(s["node"], c):
                spc.setdefault(g, set()).add(c + 1)
        for sp in s.get("springs", []):
            c = DOFS.index(sp["dof"])
            for g in w.targets(s["node"], c):
                lines += _card("CELAS2", [w.eid(), float(sp["k"]), g, c + 1])
    return spc


def _joint_cards(model: Model, d: dict, w: _Ids, spc: dict, lines: list) -> None:
    """Per joint: RBE2 (or kt CELAS2 to the centre), then CELAS2 per uncoupled spring or one GENEL."""
    for ji, jt in enumerate(d.get("joints", [])):
        node, br, kt = jt["node"], jt["branches"], jt.get("kt") or []
        n = len(br)
        g = [w.grid_of[(node, b)] for b in br]
        lines.append(f"$ joint {_label(jt['id'])} ({jt['model']}, {n} branches)")
        if kt:
            for gb, k in zip(g, kt):
                for c in range(3):
                    lines += _card("CELAS2", [w.eid(), float(k[c]), node, c + 1, gb, c + 1])
            spc.setdefault(node, set()).update({4, 5, 6})
        else:
            lines += _card("RBE2", [w.eid(), g[0], 123, *g[1:]])
        if jt["model"] == "uncoupled":
            names = model.joint_parameter_names(ji)
            for (a, b, c), k, nm in zip(_springs(model, ji, n), jt["parameters"], names):
                lines.append(f"$ {nm}")
                lines += _card("CELAS2", [w.eid(), float(k), g[a], 4 + c, g[b], 4 + c])
        else:
            lines += _genel(model, ji, jt, g, w.eid())


def _genel(model: Model, ji: int, jt: dict, g: list, eid: int) -> list:
    """GENEL: UI = rotations of branches 1..n-1, UD = branch n, K = K_c, S = stacked identities."""
    n = len(g)
    KJ = np.asarray(model.joint_stiffness(ji, np.asarray(jt["parameters"], dtype=float)))
    m = 3 * n - 3
    Kc = KJ[:m, :m]
    ui = [v for b in range(n - 1) for c in range(3) for v in (g[b], 4 + c)]
    fields = [eid, None, *ui]
    # the reference layout (MSC QRG): "UD", a blank field, then UD1 CD1 ...
    fields = _logical(fields, ["UD", None, *[v for c in range(3) for v in (g[n - 1], 4 + c)]])
    fields = _logical(fields, ["K", *[float(Kc[i, j]) for j in range(m) for i in range(j, m)]])
    S = np.tile(np.eye(3), (n - 1, 1))
    fields = _logical(fields, ["S", *[float(v) for v in S.ravel()]])
    return _card("GENEL", fields)


def _load_cards(d: dict, w: _Ids, lines: list) -> None:
    """FORCE/MOMENT with SID k per load case (scale 1.0); a moment at a joint on its branch's GRID."""
    for k, case in enumerate(d.get("load_cases", []), start=1):
        f = {}
        for ld in case["loads"]:
            node, c = ld["node"], DOFS.index(ld["dof"])
            gid = w.grid_of[(node, ld["branch"])] if node in w.joint_at and c >= 3 else node
            f.setdefault(gid, [0.0] * 6)[c] += float(ld["value"])
        lines.append(f"$ load case {case['name']!r}")
        for gid in sorted(f):
            for card, part in (("FORCE", f[gid][:3]), ("MOMENT", f[gid][3:])):
                if any(v != 0.0 for v in part):  # scale 1.0, the components as given (no rounding)
                    lines += _card(card, [k, gid, 0, 1.0, *part])
