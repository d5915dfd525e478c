"""A Nastran bulk-data deck read as a flexjoint model (docs/interop.md, "Import"): the stages
are the cards (bdf_cards), coordinate systems and GRIDs (bdf_coords), sections (bdf_sections),
bars, joints (bdf_joints), supports, loads, and the leftover cards (refused or noted)."""

from __future__ import annotations

import contextlib
import json
import os
import re
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from .._core import Model
from . import bdf_sections as sec
from ._common import DOFS, _springs, _unlabel
from .bdf_cards import Card, case_control, int_in, is_int_field, read_cards
from .bdf_coords import Systems, grids
from .bdf_joints import find_joints

#: Cards that change the stiffness, the constraints or the loads when not understood: the
#: import refuses them unless the user names them in ``ignore``.
_RESPONSE = {"RBAR", "RBAR1", "RBE1", "RBE2", "RBE3", "RROD", "RSPLINE", "RTRPLT", "RTRPLT1", "RJOINT",
             "MPC", "MPCADD", "GENEL", "FORCE1", "FORCE2", "MOMENT1", "MOMENT2", "PLOAD", "PLOAD1", "PLOAD2",
             "PLOAD4", "PLOADX1", "GRAV", "ACCEL", "ACCEL1", "RFORCE", "SPCD", "SLOAD", "TEMP", "TEMPD",
             "TEMPP1", "DEFORM", "LSEQ",
             # defaults of CBAR/CBEAM fields (PID, v, OFFT) left blank, and SUPORT's reference DOFs
             # (held in a static solution, balanced with INREL): each changes the model when dropped
             "BAROR", "BEAMOR", "SUPORT", "SUPORT1"}
_NOT_ELEMENTS = ("CORD", "CONM", "CMASS", "CDAMP", "CVISC")


def changes_response(name: str) -> bool:
    """Whether an unimported card ``name`` changes the model's stiffness, constraints or loads
    (elements other than masses and dampers, rigid elements, MPCs, loads)."""
    return name in _RESPONSE or (name.startswith("C") and not name.startswith(_NOT_ELEMENTS))


@dataclass
class Deck:
    source: str
    cards: list[Card]
    systems: Systems
    xyz: dict
    order: list
    cd: dict
    ps: dict
    text: str = ""
    notes: list = field(default_factory=list)
    merged: dict = field(default_factory=dict)  # GRID -> the node of its rigid joint (RBE2 CM 123456)

    def grid(self, g: int, c: Card) -> int:
        if g not in self.xyz:
            sp = self.spoint(g)
            if sp is not None:
                raise c.error(f"{g} is a scalar point (SPOINT, line {sp.line}), which is not imported: flexjoint "
                              "needs a GRID here")
            raise c.error(f"GRID {g} is not in the deck")
        return g

    def spoint(self, g: int) -> Card | None:
        """The SPOINT card that defines scalar point ``g`` (ids listed, or ``ID1 THRU ID2``), if any."""
        for c in self.of("SPOINT"):
            fs = [x.strip() for x in c.fields if x.strip()]
            for i, x in enumerate(fs):
                if x.upper() == "THRU" and 0 < i < len(fs) - 1:
                    with contextlib.suppress(ValueError):
                        if int(fs[i - 1]) <= g <= int(fs[i + 1]):
                            return c
                with contextlib.suppress(ValueError):
                    if int(x) == g:
                        return c
        return None

    def rotation_cd(self, g: int, where: str) -> np.ndarray:
        return self.systems.rotation(self.cd.get(g, 0), where)

    def of(self, *names):
        return [c for c in self.cards if c.name in names]


def _arguments(path_or_text, source, joints, ignore) -> tuple[dict[int, float], set[str]]:
    """from_bdf's arguments checked, each bad one an InputError naming it: ``joints`` as
    {GRID id: positive finite start stiffness}, ``ignore`` as a set of card names."""
    import math
    import numbers
    from collections.abc import Iterable, Mapping

    from ..errors import InputError

    if not isinstance(path_or_text, str | os.PathLike):
        raise InputError(f"path_or_text: expected a deck's path or its text, got {type(path_or_text).__name__}")
    if source is not None and not isinstance(source, str):
        raise InputError(f"source = {source!r}: expected a string (the name errors give the deck) or None")
    if joints is None:
        joints = {}
    if not isinstance(joints, Mapping):
        raise InputError(f"joints = {joints!r}: expected a mapping {{GRID id: start stiffness}}")
    named = {}
    for g, k in joints.items():
        if isinstance(g, bool) or not isinstance(g, numbers.Integral) or g < 0:
            raise InputError(f"joints: key {g!r} is not a GRID id (a non-negative integer)")
        if isinstance(k, bool) or not isinstance(k, numbers.Real) or not (math.isfinite(k) and k > 0):
            raise InputError(f"joints[{g}] = {k!r}: the start stiffness of the springs must be a positive finite "
                             "number (N m/rad)")
        named[int(g)] = float(k)
    if isinstance(ignore, str) or not isinstance(ignore, Iterable):
        raise InputError(f"ignore = {ignore!r}: expected a list of card names (e.g. ['CQUAD4'])")
    ignore = list(ignore)
    bad = next((c for c in ignore if not isinstance(c, str)), None)
    if bad is not None:
        raise InputError(f"ignore: {bad!r} is not a card name (a string such as 'CQUAD4')")
    return named, {c.upper() for c in ignore}


