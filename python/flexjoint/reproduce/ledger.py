"""The reproduction ledger: one record per number printed in the paper's results,
``{"id", "paper", "ours", "ours_std", "unit", "command", "note"}`` (``ours_std`` for
estimates, else null), written by ``flexjoint reproduce all --out DIR`` as ``DIR/ledger.json``."""

from __future__ import annotations

import math


class Ledger:
    """Records in the order the studies add them; ids are unique."""

    def __init__(self):
        self.records: list[dict] = []
        self._ids: set[str] = set()

    def add(self, id: str, paper, ours, *, unit: str, command: str, note: str = "", ours_std=None) -> None:
        if id in self._ids:
            raise ValueError(f"ledger id '{id}' recorded twice")
        self._ids.add(id)
        self.records.append({"id": id, "paper": _num(paper), "ours": _num(ours), "ours_std": _num(ours_std),
                             "unit": unit, "command": command, "note": note})

    def extend(self, other: Ledger) -> None:
        for r in other.records:
            self.add(r["id"], r["paper"], r["ours"], unit=r["unit"], command=r["command"], note=r["note"],
                     ours_std=r["ours_std"])

    def get(self, id: str) -> dict:
        return next(r for r in self.records if r["id"] == id)


def _num(v):
    """A number for JSON: a failed run's NaN is null (no value); infinity is refused later by
    the JSON writer."""
    if v is None:
        return None
    v = float(v)
    return None if math.isnan(v) else v
