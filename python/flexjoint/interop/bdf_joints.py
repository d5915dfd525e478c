"""Joints of a Nastran deck (docs/interop.md, "Import"): clusters of coincident GRIDs linked
by RBE2 (CM = 123), CBUSH, CELAS1/CELAS2 or GENEL, and GRIDs the user names, turned into
flexjoint joints.

The rotational stiffness of a cluster is assembled on the three rotations of each of its GRIDs;
the GRIDs that carry no bar (a star's centre) are condensed out (Schur complement, a linear
solve), which leaves K_J on the branch rotations. Without a GENEL and when K_J joins only the
same rotation component of two branches, the joint is the uncoupled model with k_cab =
-K_J[3a+c, 3b+c] (so a CBUSH or CELAS star with k_a per branch becomes, exactly, the springs
k_a k_b / Σk of the star-mesh transformation); otherwise it is the coupled model with K_c =
K_J[:3n-3, :3n-3]. Translations are tied by the RBE2 (one joint node) or sprung to one centre
GRID (flexjoint's ``kt``)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .bdf_cards import Card, int_in, is_int_field


@dataclass
class Joint:
    node: int                      # the joint's node id (a GRID of the cluster)
    grids: list[int]               # branch GRIDs, in branch order
    branches: list[int]            # the bar on each branch GRID
    centre: list[int] = field(default_factory=list)  # GRIDs without a bar (condensed)
    kt: list | None = None         # [kx, ky, kz] per branch (translations sprung to the centre)
    KJ: np.ndarray | None = None   # 3n x 3n on the branch rotations
    coupled: bool = False
    free_rotation_centre: bool = False  # the centre carries no rotational stiffness (kt decks)
    start: float | None = None     # a user-named GRID: every spring at this value
    location: list | None = None   # a CBUSH with a length: the joint node at its spring location S
    shift: dict = field(default_factory=dict)  # its branch GRID -> X(GRID) - S (the rigid link)
    card: Card | None = None       # that CBUSH


def _find(parent, g):
    while parent[g] != g:
        parent[g] = parent[parent[g]]
        g = parent[g]
    return g


def _coincident(xyz, gs) -> bool:
    p = np.array([xyz[g] for g in gs])
    scale = max(1.0, float(np.max(np.abs(p))))
    return bool(np.all(np.abs(p - p[0]) <= 1e-12 * scale))


def _pbush_k(c: Card, pbush: dict) -> list[float]:
    pid = c.int(1, c.int(0))  # blank: the EID, as Nastran
    if pid not in pbush:
        raise c.error(f"CBUSH {c.s(0)} names PBUSH {pid}, which the deck does not have")
    p = pbush[pid]
    p.used = True
    f = [x.upper() for x in p.fields]
    if "K" not in f:
        raise p.error(f"PBUSH {pid} has no K line (stiffnesses); other forms are not imported")
    i = f.index("K")
    return [p.real(i + 1 + q, 0.0) for q in range(6)]


def connectors(deck, pbush: dict):
    """The RBE2, CBUSH, CELAS1/CELAS2 and GENEL cards whose GRIDs coincide: [(card, [GRIDs])]."""
    out = []
    for c in deck.cards:
        if c.name == "RBE2":
            gm = []
            for i in range(3, len(c.fields)):
                if c.s(i) and not is_int_field(c.s(i)):
                    break  # ALPHA (a real) ends the GMi list
                if c.s(i):
                    gm.append(c.int(i))
            gs = [c.int(1), *gm]
        elif c.name == "CBUSH":
            if not c.s(3) or c.int(3) == 0:
                continue  # grounded: a support
            gs = [c.int(2), c.int(3)]
        elif c.name in ("CELAS1", "CELAS2"):
            if not c.s(4) or c.int(4) == 0:
                continue  # grounded: a support
            gs = [c.int(2), c.int(4)]
        elif c.name == "GENEL":
            ui, ud, _, _ = _genel_dofs(c)
            gs = sorted({g for g, _ in ui + ud})
        else:
            continue
        for g in gs:
            deck.grid(g, c)
        if _coincident(deck.xyz, gs):
            out.append((c, gs))
    return out


def _genel_dofs(c: Card):
    """(UI pairs, UD pairs, index of K, index of S) of a GENEL: UI from field 2, then UD, K, S."""
    vals = [x.upper() for x in c.fields[2:]]
    try:
        iu, ik = vals.index("UD"), vals.index("K")
    except ValueError:
        raise c.error(f"GENEL {c.s(0)}: expected the UD and K blocks (the Z flexibility form is not "
                      "imported)") from None
    is_ = vals.index("S") if "S" in vals else len(vals)
    # The reference layout (MSC QRG, and pyNastran's reader): field 3 blank, UI1 in field 4;
    # "UD", a blank field, then UD1. An earlier flexjoint export put UD1 right after "UD", which
    # Nastran and pyNastran misread: refused by name, never read either way.
    if c.s(1):
        raise c.error(f"GENEL {c.s(0)}: field 3 must be blank (UI1 is in field 4), found '{c.s(1)}'")
    if c.s(3 + iu):
        raise c.error(f"GENEL {c.s(0)}: the field after UD must be blank (UD1 starts two fields after UD, "
                      f"the reference layout), found '{c.s(3 + iu)}': the layout of decks exported by flexjoint "
                      "before issue 25, which Nastran and pyNastran misread; export the deck again")
    ui = [x for x in c.fields[2:2 + iu] if x]
    ud = [x for x in c.fields[4 + iu:2 + ik] if x]
    if len(ui) % 2 or len(ud) % 2:
        raise c.error(f"GENEL {c.s(0)}: UI and UD must be (GRID, component) pairs")
    pairs = [[(int_in(p[2 * q], c.where), int_in(p[2 * q + 1], c.where)) for q in range(len(p) // 2)]
             for p in (ui, ud)]
    for g, comp in pairs[0] + pairs[1]:
        if not 1 <= comp <= 6:
            raise c.error(f"GENEL {c.s(0)}: component {comp} is not 1-6")
    return pairs[0], pairs[1], 2 + ik, 2 + is_


def _genel_matrix(c: Card):
    """GENEL's element stiffness [[K, -KS], [-SᵀK, SᵀKS]] on UI + UD (K: lower triangle by
    columns; S: m x d, row by row)."""
    ui, ud, ik, is_ = _genel_dofs(c)
    m, d = len(ui), len(ud)
    kv = [c.real(i) for i in range(ik + 1, is_) if c.s(i)]
    sv = [c.real(i) for i in range(is_ + 1, len(c.fields)) if c.s(i)]
    if len(kv) != m * (m + 1) // 2 or len(sv) != m * d:
        raise c.error(f"GENEL {c.s(0)}: K needs {m * (m + 1) // 2} values (lower triangle of {m}x{m}) and S "
                      f"{m * d} ({m}x{d}); got {len(kv)} and {len(sv)}")
    K = np.zeros((m, m))
    it = iter(kv)
    for j in range(m):
        for i in range(j, m):
            K[i, j] = K[j, i] = next(it)
    S = np.array(sv).reshape(m, d)
    KS = K @ S
    return ui + ud, np.block([[K, -KS], [-KS.T, S.T @ KS]])


def _dof_vector(deck, g, comp, where):
    """The basic-system direction of component ``comp`` (1-6) at GRID ``g`` (its CD system)."""
    R = deck.rotation_cd(g, where)
    return R[:, (comp - 1) % 3]


def _add_spring(Kr, Kt, index, deck, c: Card, k, g1, c1, g2, c2):
    if (c1 <= 3) != (c2 <= 3):
        raise c.error(f"{c.name} {c.s(0)} joins a translation and a rotation; not imported")
    if c1 <= 3:
        if deck.cd.get(g1, 0) or deck.cd.get(g2, 0) or c1 != c2:
            raise c.error(f"{c.name} {c.s(0)}: a translational spring between coincident GRIDs is imported "
                          "only on the same component in the basic system (flexjoint's kt)")
        Kt.append((c, g1, g2, [k if q == c1 - 1 else 0.0 for q in range(3)]))
        return
    a, b = _dof_vector(deck, g1, c1, c.where), _dof_vector(deck, g2, c2, c.where)
    v = np.zeros(3 * len(index))
    v[3 * index[g1]:3 * index[g1] + 3] += a
    v[3 * index[g2]:3 * index[g2] + 3] -= b
    Kr += k * np.outer(v, v)


def _assemble(deck, members, gs, pbush, pelas):
    """(rotational K on the 3 rotations of each GRID of ``gs``, translational springs
    [(card, GRID a, GRID b, [kx, ky, kz])], the RBE2 cards, whether a GENEL is present)."""
    index = {g: i for i, g in enumerate(gs)}
    Kr = np.zeros((3 * len(gs), 3 * len(gs)))
    Kt, rbe2, genel = [], [], False
    for c, cg in members:
        c.used = True
        if c.name == "RBE2":
            if sorted(c.s(2)) != ["1", "2", "3"]:
                raise c.error(f"RBE2 {c.s(0)} over coincident GRIDs with CM {c.s(2)}: only CM = 123 (the shared "
                              "translations of a flexible joint) is imported")
            rbe2.append((c, cg))
        elif c.name == "CELAS2":
            _add_spring(Kr, Kt, index, deck, c, c.real(1), c.int(2), c.int(3, 0), c.int(4), c.int(5, 0))
        elif c.name == "CELAS1":
            pid = c.int(1, c.int(0))  # blank: the EID, as Nastran
            if pid not in pelas:
                raise c.error(f"CELAS1 {c.s(0)} names PELAS {pid}, which the deck does not have")
            _add_spring(Kr, Kt, index, deck, c, pelas[pid], c.int(2), c.int(3, 0), c.int(4), c.int(5, 0))
        elif c.name == "CBUSH":
            if any(c.s(i) for i in (4, 5, 6)):
                raise c.error(f"CBUSH {c.s(0)} between coincident GRIDs with an orientation (GO or X): give "
                              "its axes by CID")
            k = _pbush_k(c, pbush)
            R = deck.systems.rotation(c.int(7, 0), c.where)
            ga, gb = c.int(2), c.int(3)
            Kt.append((c, ga, gb, None if not any(k[:3]) else (R, k[:3])))
            blk = R @ np.diag(k[3:]) @ R.T
            ia, ib = 3 * index[ga], 3 * index[gb]
            for i, j, s in ((ia, ia, 1), (ib, ib, 1), (ia, ib, -1), (ib, ia, -1)):
                Kr[i:i + 3, j:j + 3] += s * blk
        else:  # GENEL
            genel = True
            dofs, Ke = _genel_matrix(c)
            P = np.zeros((len(dofs), 3 * len(gs)))
            for r, (g, comp) in enumerate(dofs):
                if comp <= 3:
                    raise c.error(f"GENEL {c.s(0)} on translation {comp} of GRID {g}: only rotations of a joint "
                                  "are imported")
                P[r, 3 * index[g]:3 * index[g] + 3] = _dof_vector(deck, g, comp, c.where)
            Kr += P.T @ Ke @ P
    return Kr, Kt, rbe2, genel


def _translations(deck, c_joint, order, centre, Kt, rbe2, notes):
    """(joint node, kt or None) of a cluster: one RBE2 group over every branch GRID, or every
    branch GRID sprung to one centre GRID on all three translations (basic axes)."""
    from ..errors import FileFormatError

    if rbe2:
        parent = {g: g for _, cg in rbe2 for g in cg}
        for _, cg in rbe2:
            for g in cg[1:]:
                parent[_find(parent, g)] = _find(parent, cg[0])
        roots = {_find(parent, g) if g in parent else None for g in order}
        if len(roots) != 1 or None in roots:
            raise FileFormatError(f"{deck.source}: joint at GRIDs {c_joint}: the RBE2s do not tie the "
                                  "translations of every branch GRID together")
        for c, ga, gb, k in Kt:
            if k is not None and any(np.ravel(k[1] if isinstance(k, tuple) else k)):
                notes.append(f"{c.name} {c.s(0)}: translational stiffness at joint GRIDs {c_joint}, whose "
                             "translations the RBE2 ties, not imported (it joins nothing the RBE2 does not)")
        return order[0], None
    if len(centre) != 1:
        raise FileFormatError(f"{deck.source}: joint at GRIDs {c_joint}: translations are neither tied by an "
                              "RBE2 (CM 123) nor sprung to one centre GRID")
    cg = centre[0]
    kt = {g: np.zeros(3) for g in order}
    for c, ga, gb, k in Kt:
        if k is None:
            continue
        other = gb if ga == cg else ga if gb == cg else None
        if other is None:
            raise c.error(f"{c.name} {c.s(0)}: a translational spring between two branch GRIDs ({ga}, {gb}) is "
                          "not imported (flexjoint's kt springs join each branch to the centre)")
        if isinstance(k, tuple):
            R, kk = k
            M = R @ np.diag(kk) @ R.T
            if np.max(np.abs(M - np.diag(np.diag(M)))) > 1e-12 * np.max(np.abs(M)):
                raise c.error(f"CBUSH {c.s(0)}: translational stiffness not along the basic axes (CID "
                              f"{c.s(7)}); flexjoint's kt is per global axis")
            k = np.diag(M)
        kt[other] += np.asarray(k, dtype=float)
    for g in order:
        if not np.all(kt[g] > 0):
            raise FileFormatError(f"{deck.source}: joint at GRIDs {c_joint}: branch GRID {g} is not sprung to "
                                  f"the centre GRID {cg} on every translation (stiffnesses {list(kt[g])})")
    return cg, [[float(x) for x in kt[g]] for g in order]


def _condense(deck, c_joint, gs, order, centre, Kr):
    """K_J on the branch rotations (the centre GRIDs' rotations condensed out) and whether the
    centre carries no rotational stiffness at all."""
    from ..errors import FileFormatError

    index = {g: i for i, g in enumerate(gs)}
    b = [3 * index[g] + q for g in order for q in range(3)]
    c = [3 * index[g] + q for g in centre for q in range(3)]
    Kbb = Kr[np.ix_(b, b)]
    if not c or not np.any(Kr[np.ix_(c, c)]):
        if c and np.any(Kr[np.ix_(b, c)]):
            raise FileFormatError(f"{deck.source}: joint at GRIDs {c_joint}: inconsistent centre stiffness")
        return Kbb, bool(c)
    Kcc, Kbc = Kr[np.ix_(c, c)], Kr[np.ix_(b, c)]
    if np.linalg.cond(Kcc) > 1e12:
        raise FileFormatError(f"{deck.source}: joint at GRIDs {c_joint}: the rotations of centre GRID(s) "
                              f"{centre} are not held by the springs (a mechanism)")
    return Kbb - Kbc @ np.linalg.solve(Kcc, Kbc.T), False


def uncoupled_springs(KJ: np.ndarray, n: int):
    """{(a, b, c): k} when K_J joins only the same component c of two branches a < b (k =
    -K_J[3a+c, 3b+c] > 0), else None."""
    scale = np.max(np.abs(KJ))
    out = {}
    for i in range(3 * n):
        for j in range(i + 1, 3 * n):
            a, b, ca, cb = i // 3, j // 3, i % 3, j % 3
            if a != b and ca == cb:
                out[(a, b, ca)] = -float(KJ[i, j])
            elif abs(KJ[i, j]) > 1e-12 * scale:
                return None
    return out if all(k > 0 for k in out.values()) else None


def find_joints(deck, bar_at, named: dict, pbush: dict, pelas: dict, notes: list) -> list[Joint]:
    """The joints of the deck: clusters of coincident connected GRIDs, then the user-named GRIDs."""
    from ..errors import FileFormatError

    members = connectors(deck, pbush)
    parent = {g: g for _, gs in members for g in gs}
    for _, gs in members:
        for g in gs[1:]:
            parent[_find(parent, g)] = _find(parent, gs[0])
    out = []
    for root in dict.fromkeys(_find(parent, g) for g in deck.order if g in parent):
        gs = [g for g in deck.order if g in parent and _find(parent, g) == root]
        mem = [(c, cg) for c, cg in members if _find(parent, cg[0]) == root]
        rigid = [c for c, _ in mem if c.name == "RBE2" and sorted(c.s(2)) == list("123456")]
        if rigid:
            # RBE2 CM 123456 over coincident GRIDs: a rigid joint, i.e. one node (no parameters)
            other = [c for c, _ in mem if c not in rigid]
            if other:
                raise FileFormatError(f"{deck.source}: GRIDs {gs} are tied rigidly by RBE2 {rigid[0].s(0)} (CM 123456) "
                                      f"and joined by {', '.join(f'{c.name} {c.s(0)}' for c in other)} too: a rigid "
                                      "joint has no springs")
            for g in gs:
                if g in named:
                    raise FileFormatError(f"{deck.source}: GRID {g} is named as a joint but is tied rigidly by RBE2 "
                                          f"{rigid[0].s(0)} (CM 123456)")
                deck.merged[g] = gs[0]
            for c in rigid:
                c.used = True
            notes.append(f"rigid joint: GRIDs {', '.join(map(str, gs))} tied by RBE2 "
                         f"{', '.join(c.s(0) for c in rigid)} (CM 123456) are one node, {gs[0]}")
            continue
        for g in gs:
            if g in named:
                raise FileFormatError(f"{deck.source}: GRID {g} is named as a joint but is already one (with "
                                      f"{', '.join(f'{c.name} {c.s(0)}' for c, _ in mem)})")
            if len(bar_at.get(g, [])) > 1:
                raise FileFormatError(f"{deck.source}: joint GRID {g} has {len(bar_at[g])} bars; a joint branch "
                                      "GRID carries exactly one")
        Kr, Kt, rbe2, genel = _assemble(deck, mem, gs, pbush, pelas)
        order = [g for _, cg in rbe2 for g in cg if g in bar_at]
        order = list(dict.fromkeys(order + [g for g in gs if g in bar_at]))
        centre = [g for g in gs if g not in bar_at]
        if len(order) < 2:
            raise FileFormatError(f"{deck.source}: GRIDs {gs} joined by {', '.join(f'{c.name} {c.s(0)}' for c, _ in mem)} "
                                  f"carry {len(order)} bar(s); a joint has at least two branches")
        node, kt = _translations(deck, gs, order, centre, Kt, rbe2, notes)
        KJ, free = _condense(deck, gs, gs, order, centre, Kr)
        n = len(order)
        rigid = np.tile(np.eye(3), (n, 1))
        if np.max(np.abs(KJ @ rigid)) > 1e-9 * max(np.max(np.abs(KJ)), 1e-300):
            raise FileFormatError(f"{deck.source}: joint at GRIDs {gs}: its springs resist a rigid rotation of the "
                                  "whole joint (a flexjoint joint stores no energy in one)")
        coupled = genel or uncoupled_springs(KJ, n) is None
        if coupled and not genel:
            notes.append(f"joint at GRID {node}: the springs couple components or miss a branch pair; imported "
                         "as the coupled model (K_c = K_J on branches 1..n-1)")
        out.append(Joint(node, order, [bar_at[g][0] for g in order], centre, kt, KJ, coupled, free))
    taken = {g for jt in out for g in jt.grids + jt.centre}
    out += bush_joints(deck, bar_at, pbush, named, taken, notes)
    for g, k in named.items():
        if g not in deck.xyz:
            raise FileFormatError(f"{deck.source}: the joint GRID {g} is not in the deck")
        if len(bar_at.get(g, [])) < 2:
            raise FileFormatError(f"{deck.source}: the joint GRID {g} carries {len(bar_at.get(g, []))} bar(s); a "
                                  "joint has at least two branches")
        out.append(Joint(g, [g], list(bar_at[g]), start=float(k)))
        notes.append(f"joint at GRID {g} (named): {len(bar_at[g])} branches, every spring at the start value {k}")
    return out


def _bush_axes(deck, c: Card, ga: int, gb: int, k: list) -> np.ndarray:
    """The element axes (columns, basic system) of a CBUSH between non-coincident GRIDs, as
    Nastran (CBUSH remarks 3-5): CID (>= 0) gives them and overrides GO/X; else x runs from GA to
    GB and v (X1-X3 in GA's CD system, or GA -> GO) lies in the x-y plane; with neither, only the
    axis GA-GB is defined, which Nastran allows for K1 and K4 alone."""
    a, b = np.array(deck.xyz[ga]), np.array(deck.xyz[gb])
    x = (b - a) / np.linalg.norm(b - a)
    if c.s(7):
        return deck.systems.rotation(c.int(7), c.where)
    if any(c.s(i) for i in (4, 5, 6)):
        if is_int_field(c.s(4)) and not c.s(5) and not c.s(6):
            v = np.array(deck.xyz[deck.grid(c.int(4), c)]) - a
        else:
            v = deck.rotation_cd(ga, c.where) @ np.array([c.real(i, 0.0) for i in (4, 5, 6)])
        z = np.cross(x, v)
        if not np.linalg.norm(z) > 1e-12 * np.linalg.norm(v):
            raise c.error(f"CBUSH {c.s(0)}: the orientation vector is zero or parallel to GA-GB")
    else:
        if any(k[i] for i in (1, 2, 4, 5)):
            raise c.error(f"CBUSH {c.s(0)} between non-coincident GRIDs {ga} and {gb} with neither CID nor GO/X1-X3: "
                          "only its axis GA-GB is defined, which Nastran allows for K1 and K4 alone; PBUSH "
                          f"{c.s(1)} gives K2, K3, K5 or K6 too")
        z = np.cross(x, np.eye(3)[int(np.argmin(np.abs(x)))])  # any normal: K2, K3, K5, K6 are 0
    z = z / np.linalg.norm(z)
    return np.column_stack([x, np.cross(z, x), z])


def bush_joints(deck, bar_at, pbush: dict, named: dict, taken: set, notes: list) -> list[Joint]:
    """Each CBUSH between non-coincident GRIDs (a spring with a length) as a two-branch joint
    whose node is at the spring location S = GA + s (GB − GA) (s = field S, default 0.5; OCID
    -1 or blank), the bar on GA and the bar on GB its branches, each joined to the node by a rigid
    link (the joint's offsets X(GA) − S, X(GB) − S): Nastran's CBUSH, whose spring acts at S on
    rigid links to GA and GB. Rotations: K4-K6 on the element axes (_bush_axes) between the two
    branches (uncoupled when the axes are the basic ones, else coupled); translations: K1-K3
    through the joint's ``kt`` (2 K on each branch, in series K; the element axes' translational
    stiffness must then be diagonal in the basic system). The node's id is GA's (noted). Refused
    by name: OCID >= 0, S outside [0, 1], an end GRID that is not one bar's end (none, several,
    another joint, a named joint, both ends of one bar), and, found later, a load or support at
    an end GRID (it acts on the bar end, which is no longer a node)."""
    out, seen = [], {}
    for c in deck.of("CBUSH"):
        if not c.s(3) or c.int(3) == 0:
            continue  # grounded: a support
        ga, gb = deck.grid(c.int(2), c), deck.grid(c.int(3), c)
        if _coincident(deck.xyz, [ga, gb]):
            continue
        c.used = True
        eid = c.s(0)
        k = _pbush_k(c, pbush)
        if c.s(9) and c.int(9) != -1:
            raise c.error(f"CBUSH {eid}: OCID {c.s(9)} (a spring location S1-S3 off the line GA-GB) is not imported; "
                          "only a location S on GA-GB (OCID -1 or blank)")
        s = c.real(8, 0.5)
        if not 0.0 <= s <= 1.0:
            raise c.error(f"CBUSH {eid}: S = {c.s(8)} is outside [0, 1]")
        for g in (ga, gb):
            if g in seen:
                raise c.error(f"CBUSH {eid}: GRID {g} is an end of CBUSH {seen[g]} too; a chain of springs with "
                              "lengths is not imported")
            seen[g] = eid
            if g in taken or g in named:
                raise c.error(f"CBUSH {eid} has a length, and its GRID {g} is a joint already")
            nb = len(bar_at.get(g, []))
            if nb != 1:
                raise c.error(f"CBUSH {eid} between non-coincident GRIDs {ga} and {gb}: GRID {g} carries {nb} bars; "
                              "a CBUSH with a length is imported as a joint between one bar on each end (its "
                              "rigid links are the bars' offsets)")
        if bar_at[ga][0] == bar_at[gb][0]:
            raise c.error(f"CBUSH {eid}: GRIDs {ga} and {gb} are the two ends of one bar ({bar_at[ga][0]})")
        R = _bush_axes(deck, c, ga, gb, k)
        Kt, Kr = R @ np.diag(k[:3]) @ R.T, R @ np.diag(k[3:]) @ R.T
        scale = max(np.max(np.abs(Kt)), 1e-300)
        if np.max(np.abs(Kt - np.diag(np.diag(Kt)))) > 1e-12 * scale:
            raise c.error(f"CBUSH {eid}: its translational stiffness K1-K3 on the element axes is not along the "
                          "basic axes; flexjoint's joint translations (kt) are springs per basic axis")
        kt = np.diag(Kt)
        if not np.all(kt > 0.0):
            raise c.error(f"CBUSH {eid}: no translational stiffness along basic axis "
                          f"{'xyz'[int(np.argmin(kt))]} (PBUSH {c.s(1)}: K1-K3 = {k[:3]}); flexjoint's joint "
                          "translations are tied or sprung, never free")
        a, b = np.array(deck.xyz[ga]), np.array(deck.xyz[gb])
        S = a + s * (b - a)
        KJ = np.block([[Kr, -Kr], [-Kr, Kr]])
        coupled = uncoupled_springs(KJ, 2) is None
        out.append(Joint(ga, [ga, gb], [bar_at[ga][0], bar_at[gb][0]], [], [[2.0 * float(t) for t in kt]] * 2, KJ,
                         coupled, location=[float(t) for t in S], shift={ga: a - S, gb: b - S}, card=c))
        notes.append(f"CBUSH {eid} (line {c.line}) between GRIDs {ga} and {gb}: a joint at its spring location "
                     f"S = {s} ({', '.join(f'{t:.6g}' for t in S)}), node {ga}, bars {bar_at[ga][0]} and "
                     f"{bar_at[gb][0]} on rigid links to it; translations K1-K3 as kt = 2K per branch (in series "
                     f"K); {'coupled' if coupled else 'uncoupled'} rotational springs")
    return out