# Ids that must be unique, per namespace the import reads: Nastran's element ids are unique over
# every element type; the bar properties share the importer's one table (as do PBUSH and PELAS
# theirs), and so do the materials. GRID and coordinate-system ids are checked where they are read.
_ID_SPACES = (("element", ("CBAR", "CBEAM", "CBUSH", "CELAS1", "CELAS2", "RBE2", "GENEL")),
              ("bar property", ("PBAR", "PBARL", "PBEAM", "PBEAML")), ("PBUSH", ("PBUSH",)), ("PELAS", ("PELAS",)),
              ("material", ("MAT1",)))


def _unique_ids(cards) -> None:
    """A FileFormatError naming both lines when an id of an imported card is defined twice (the
    last one would otherwise win silently, or a repeated element line count twice)."""
    from ..errors import FileFormatError

    for what, names in _ID_SPACES:
        seen = {}
        for c in cards:
            if c.name not in names:
                continue
            slots = range(0, len(c.fields), 4) if c.name == "PELAS" else (0,)  # PELAS: two per card
            for k in slots:
                if not c.s(k):
                    continue
                try:
                    key = int(c.s(k))
                except ValueError:  # not an integer: named where the field is read
                    continue
                if key in seen and not (seen[key] is c):
                    first = seen[key]
                    raise FileFormatError(f"{c.source}, line {c.line}: {c.name} {key} has the id of the {first.name} "
                                          f"{key} at line {first.line}: a {what} id is defined twice")
                seen[key] = c


def _read(path_or_text, source):
    if isinstance(path_or_text, str) and "\n" in path_or_text:
        return path_or_text, source or "deck"
    from .._files import decode_utf8, read_bytes

    src = source or str(path_or_text)
    return decode_utf8(read_bytes(path_or_text, "Nastran deck"), src), src


def _sections(deck: Deck, pids, notes):
    """{PID: section dict with id} for the properties the bars use (PBAR, PBARL, PBEAM, PBEAML on MAT1)."""
    names = [_unlabel(x) for x in re.findall(r"^\$ section (\S+)\s*$", deck.text, re.MULTILINE)]
    props = {c.int(0): c for c in deck.of("PBAR", "PBARL", "PBEAM", "PBEAML")}
    mats = {c.int(0): c for c in deck.of("MAT1")}
    use_names = (None not in names and sorted(props) == list(range(1, len(names) + 1))
                 and len(set(names)) == len(names))
    out = {}
    for pid in sorted(set(pids)):
        c = props.get(pid)
        if c is None:
            raise _missing_property(deck, pid)
        c.used = True
        mid = c.int(1)
        if mid not in mats:
            raise c.error(f"{c.name} {pid} names MAT1 {mid}, which the deck does not have")
        mats[mid].used = True
        E, G = sec.mat1(mats[mid], notes)
        read = {"PBAR": sec.pbar, "PBARL": sec.pbarl, "PBEAM": sec.pbeam, "PBEAML": sec.pbeaml}[c.name]
        s = read(c, E, G, notes)
        s["id"] = names[pid - 1] if use_names else f"{c.name}{pid}"
        out[pid] = s
    return out


@dataclass
class Bar:
    card: Card
    eid: int
    pid: int
    ga: int
    gb: int
    v: np.ndarray       # orientation vector, basic
    w: list             # [WA, WB], basic


