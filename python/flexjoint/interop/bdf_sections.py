"""Sections from a Nastran deck (docs/interop.md, "Import"): MAT1, PBAR, PBARL (the section
types BAR, BOX, TUBE, I, CHAN, L, ROD computed to A, I1, I2, I12, J) and constant PBEAM.

PBARL dimensions are those of the MSC Nastran Quick Reference Guide's PBARL figure: y_elem is
the figure's vertical axis, z_elem the horizontal one, the element x axis out of the page; I1 =
∫y² dA (bending in plane 1, flexjoint's Iz), I2 = ∫z² dA (flexjoint's Iy), I12 = ∫yz dA
(flexjoint's Iyz), all about the centroid."""

from __future__ import annotations

import math

import numpy as np

from .bdf_cards import Card


def mat1(c: Card, notes: list | None = None) -> tuple[float, float]:
    """(E, G) of a MAT1 by Nastran's rules (MSC QRG, MAT1 remark 3): E and G given: used as given
    (NU = E/2G − 1, which a beam does not use; so with all three given); E and NU: G = E/2(1 + NU);
    G and NU: E = 2(1 + NU) G. E alone (Nastran: G = 0, NU = 0) or G alone (E = 0) gives a beam
    without torsional or without axial and bending stiffness, refused by name, as is a given E or
    G that is not above 0 and an NU outside (−1, 0.5] that would set E or G. With all three given
    and E ≠ 2(1 + NU) G by more than 1 % (Nastran warns), E and G are used as given, noted."""
    E, G, nu = (c.real(i) if c.s(i) else None for i in (1, 2, 3))
    for name, val, i in (("E", E, 1), ("G", G, 2)):
        if val is not None and not val > 0.0:
            raise c.error(f"MAT1 {c.s(0)}: {name} = {c.s(i)}: flexjoint's beams need E and G above 0")
    if E is not None and G is not None:
        if nu is not None and abs(1.0 - E / (2.0 * (1.0 + nu) * G)) > 0.01 and notes is not None:
            notes.append(f"MAT1 {c.s(0)} (line {c.line}): E, G and NU = {c.s(3)} disagree (E ≠ 2(1 + NU) G by more than "
                         "1 %; Nastran warns): E and G used as given, as Nastran's beams use them")
        return E, G
    if nu is not None and not -1.0 < nu <= 0.5:
        raise c.error(f"NU = {c.s(3)} is outside (-1, 0.5], the range of an isotropic material")
    if E is not None and nu is not None:
        return E, E / (2.0 * (1.0 + nu))
    if G is not None and nu is not None:
        return 2.0 * G * (1.0 + nu), G
    if E is not None:
        raise c.error(f"MAT1 {c.s(0)} gives E only: Nastran then sets G = 0 and NU = 0 (MAT1 remark 3), a beam "
                      "without torsional (or shear) stiffness, which flexjoint's beam cannot be; give G or NU")
    if G is not None:
        raise c.error(f"MAT1 {c.s(0)} gives G only: Nastran then sets E = 0 and NU = 0, a beam without axial or "
                      "bending stiffness, which flexjoint's beam cannot be; give E or NU")
    raise c.error(f"MAT1 {c.s(0)} gives none of E, G and NU (Nastran needs E or G)")


def _rectangles(rects):
    """(A, I1, I2, I12) about the centroid of a union of non-overlapping axis-aligned
    rectangles (z0, z1, y0, y1)."""
    r = np.array(rects, dtype=float)
    w, h = r[:, 1] - r[:, 0], r[:, 3] - r[:, 2]
    a = w * h
    zc, yc = (r[:, 0] + r[:, 1]) / 2, (r[:, 2] + r[:, 3]) / 2
    A = float(a.sum())
    z0, y0 = float(a @ zc) / A, float(a @ yc) / A
    I1 = float(np.sum(w * h**3 / 12 + a * (yc - y0) ** 2))
    I2 = float(np.sum(h * w**3 / 12 + a * (zc - z0) ** 2))
    I12 = float(np.sum(a * (yc - y0) * (zc - z0)))
    return A, I1, I2, I12


