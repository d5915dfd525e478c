"""Reading a Nastran deck into cards (docs/interop.md, "Import"): small-field (8 characters),
large-field (16, ``NAME*``) and free-field (commas) lines with their continuations, and the
case control's ``LOAD =`` / ``SPC =`` selections."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field


@dataclass
class Card:
    """One bulk-data entry: its name, fields 2.. (continuation markers removed, every physical
    line padded to its full width so fields keep their positions) and the line it starts on."""

    name: str
    fields: list[str]
    line: int
    source: str = "deck"
    used: bool = field(default=False, compare=False)

    @property
    def where(self) -> str:
        return f"{self.source}, line {self.line} ({self.name} {self.s(0)})"

    def s(self, i: int) -> str:
        """Field ``i`` (0 = field 2 of the card) as text, '' when blank or absent."""
        return self.fields[i] if i < len(self.fields) else ""

    def int(self, i: int, default: int | None = None) -> int:
        t = self.s(i)
        if t == "" and default is not None:
            return default
        return int_in(t, self.where)

    def real(self, i: int, default: float | None = None) -> float:
        t = self.s(i)
        if t == "" and default is not None:
            return default
        return real_in(t, self.where)

    def error(self, message: str):
        from ..errors import FileFormatError

        return FileFormatError(f"{self.where}: {message}")


_REAL = re.compile(r"([+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+))([+-][0-9]+)")


def real_in(text: str, where: str) -> float:
    """A Nastran real: ``1.5``, ``1.5E+3``, ``1.5D3`` or the implicit exponent ``1.5+3``."""
    from ..errors import FileFormatError

    t = text.strip().upper().replace("D", "E")
    m = _REAL.fullmatch(t)
    try:
        v = float(f"{m.group(1)}e{m.group(2)}") if m else float(t)
    except ValueError:
        raise FileFormatError(f"{where}: '{text}' is not a real number") from None
    if not math.isfinite(v):
        raise FileFormatError(f"{where}: '{text}' is not finite")
    return v


def int_in(text: str, where: str) -> int:
    from ..errors import FileFormatError

    try:
        return int(text.strip())
    except ValueError:
        raise FileFormatError(f"{where}: '{text}' is not an integer") from None


def is_int_field(text: str) -> bool:
    """Nastran tells an integer from a real by its text: no decimal point, no exponent."""
    return re.fullmatch(r"[+-]?[0-9]+", text.strip()) is not None


def _split(line: str, no: int, source: str):
    """(head, data fields) of one physical line; the continuation field (10, or 6 in
    large-field) is dropped."""
    from ..errors import FileFormatError

    if "," in line:
        cells = [c.strip() for c in line.split(",")]
        head, cells = cells[0], cells[1:]
        width = 4 if head.endswith("*") or head.startswith("*") else 8
        if len(cells) > width + 1:
            raise FileFormatError(f"{source}, line {no}: {len(cells) + 1} fields on a free-field line "
                                  f"(at most {width + 2} with the continuation field)")
        cells = cells[:width]
    elif line[:1] == "*" or line[:8].rstrip().endswith("*"):
        head, width = line[:8].strip(), 4
        cells = [line[8 + 16 * i:8 + 16 * (i + 1)].strip() for i in range(4)]
    else:
        head, width = line[:8].strip(), 8
        cells = [line[8 + 8 * i:8 + 8 * (i + 1)].strip() for i in range(8)]
    for c in cells:
        if c.startswith("=") or (c.startswith("*") and c[1:2].isdigit()):
            raise FileFormatError(f"{source}, line {no}: replication ('{c}') is not imported; write the "
                                  "fields out")
    return head, cells + [""] * (width - len(cells))


def read_cards(text: str, source: str) -> list[Card]:
    """The bulk data of ``text`` as cards: after ``BEGIN BULK`` when the deck has one, up to
    ``ENDDATA``; ``$`` comments and blank lines skipped; ``INCLUDE`` refused."""
    from ..errors import FileFormatError

    lines = text.splitlines()
    start = next((i + 1 for i, ln in enumerate(lines) if ln.strip().upper().startswith("BEGIN BULK")), 0)
    cards: list[Card] = []
    for no, raw in enumerate(lines[start:], start=start + 1):
        line = raw.split("$", 1)[0].rstrip().expandtabs(8)
        if not line.strip():
            continue
        up = line.strip().upper()
        if up.startswith("ENDDATA"):
            break
        if up.startswith("INCLUDE"):
            raise FileFormatError(f"{source}, line {no}: INCLUDE is not followed; give the deck as one file")
        head, cells = _split(line, no, source)
        if head == "" or head.startswith(("+", "*")):
            if not cards:
                raise FileFormatError(f"{source}, line {no}: a continuation line before any card")
            cards[-1].fields.extend(cells)
        else:
            cards.append(Card(head.rstrip("*").upper(), cells, no, source))
    for c in cards:
        while c.fields and c.fields[-1] == "":
            c.fields.pop()
    return cards


def case_control(text: str) -> tuple[list[int], int | None, bool]:
    """The load sets (``LOAD = n``, in subcase order, each once), the SPC set (``SPC = n``, one
    for the whole deck or None) of the case control (the lines before ``BEGIN BULK``), and
    whether the deck has one (any line before ``BEGIN BULK`` that is not blank or a comment)."""
    from ..errors import FileFormatError

    lines = text.splitlines()
    end = next((i for i, ln in enumerate(lines) if ln.strip().upper().startswith("BEGIN BULK")), None)
    if end is None:
        return [], None, False
    present = any(ln.split("$", 1)[0].strip() for ln in lines[:end])
    loads, spcs = [], set()
    for ln in lines[:end]:
        m = re.fullmatch(r"\s*(LOAD|SPC)\s*=\s*(\d+)\s*", ln.split("$", 1)[0].upper())
        if m and m.group(1) == "LOAD":
            if int(m.group(2)) not in loads:
                loads.append(int(m.group(2)))
        elif m:
            spcs.add(int(m.group(2)))
    if len(spcs) > 1:
        raise FileFormatError(f"the case control selects {len(spcs)} SPC sets ({sorted(spcs)}); flexjoint's "
                              "model has one set of supports")
    return loads, (spcs.pop() if spcs else None), present