def _bars(deck: Deck) -> list[Bar]:
    """CBAR and CBEAM: the orientation vector (X1-X3 or G0) and offsets WA/WB in the basic system
    (OFFT letters G: the GRID's CD system, B: basic); pin flags, element-system offsets, BIT
    and warping points refused."""
    out = []
    for c in deck.of("CBAR", "CBEAM"):
        c.used = True
        eid = c.int(0)
        pid, ga, gb = c.int(1, eid), deck.grid(c.int(2), c), deck.grid(c.int(3), c)  # PID blank: EID (Nastran)
        offt = c.s(7).upper() or "GGG"
        if c.name == "CBEAM" and c.s(7) and not c.s(7).isalpha():
            raise c.error(f"CBEAM {eid}: BIT (field 9) is not imported")
        if len(offt) != 3 or offt[0] not in "GB" or any(x not in "GBOE" for x in offt[1:]):
            raise c.error(f"{c.name} {eid}: OFFT {offt} is not an offset code")
        offt = offt[0] + offt[1:].replace("E", "O")  # E: the obsolete letter for O
        if c.s(8) or c.s(9):
            raise c.error(f"{c.name} {eid}: pin flags PA/PB are not imported")
        if c.name == "CBEAM" and (c.s(16) or c.s(17)):
            raise c.error(f"CBEAM {eid}: warping scalar points SA/SB are not imported")
        if is_int_field(c.s(4)) and not c.s(5) and not c.s(6):
            g0 = deck.grid(c.int(4), c)
            v = np.array(deck.xyz[g0]) - np.array(deck.xyz[ga])
        else:
            v = np.array([c.real(i, 0.0) for i in (4, 5, 6)])
            if offt[0] == "G":
                v = deck.rotation_cd(ga, c.where) @ v
        w = []
        for end, g in enumerate((ga, gb)):
            o = np.array([c.real(i, 0.0) for i in range(10 + 3 * end, 13 + 3 * end)])
            if offt[1 + end] == "G":
                o = deck.rotation_cd(g, c.where) @ o
            elif offt[1 + end] == "O" and np.any(o != 0.0):
                o = _offset_system(deck, c, ga, gb, v) @ o
            w.append(o)
        out.append(Bar(c, eid, pid, ga, gb, v, w))
    return out


def _offset_system(deck: Deck, c: Card, ga: int, gb: int, v: np.ndarray) -> np.ndarray:
    """The offset system of OFFT ``?O?`` (MSC QRG, CBAR remark 8; pyNastran reads it alike): x from
    GA to GB through the grid points (not the offset ends), y in the plane of x and v, z = x × v;
    the columns of the result its axes in the basic system."""
    x = np.array(deck.xyz[gb]) - np.array(deck.xyz[ga])
    if not np.linalg.norm(x) > 0.0:
        raise c.error(f"{c.name} {c.s(0)}: OFFT {c.s(7)}: offsets in the offset system need GA and GB apart "
                      "(its x axis runs from GA to GB)")
    x = x / np.linalg.norm(x)
    z = np.cross(x, v)
    if not np.linalg.norm(z) > 1e-12 * np.linalg.norm(v):
        raise c.error(f"{c.name} {c.s(0)}: the orientation vector v is zero or parallel to GA-GB")
    z = z / np.linalg.norm(z)
    return np.column_stack([x, np.cross(z, x), z])


def _elements(deck: Deck, bars, gmap, sections, branch_of, shift=None):
    """The model's elements and the joints' offsets {(joint node, element): offset}; ``shift``:
    {GRID: X(GRID) − S} of the ends of a CBUSH with a length (its rigid links), added to WA/WB."""
    elements, offsets = [], {}
    shift = shift or {}
    for b in bars:
        for g, o in zip((b.ga, b.gb), b.w):
            if g in shift:
                o = o + shift[g]
            if np.any(o != 0.0):
                if g not in branch_of:
                    raise b.card.error(f"{b.card.name} {b.eid}: an offset at GRID {g}, which is not a joint "
                                       "GRID; flexjoint's rigid offsets are joint branch ends (model it as a joint "
                                       "or remove the offset)")
                offsets[(gmap[g], b.eid)] = [float(x) for x in o]
        a, e = np.array(deck.xyz[b.ga]) + b.w[0], np.array(deck.xyz[b.gb]) + b.w[1]
        if not np.linalg.norm(e - a) > 0.0:
            raise b.card.error(f"{b.card.name} {b.eid} has zero length")
        x = (e - a) / np.linalg.norm(e - a)
        vecxz = np.cross(x, b.v)  # v lies in the x-y plane: x × v is local z, in the x-z plane
        if not np.linalg.norm(vecxz) > 1e-12 * np.linalg.norm(b.v):
            raise b.card.error(f"{b.card.name} {b.eid}: the orientation vector v is zero or parallel to the bar")
        elements.append({"id": b.eid, "nodes": [gmap[b.ga], gmap[b.gb]], "section": sections[b.pid]["id"],
                         "orientation": [float(t) for t in vecxz]})
    return elements, offsets