def _open_J(rects) -> float:
    """Torsion constant of a thin-walled open section: Σ l t³ / 3 over its rectangles (long side
    l, short side t); no junction or fillet terms."""
    out = 0.0
    for z0, z1, y0, y1 in rects:
        l, t = max(z1 - z0, y1 - y0), min(z1 - z0, y1 - y0)
        out += l * t**3 / 3.0
    return out


def rectangle_J(b: float, h: float) -> float:
    """Saint-Venant torsion constant of a solid b x h rectangle (the exact series, odd n to
    n = 199: the truncation is below 1e-12 relative)."""
    a, c = max(b, h), min(b, h)
    s = sum(math.tanh(n * math.pi * a / (2 * c)) / n**5 for n in range(1, 200, 2))
    return a * c**3 / 3.0 * (1.0 - 192.0 / math.pi**5 * (c / a) * s)


DIMS = {"ROD": 1, "TUBE": 2, "BAR": 2, "BOX": 4, "I": 6, "CHAN": 4, "L": 4}


def pbarl_properties(kind: str, d: list[float], where: str) -> dict:
    """A, I1, I2, I12, J of a PBARL section ``kind`` with dimensions ``d`` (DIM1, DIM2, ...)."""
    from ..errors import FileFormatError

    def need(ok: bool, what: str):
        if not ok:
            raise FileFormatError(f"{where}: PBARL {kind} dimensions {d}: {what}")

    need(all(x > 0 for x in d) or (kind == "TUBE" and d[0] > 0 and d[1] == 0), "every DIM must be > 0")
    if kind == "ROD":
        r = d[0]
        A, I = math.pi * r**2, math.pi * r**4 / 4
        return {"A": A, "I1": I, "I2": I, "I12": 0.0, "J": 2 * I}
    if kind == "TUBE":
        ro, ri = d
        need(ri < ro, "DIM2 (inner radius) must be below DIM1 (outer radius)")
        A, I = math.pi * (ro**2 - ri**2), math.pi * (ro**4 - ri**4) / 4
        return {"A": A, "I1": I, "I2": I, "I12": 0.0, "J": 2 * I}
    if kind == "BAR":
        b, h = d  # DIM1 along z, DIM2 along y
        A, I1, I2, I12 = _rectangles([(0, b, 0, h)])
        return {"A": A, "I1": I1, "I2": I2, "I12": 0.0, "J": rectangle_J(b, h)}
    if kind == "BOX":
        b, h, t1, t2 = d  # width (z), height (y), top/bottom wall, side walls
        need(2 * t2 < b and 2 * t1 < h, "walls thicker than half the box (2 DIM4 < DIM1, 2 DIM3 < DIM2)")
        rects = [(0, b, 0, t1), (0, b, h - t1, h), (0, t2, t1, h - t1), (b - t2, b, t1, h - t1)]
        A, I1, I2, _ = _rectangles(rects)
        # Bredt-Batho on the wall midlines: J = 4 Am² / ∮ ds/t.
        am, ring = (b - t2) * (h - t1), 2 * (b - t2) / t1 + 2 * (h - t1) / t2
        return {"A": A, "I1": I1, "I2": I2, "I12": 0.0, "J": 4 * am**2 / ring}
    if kind == "I":
        h, wa, wb, tw, ta, tb = d  # height, bottom and top flange widths, web, bottom and top flanges
        need(ta + tb < h, "flanges thicker than the section (DIM5 + DIM6 < DIM1)")
        need(tw <= min(wa, wb), "web thicker than a flange is wide")
        rects = [(-wa / 2, wa / 2, 0, ta), (-tw / 2, tw / 2, ta, h - tb), (-wb / 2, wb / 2, h - tb, h)]
    elif kind == "CHAN":
        b, h, tw, tf = d  # flange width incl. web (z), height (y), web, flanges
        need(tw < b and 2 * tf < h, "web or flanges too thick (DIM3 < DIM1, 2 DIM4 < DIM2)")
        rects = [(0, tw, 0, h), (tw, b, 0, tf), (tw, b, h - tf, h)]
    elif kind == "L":
        b, h, t1, t2 = d  # horizontal leg length (z), vertical leg (y), their thicknesses
        need(t2 < b and t1 < h, "legs too thick (DIM4 < DIM1, DIM3 < DIM2)")
        rects = [(0, b, 0, t1), (0, t2, t1, h)]
    else:
        raise FileFormatError(f"{where}: PBARL type {kind} is not imported (types: {', '.join(DIMS)})")
    A, I1, I2, I12 = _rectangles(rects)
    return {"A": A, "I1": I1, "I2": I2, "I12": I12, "J": _open_J(rects)}


