"""Coordinate systems of a Nastran deck (docs/interop.md, "Import"): CORD2R, chained through
their RID to other CORD2R or to the basic system, and GRIDs resolved to the basic system."""

from __future__ import annotations

import numpy as np

from .bdf_cards import Card

_OTHER = ("CORD1R", "CORD1C", "CORD1S", "CORD2C", "CORD2S", "CORD3G", "CORD3R")


class Systems:
    """The rectangular systems of a deck: ``frame(cid)`` is (origin, R) in the basic system, the
    columns of R the system's unit axes (CORD2R: z along A->B, x in the plane of A, B, C)."""

    def __init__(self, cards: list[Card]):
        from ..errors import FileFormatError

        self.cards: dict[int, Card] = {}
        self.other: dict[int, Card] = {}
        for c in cards:
            if c.name == "CORD2R" or c.name in _OTHER:
                cid = c.int(0)
                if cid == 0 or cid in self.cards or cid in self.other:
                    raise FileFormatError(f"{c.where}: coordinate system {cid} is defined twice (or is the "
                                          "basic system 0)")
                (self.cards if c.name == "CORD2R" else self.other)[cid] = c
                c.used = True
        self._frames: dict[int, tuple[np.ndarray, np.ndarray]] = {0: (np.zeros(3), np.eye(3))}

    def frame(self, cid: int, where: str, chain: tuple = ()) -> tuple[np.ndarray, np.ndarray]:
        from ..errors import FileFormatError

        if cid in self._frames:
            return self._frames[cid]
        if cid in self.other:
            raise FileFormatError(f"{where}: coordinate system {cid} is a {self.other[cid].name}; only CORD2R "
                                  "(rectangular, by three points) is imported")
        if cid not in self.cards:
            raise FileFormatError(f"{where}: coordinate system {cid} is not in the deck")
        if cid in chain:
            raise FileFormatError(f"{where}: coordinate systems {' -> '.join(map(str, (*chain, cid)))} "
                                  "reference each other in a loop")
        c = self.cards[cid]
        o_r, R_r = self.frame(c.int(1, 0), c.where, (*chain, cid))
        a, b, p = (np.array([c.real(k, 0.0) for k in range(j, j + 3)]) for j in (2, 5, 8))
        z = b - a
        y = np.cross(z, p - a)
        if not (np.linalg.norm(z) > 0.0 and np.linalg.norm(y) > 1e-12 * np.linalg.norm(z) * np.linalg.norm(p - a)):
            raise c.error(f"CORD2R {cid}: points A, B, C are coincident or on one line")
        z, y = z / np.linalg.norm(z), y / np.linalg.norm(y)
        R = np.column_stack([np.cross(y, z), y, z])
        self._frames[cid] = (o_r + R_r @ a, R_r @ R)
        return self._frames[cid]

    def rotation(self, cid: int, where: str) -> np.ndarray:
        return self.frame(cid, where)[1]


def grids(cards: list[Card], systems: Systems):
    """{GRID: basic xyz}, the GRID order, {GRID: CD} (non-zero only) and {GRID: PS components}."""
    from ..errors import FileFormatError

    xyz, order, cd, ps = {}, [], {}, {}
    # GRDSET: the CP, CD and PS of every GRID whose field is blank (an explicit value, 0 too, is
    # the GRID's own), as Nastran; a superelement id (SEID) is refused
    sets = [c for c in cards if c.name == "GRDSET"]
    if len(sets) > 1:
        raise FileFormatError(f"{sets[1].where}: a second GRDSET (the first at line {sets[0].line})")
    gs = sets[0] if sets else None
    if gs is not None:
        gs.used = True
        if gs.s(7) and gs.int(7) != 0:
            raise gs.error(f"GRDSET: SEID {gs.s(7)}: superelements are not imported")
    for c in cards:
        if c.name != "GRID":
            continue
        c.used = True
        g = c.int(0)
        if g in xyz:
            raise FileFormatError(f"{c.where}: GRID {g} is defined twice")
        if c.s(7) and c.int(7) != 0:
            raise c.error(f"GRID {g}: SEID {c.s(7)}: superelements are not imported")
        src = {k: (c if c.s(k) or gs is None else gs) for k in (1, 5, 6)}  # the field's card
        where = c.where if all(v is c for v in src.values()) else f"{c.where} (with GRDSET, line {gs.line})"
        o, R = systems.frame(src[1].int(1, 0), where)
        xyz[g] = [float(v) for v in o + R @ np.array([c.real(k, 0.0) for k in (2, 3, 4)])]
        order.append(g)
        if src[5].int(5, 0) != 0:
            cd[g] = src[5].int(5)
            systems.frame(cd[g], where)
        p = src[6].s(6)
        if p and p != "0":
            if any(ch not in "123456" for ch in p):
                raise FileFormatError(f"{where}: GRID {g}: PS '{p}' is not digits 1-6")
            ps[g] = {int(ch) for ch in p}
    return xyz, order, cd, ps