def from_bdf(path_or_text, source: str | None = None, joints: dict[int, float] | None = None,
             ignore: Iterable[str] = ()) -> tuple[Model, list[str]]:
    """A flexjoint model from a Nastran bulk-data deck: ``(Model, notes)``.

    ``path_or_text`` is a path or the deck's text. ``joints`` maps GRID ids to a start
    stiffness: each becomes an uncoupled joint of every bar on it (every spring at that value).
    ``ignore`` names cards that change the stiffness, constraints or loads and that the import
    would otherwise refuse (e.g. ``["CQUAD4"]``): they are left out and listed in ``notes``.
    What is read and how: docs/interop.md, "Import"; every card not imported is in ``notes``
    by card, id and line, and what the model cannot represent is a named error."""
    joints, ignore = _arguments(path_or_text, source, joints, ignore)
    text, src = _read(path_or_text, source)
    cards = read_cards(text, src)
    _unique_ids(cards)
    systems = Systems(cards)
    xyz, order, cd, ps = grids(cards, systems)
    deck = Deck(src, cards, systems, xyz, order, cd, ps, text)
    notes = deck.notes
    bars = _bars(deck)
    sections = _sections(deck, [b.pid for b in bars], notes)
    bar_at = {}
    for b in bars:
        for g in (b.ga, b.gb):
            bar_at.setdefault(g, []).append(b.eid)
    pbush = {c.int(0): c for c in deck.of("PBUSH")}
    pelas = {}
    for c in deck.of("PELAS"):
        c.used = True
        for k in range(0, len(c.fields), 4):
            if c.s(k):
                pelas[c.int(k)] = c.real(k + 1)
    found = find_joints(deck, bar_at, joints, pbush, pelas, notes)
    gmap = {g: g for g in xyz}
    gmap.update(deck.merged)
    branch_of = {}
    for jt in found:
        for g in jt.grids + jt.centre:
            gmap[g] = jt.node
        for g, e in zip(jt.grids, jt.branches):
            branch_of[g] = e
    on_bars = {gmap[g] for g in bar_at} | {jt.node for jt in found}
    located = {jt.node: jt.location for jt in found if jt.location is not None}  # CBUSH with a length
    shift = {g: v for jt in found for g, v in jt.shift.items()}
    nodes = [{"id": g, "xyz": located.get(g, xyz[g])} for g in order if gmap[g] == g and g in on_bars]
    dropped = [g for g in order if gmap[g] == g and g not in on_bars]
    if dropped:
        notes.append(f"{len(dropped)} GRID(s) on no imported element left out: "
                     f"{', '.join(map(str, dropped[:20]))}{' ...' if len(dropped) > 20 else ''}")
    _check_coincident(deck, nodes)
    elements, offsets = _elements(deck, bars, gmap, sections, branch_of, shift)
    load_sets, spc_set, has_case_control = case_control(text)
    ctx = _Context(deck, found, gmap, set(dropped), branch_of)
    supports = _supports(ctx, spc_set, has_case_control)
    _inertia_relief(deck, ignore)  # before SUPORT's refusal: the reason is the inertia relief
    _leftovers(deck, ignore | {"GRAV"}, before_loads=True)  # a refused element or constraint first, not a load on it
    _gravity(deck, ignore, load_sets)
    cases = _loads(ctx, load_sets)
    specs = _joint_specs(text, found, offsets)
    doc = {"format": "flexjoint.model/1", "name": os.path.basename(src) if src != "deck" else "deck",
           "nodes": nodes, "sections": [sections[p] for p in sorted(sections)], "elements": elements,
           "supports": supports, "joints": specs, "load_cases": cases}
    _leftovers(deck, ignore)
    _uncoupled_parameters(doc, found, src)
    return Model.from_json(json.dumps(doc), src), notes


def _missing_property(deck, pid):
    from ..errors import FileFormatError

    other = [c.name for c in deck.cards if c.name.startswith("P") and c.s(0) == str(pid)]
    what = f" (it is a {other[0]}, which is not imported)" if other else ""
    return FileFormatError(f"{deck.source}: property {pid} of a CBAR/CBEAM is not a PBAR, PBARL, PBEAM or PBEAML of the "
                           f"deck{what}")


def _check_coincident(deck, nodes):
    from ..errors import FileFormatError

    seen = {}
    for n in nodes:
        key = tuple(n["xyz"])
        if key in seen:
            raise FileFormatError(f"{deck.source}: GRIDs {seen[key]} and {n['id']} coincide but are not one joint "
                                  "(no RBE2, CBUSH, CELAS or GENEL joins them; name one with --joint to make "
                                  "the bars on it a joint)")
        seen[key] = n["id"]