def _section(E, G, A, I1, I2, I12, J, k1=None, k2=None) -> dict:
    s = {"E": E, "G": G, "A": A, "Iy": I2, "Iz": I1, "Iyz": I12, "J": J}
    if k1:
        s["Asy"] = k1 * A
    if k2:
        s["Asz"] = k2 * A
    return s


def pbar(c: Card, E: float, G: float, notes: list | None = None) -> dict:
    """PBAR: A, I1 -> Iz, I2 -> Iy, J, I12 -> Iyz; K1, K2 -> Asy = K1 A, Asz = K2 A (blank or 0:
    no shear flexibility, as Nastran; and with I12 not 0, where Nastran ignores K1 and K2, noted).
    A blank A, I1, I2 or J is Nastran's default 0.0, alike for all four; flexjoint's beam needs
    each positive, so 0 (given or blank) is refused naming the field."""
    vals = {}
    for name, i in (("A", 2), ("I1", 3), ("I2", 4), ("J", 5)):
        vals[name] = c.real(i, 0.0)
        if not vals[name] > 0:
            given = f"= {c.s(i)}" if c.s(i) else "is blank (Nastran's default 0.0)"
            raise c.error(f"{name} {given}: flexjoint's beams need A, I1, I2 and J above 0")
    i12, k1, k2 = c.real(18, 0.0), c.real(16, 0.0), c.real(17, 0.0)
    if i12 != 0.0 and (k1 or k2):
        if notes is not None:
            notes.append(f"PBAR {c.s(0)} (line {c.line}): K1 = {c.s(16) or 0}, K2 = {c.s(17) or 0} ignored, as Nastran "
                         "ignores them when I12 is not 0: imported shear-rigid")
        k1 = k2 = 0.0
    return _section(E, G, vals["A"], vals["I1"], vals["I2"], i12, vals["J"], k1, k2)


def pbarl(c: Card, E: float, G: float, notes: list) -> dict:
    """PBARL of one of the types of :data:`DIMS`; shear-rigid (noted)."""
    kind = c.s(3).upper()
    if kind not in DIMS:
        raise c.error(f"PBARL type '{c.s(3)}' is not imported (types: {', '.join(DIMS)})")
    if c.s(2) not in ("", "MSCBML0"):
        raise c.error(f"PBARL GROUP '{c.s(2)}' is not imported (only the standard MSCBML0 sections)")
    d = [c.real(8 + i) for i in range(DIMS[kind])]
    p = pbarl_properties(kind, d, c.where)
    notes.append(f"PBARL {c.s(0)} ({kind}): imported shear-rigid (Nastran also derives shear factors for "
                 "a PBARL; flexjoint's section gets none)")
    return _section(E, G, p["A"], p["I1"], p["I2"], p["I12"], p["J"])