@dataclass
class _Context:
    deck: Deck
    joints: list
    gmap: dict
    dropped: set
    branch_of: dict

    def joint_at(self, g):
        return next((jt for jt in self.joints if g in jt.grids or g in jt.centre), None)


def _spc_cards(ctx: _Context, spc_set, has_case_control: bool = False):
    """{GRID: components} of the SPC sets applied and the GRIDs' PS; enforced displacements
    refused. As Nastran: the set the case control selects (``SPC = n``, with its SPCADD), and
    none when a deck with case control selects none (each set is then noted as not applied).
    A bulk-data-only deck (no case control: an INCLUDE file, the exporter's) has no selection
    to follow: every set is applied, and a note names them."""
    deck = ctx.deck
    sets = None
    if spc_set is not None:
        sets = {spc_set}
        for c in deck.of("SPCADD"):
            if c.int(0) == spc_set:
                sets |= {c.int(i) for i in range(1, len(c.fields)) if c.s(i)}
    elif has_case_control:
        sets = set()
    for c in deck.of("SPCADD"):
        c.used = True
        if spc_set is None and has_case_control:
            deck.notes.append(f"SPCADD {c.s(0)} (line {c.line}): not applied: the case control selects no SPC set "
                              "(SPC = n), as Nastran")
    ids = sorted({c.int(0) for c in deck.of("SPC", "SPC1")})
    if spc_set is None and ids and not has_case_control:
        deck.notes.append(f"no case control: every SPC/SPC1 set of the deck is applied ({', '.join(map(str, ids))})")
    fixed = {g: set(v) for g, v in deck.ps.items()}
    for c in deck.of("SPC", "SPC1"):
        c.used = True
        if sets is not None and c.int(0) not in sets:
            why = (f"not in the selected SPC set {spc_set}" if spc_set is not None else
                   "not applied: the case control selects no SPC set (SPC = n), as Nastran")
            deck.notes.append(f"{c.name} {c.s(0)} (line {c.line}): {why}")
            continue
        if c.name == "SPC1":
            gs = [x for x in c.fields[2:] if x]
            if len(gs) == 3 and gs[1].upper() == "THRU":
                lo, hi = c.int(2), c.int(4)
                if hi < lo:
                    raise c.error(f"{lo} THRU {hi} is an empty range")
                # the GRIDs of the deck in the range (not the range itself: 1 THRU 99999999 is
                # a few GRIDs, not 1e8 ids), in the deck's order
                gs = [str(g) for g in deck.order if lo <= g <= hi]
                if not gs:
                    raise c.error(f"{lo} THRU {hi} holds no GRID of the deck")
            items = [(x, c.s(1)) for x in gs]
        else:
            items = []
            for k in (1, 4):
                if c.s(k):
                    if c.real(k + 2, 0.0) != 0.0:
                        raise c.error(f"SPC {c.s(0)}: an enforced displacement ({c.s(k + 2)} at GRID {c.s(k)}) is "
                                      "not imported (flexjoint's supports hold at zero)")
                    items.append((c.s(k), c.s(k + 1)))
        for x, comps in items:
            if not comps or any(ch not in "123456" for ch in comps):
                raise c.error(f"{c.name} components '{comps}' are not digits 1-6")
            g = deck.grid(int_in(x, c.where), c)
            fixed.setdefault(g, set()).update(int(ch) for ch in comps)
    return fixed


def _grounded(ctx: _Context):
    """{GRID: {component: k}} of grounded CELAS1/CELAS2 and CBUSH (basic axes)."""
    deck = ctx.deck
    springs = {}
    pelas = {c.int(k): c.real(k + 1) for c in deck.of("PELAS") for k in range(0, len(c.fields), 4) if c.s(k)}
    for c in deck.of("CELAS1", "CELAS2", "CBUSH"):
        gb_field = 3 if c.name == "CBUSH" else 4
        if c.s(gb_field) and c.int(gb_field) != 0:
            continue
        c.used = True
        g = deck.grid(c.int(2), c)
        if c.name == "CBUSH":
            from .bdf_joints import _pbush_k

            if any(c.s(i) for i in (4, 5, 6)) or c.int(7, 0) != 0:
                raise c.error(f"CBUSH {c.s(0)} to ground: only basic-system axes (CID blank or 0) are imported")
            ks = {q + 1: k for q, k in enumerate(_pbush_k(c, {c2.int(0): c2 for c2 in deck.of("PBUSH")})) if k}
        else:
            k = c.real(1) if c.name == "CELAS2" else pelas.get(c.int(1))
            if k is None:
                raise c.error(f"CELAS1 {c.s(0)} names PELAS {c.s(1)}, which the deck does not have")
            ks = {c.int(3): k}
        for comp, k in ks.items():
            if not 1 <= comp <= 6:
                raise c.error(f"{c.name} {c.s(0)}: component {comp} is not 1-6")
            springs.setdefault(g, {}).setdefault(comp, []).append((k, c))
    return springs


def _supports(ctx: _Context, spc_set, has_case_control: bool = False) -> list:
    """The model's supports: SPC/SPC1/PS fixed components and grounded springs, at a joint on
    its node (a rotation on every branch GRID the same)."""
    from ..errors import FileFormatError

    deck = ctx.deck
    fixed, springs = _spc_cards(ctx, spc_set, has_case_control), _grounded(ctx)
    out = {}
    for table, kind in ((fixed, "fixed"), (springs, "springs")):
        for g, comps in table.items():
            if g in ctx.dropped:
                deck.notes.append(f"supports at GRID {g} (on no imported element) left out")
                continue
            R = deck.rotation_cd(g, f"{deck.source}: GRID {g}")
            if not np.allclose(R, np.eye(3), rtol=0, atol=1e-14):
                for part in ({1, 2, 3}, {4, 5, 6}):
                    have = part & set(comps)
                    if have and (have != part or (kind == "springs" and len({sum(k for k, _ in comps[q])
                                                                            for q in part}) != 1)):
                        raise FileFormatError(f"{deck.source}: {kind} on components {sorted(have)} of GRID {g}, whose "
                                              f"CD system {deck.cd[g]} is not the basic one: only all three "
                                              "components of a kind alike are imported")
            jt = ctx.joint_at(g)
            if jt is not None and jt.location is not None:
                raise FileFormatError(f"{deck.source}: {kind} at GRID {g}, an end of CBUSH {jt.card.s(0)} (line "
                                      f"{jt.card.line}) with a length: not imported (the GRID is the end of a bar "
                                      "on a rigid link to the spring, no longer a node of the model)")
            for comp in comps:
                if jt is not None and comp >= 4:
                    if g in jt.centre:
                        if jt.free_rotation_centre and kind == "fixed":
                            continue  # the centre's rotations connect to nothing (a kt joint)
                        raise FileFormatError(f"{deck.source}: {kind} on rotation {comp} of joint centre GRID {g} "
                                              "are not imported")
                    vals = [table.get(b, {}) for b in jt.grids]
                    same = all(comp in t for t in vals) and (kind == "fixed" or len(
                        {round(sum(k for k, _ in t[comp]), 300) for t in vals}) == 1)
                    if not same:
                        raise FileFormatError(f"{deck.source}: {kind} on component {comp} of joint GRID {g} but "
                                              "not the same on every branch GRID of the joint (flexjoint holds or "
                                              "springs a joint rotation on every branch)")
                elif jt is not None and jt.kt is not None and g != jt.node:
                    raise FileFormatError(f"{deck.source}: {kind} on translation {comp} of branch GRID {g} of a "
                                          "joint with translational springs: only the centre's are imported")
                val = True if kind == "fixed" else sum(k for k, _ in comps[comp])
                out.setdefault(ctx.gmap[g], {}).setdefault(kind, {})[comp] = val
    result = []
    node_order = [g for g in deck.order]
    for node in sorted(out, key=node_order.index):
        s = {"node": node, "fixed": [DOFS[c - 1] for c in sorted(out[node].get("fixed", {}))]}
        if out[node].get("springs"):
            s["springs"] = [{"dof": DOFS[c - 1], "k": k} for c, k in sorted(out[node]["springs"].items())]
        result.append(s)
    return result


def _load_vectors(ctx: _Context):
    """{SID: [(GRID, component 1-6, value)]} of FORCE and MOMENT (F·N in their CID system)."""
    deck = ctx.deck
    sets = {}
    for c in deck.of("FORCE", "MOMENT"):
        c.used = True
        sid, g = c.int(0), deck.grid(c.int(1), c)
        R = deck.systems.rotation(c.int(2, 0), c.where)
        vec = c.real(3) * (R @ np.array([c.real(i, 0.0) for i in (4, 5, 6)]))
        base = 0 if c.name == "FORCE" else 3
        for q, val in enumerate(vec):
            if val != 0.0:
                sets.setdefault(sid, []).append((g, base + q + 1, float(val), c))
    return sets