def pbeaml(c: Card, E: float, G: float, notes: list) -> dict:
    """A constant PBEAML of one of the types of :data:`DIMS` (the PBARL figures): end A's DIMs,
    shear-rigid (noted, as a PBARL). Its stations (SO, X/XB, DIM1 ... DIMn, NSM each; a blank DIM
    is end A's) must repeat end A's dimensions: a tapered PBEAML is refused."""
    kind = c.s(3).upper()
    if kind not in DIMS:
        raise c.error(f"PBEAML type '{c.s(3)}' is not imported (types: {', '.join(DIMS)})")
    if c.s(2) not in ("", "MSCBML0"):
        raise c.error(f"PBEAML GROUP '{c.s(2)}' is not imported (only the standard MSCBML0 sections)")
    n = DIMS[kind]
    end_a = [c.real(8 + i) for i in range(n)]
    i = 8 + n + 1  # after NSM(A): the stations, n + 3 fields each
    while i < len(c.fields) and any(c.s(j) for j in range(i, min(i + n + 3, len(c.fields)))):
        if c.s(i).upper() not in ("", *_SO):
            raise c.error(f"PBEAML {c.s(0)}: '{c.s(i)}' is not a stress-output flag SO (YES or NO) where a station "
                          "starts")
        dims = [c.real(i + 2 + k) if c.s(i + 2 + k) else end_a[k] for k in range(n)]
        if any(not math.isclose(v, a, rel_tol=1e-12, abs_tol=0.0) for v, a in zip(dims, end_a)):
            raise c.error(f"PBEAML {c.s(0)} is tapered (station X/XB = {c.s(i + 1)}: DIMs {dims} against end A's "
                          f"{end_a}); only a constant PBEAML is imported")
        i += n + 3
    p = pbarl_properties(kind, end_a, c.where)
    notes.append(f"PBEAML {c.s(0)} ({kind}): imported shear-rigid (Nastran also derives shear factors for "
                 "a PBEAML; flexjoint's section gets none)")
    return _section(E, G, p["A"], p["I1"], p["I2"], p["I12"], p["J"])


_SO = ("YES", "YESA", "NO")


def pbeam(c: Card, E: float, G: float, notes: list) -> dict:
    """A constant PBEAM: end A's A, I1, I2, I12, J; K1, K2 (default 1.0, as Nastran) -> Asy, Asz.
    A station with other values (a tapered beam) and shear-centre or neutral-axis offsets are
    refused."""
    end_a = [c.real(2), c.real(3), c.real(4), c.real(5, 0.0), c.real(6, 0.0)]
    # Fields 8-15 are end A's stress points C1 ... F2 unless field 8 starts a station (SO);
    # then the stations, then K1 K2 S1 S2 NSI(A) NSI(B) CW(A) CW(B) and M1(A) ... N2(B).
    i = 8 if c.s(8).upper() in _SO else 16
    while c.s(i).upper() in _SO:
        so = c.s(i).upper()
        vals = [c.real(i + 2 + k) if c.s(i + 2 + k) else end_a[k] for k in range(5)]
        if any(not math.isclose(v, a, rel_tol=1e-12, abs_tol=0.0) for v, a in zip(vals, end_a)):
            raise c.error(f"PBEAM {c.s(0)} is tapered (station X/XB = {c.s(i + 1)}: A, I1, I2, I12, J "
                          f"{vals} against end A's {end_a}); only a constant PBEAM is imported")
        i += 16 if so == "YES" else 8
    k1, k2 = c.real(i, 1.0), c.real(i + 1, 1.0)
    s1, s2 = c.real(i + 2, 0.0), c.real(i + 3, 0.0)
    cw = c.real(i + 6, 0.0), c.real(i + 7, 0.0)
    offs = [c.real(j, 0.0) for j in range(i + 8, min(len(c.fields), i + 16))]
    if s1 or s2 or any(offs):
        raise c.error(f"PBEAM {c.s(0)}: shear-centre (S1, S2) or neutral-axis (M, N) offsets are not imported")
    if any(cw):
        notes.append(f"PBEAM {c.s(0)}: warping coefficients CW ignored (no warping DOFs in flexjoint)")
    return _section(E, G, *end_a[:3], end_a[3], end_a[4], k1, k2)