def _loads(ctx: _Context, selected: list) -> list:
    """Load cases: the case control's LOAD sets when it has any, else every LOAD combination
    and every FORCE/MOMENT set no LOAD card combines; named from the exporter's comments, else
    ``sid<N>``."""
    from ..errors import FileFormatError

    deck = ctx.deck
    base = _load_vectors(ctx)
    gravity = {c.int(0) for c in deck.of("GRAV")}  # here only when ignored (_gravity)
    combos = {}
    for c in deck.of("LOAD"):
        c.used = True
        s = c.real(1)
        parts = [(c.real(i), c.int(i + 1)) for i in range(2, len(c.fields) - 1, 2) if c.s(i)]
        for _, lid in parts:
            if lid in gravity and lid not in base:
                deck.notes.append(f"LOAD {c.s(0)} (line {c.line}): its GRAV set {lid} left out (GRAV ignored, as asked)")
            elif lid not in base:
                raise c.error(f"LOAD {c.s(0)} combines set {lid}, which has no FORCE or MOMENT")
        parts = [(si, lid) for si, lid in parts if lid in base]
        if not parts:
            deck.notes.append(f"LOAD {c.s(0)} (line {c.line}): no load case: it combines only GRAV sets (ignored)")
            continue
        combos[c.int(0)] = [(s * si, lid) for si, lid in parts]
    if selected:
        gone = [sid for sid in selected if sid not in combos and sid not in base and (
            sid in gravity or any(c.int(0) == sid for c in deck.of("LOAD")))]
        for sid in gone:
            deck.notes.append(f"case control LOAD = {sid}: no load case: gravity only (GRAV ignored, as asked)")
        sids = [sid for sid in selected if sid not in gone]
    else:
        inner = {lid for parts in combos.values() for _, lid in parts}
        sids = sorted(set(combos) | (set(base) - inner))
    names = {int(m.group(2)): m.group(1) for m in
             re.finditer(r"^\$\s+load case '([^'\n]*)': LOAD = (\d+)\s*$", deck.text, re.MULTILINE)}
    out = []
    for sid in sids:
        parts = combos.get(sid, [(1.0, sid)])
        loads = []
        for scale, lid in parts:
            if lid not in base:
                raise FileFormatError(f"{deck.source}: load set {sid} (case control or LOAD) has no FORCE or MOMENT")
            for g, comp, val, c in base[lid]:
                loads.append(_one_load(ctx, g, comp, scale * val, c))
        out.append({"name": names.get(sid, f"sid{sid}"), "loads": loads})
    return out


def _inertia_relief(deck: Deck, ignore: set) -> None:
    """PARAM INREL -1 or -2 (inertia relief) refused with the reason, unless ``INREL`` is ignored:
    Nastran then balances the loads by the masses' inertia (SUPORT, or automatically), so its
    static solution is not the supported structure's under the loads, which is what flexjoint
    solves."""
    from ..errors import FileFormatError

    for c in deck.of("PARAM"):
        if c.s(0).upper() == "INREL" and c.s(1) not in ("", "0") and "INREL" not in ignore:
            raise FileFormatError(f"{c.where}: PARAM INREL {c.s(1)}: inertia relief is not imported: Nastran then "
                                  "balances the loads by the inertia of the deck's masses, and flexjoint's model has "
                                  "no masses (it solves the supported structure under the loads alone). Pass "
                                  "--ignore INREL (ignore=['INREL']) to solve it without inertia relief")


def _gravity(deck: Deck, ignore: set, selected: list) -> None:
    """GRAV cards refused with the reason (a gravity load is the masses times g, and flexjoint's
    model has no masses: its loads are nodal forces and moments), unless ignored; ignored, a
    GRAV set the case control selects, or one a LOAD combines, is named when the loads are read."""
    from ..errors import FileFormatError

    gravs = deck.of("GRAV")
    if not gravs or "GRAV" in ignore:
        return
    sets = sorted({c.int(0) for c in gravs})
    combos = {c.int(0): [c.int(i + 1) for i in range(2, len(c.fields) - 1, 2) if c.s(i)] for c in deck.of("LOAD")}
    chosen = [sid for sid in selected if sid in sets or set(combos.get(sid, [])) & set(sets)]
    c = gravs[0]
    what = (f"the case control's LOAD = {', '.join(map(str, chosen))} {'is' if len(chosen) == 1 else 'are'} gravity"
            if chosen else f"GRAV set(s) {', '.join(map(str, sets))}")
    raise FileFormatError(f"{deck.source}, line {c.line}: {what} (GRAV {c.s(0)}): a gravity load is not imported: "
                          "it is the deck's masses (CONM2, material densities) times the acceleration, and "
                          "flexjoint's model has no masses (its load cases are nodal FORCE and MOMENT). Give "
                          "the weights as FORCE cards, or pass --ignore GRAV (ignore=['GRAV']) to leave the "
                          "gravity out")


def _one_load(ctx: _Context, g, comp, val, c: Card) -> dict:
    if g in ctx.dropped:
        raise c.error(f"{c.name} at GRID {g}, which is on no imported element")
    ld = {"node": ctx.gmap[g], "dof": DOFS[comp - 1], "value": val}
    jt = ctx.joint_at(g)
    if jt is None:
        return ld
    if jt.location is not None:
        raise c.error(f"{c.name} at GRID {g}, an end of CBUSH {jt.card.s(0)} (line {jt.card.line}) with a length: not "
                      "imported (the GRID is the end of a bar on a rigid link to the spring, no longer a node of "
                      "the model; a load there would need its moment about the spring location)")
    if comp >= 4:
        if g not in ctx.branch_of or len(jt.grids) == 1:
            raise c.error(f"MOMENT at joint GRID {g}: a moment at a joint acts on one branch; put it on the "
                          "branch's own GRID")
        ld["branch"] = ctx.branch_of[g]
    elif jt.kt is not None and g != jt.node:
        raise c.error(f"FORCE at branch GRID {g} of a joint with translational springs: only forces on the "
                      "centre are imported")
    return ld


def _joint_specs(text: str, found, offsets) -> list:
    names = {int(m.group(2)): _unlabel(m.group(1)) for m in
             re.finditer(r"^\$ joint (\S+) node (\d+) branch 1 element \d+: GRID \d+\s*$", text, re.MULTILINE)}
    names |= {int(m.group(2)): _unlabel(m.group(1)) for m in
              re.finditer(r"^\$ joint (\S+) node (\d+) centre: GRID \d+\s*$", text, re.MULTILINE)}
    if None in names.values():
        names = {}
    specs = []
    for jt in found:
        n = len(jt.branches)
        spec = {"id": names.get(jt.node, f"J{jt.node}"), "node": jt.node, "branches": jt.branches}
        if jt.coupled:
            m = 3 * n - 3
            spec["model"] = "coupled"
            spec["parameters"] = [float(jt.KJ[i, j]) for i in range(m) for j in range(i, m)]
        else:
            spec["model"] = "uncoupled"
            spec["parameters"] = [jt.start or 1.0] * (3 * n * (n - 1) // 2)
        if jt.kt is not None:
            spec["kt"] = jt.kt
        if any((jt.node, b) in offsets for b in jt.branches):
            spec["offsets"] = [offsets.get((jt.node, b), [0.0, 0.0, 0.0]) for b in jt.branches]
        specs.append(spec)
    return specs


def _uncoupled_parameters(doc, found, src):
    """Each uncoupled spring's value at its place in the core's layout (Model.joint_G)."""
    if not any(not jt.coupled and jt.start is None for jt in found):
        return
    from .bdf_joints import uncoupled_springs

    model = Model.from_json(json.dumps(doc), src)
    for ji, jt in enumerate(found):
        if jt.coupled or jt.start is not None:
            continue
        k = uncoupled_springs(jt.KJ, len(jt.branches))
        doc["joints"][ji]["parameters"] = [k[(min(a, b), max(a, b), c)] for a, b, c in
                                           _springs(model, ji, len(jt.branches))]


_LOADS_READ = {"FORCE", "MOMENT", "LOAD"}  # the cards _loads reads (used only after it)


def _leftovers(deck: Deck, ignore: set, before_loads: bool = False):
    """Every card not imported: refused when it changes the response (unless ignored), else noted.
    ``before_loads``: the check before the loads are read, of every card but those the loads use,
    refusing only (no notes): a load at a GRID only a refused card (an RBAR) holds is then blamed
    on that card, not on the load."""
    from ..errors import FileFormatError

    bad = []
    for c in deck.cards:
        if c.used or (before_loads and c.name in _LOADS_READ):
            continue
        if changes_response(c.name) and c.name not in ignore:
            bad.append(c)
        elif not before_loads:
            asked = c.name in ignore or (c.name == "PARAM" and c.s(0).upper() in ignore)
            tag = "ignored (as asked)" if asked else "not imported"
            deck.notes.append(f"{tag}: {c.name} {c.s(0)} (line {c.line})")
    if bad:
        first = ", ".join(f"{c.name} {c.s(0)} (line {c.line})" for c in bad[:10])
        kinds = sorted({c.name for c in bad})
        raise FileFormatError(f"{deck.source}: {len(bad)} card(s) that change the stiffness, constraints or loads "
                              f"are not imported: {first}{' ...' if len(bad) > 10 else ''}; the model would "
                              f"differ from the deck. Pass --ignore {' --ignore '.join(kinds)} (ignore=[...]) to "
                              "leave them out on purpose")
