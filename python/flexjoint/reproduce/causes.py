"""Runs that show the cause of each difference between our reproduction and the paper, or
between this reproduction and the project's earlier one: each row changes one setting of the
Table 2 run and reports what it does."""

from __future__ import annotations

import math
import time

import numpy as np

from .. import frame
from ..identify import identify
from ..simulate import simulate
from ._writer import Writer, command, meta, start
from .paper import PAPER_T2_STD

SETTINGS = (  # (id, what changes, simulate options, layout or (layout, draw seed))
    ("paper", "the paper's setup (this reproduction)", {}, "both"),
    ("floor", "an absolute floor of 1e-3 x the largest |reading| of each kind (the earlier default)", {"floor": "old"}, "both"),
    ("away", "loads only away from the joint (the earlier bundled cube)", {}, "away"),
    ("at_joint", "loads only at the joint", {}, "at_joint"),
    ("draws2", "other load-case draws (seed 2 of the layout)", {}, ("both", 2)),
    ("draws3", "other load-case draws (seed 3 of the layout)", {}, ("both", 3)),
    ("avg3x1mm", "three stations 1 mm apart averaged per branch-end rotation (section V)", {"averaging": (3, 0.001)}, "both"),
    ("avg3x5mm", "three stations 5 mm apart averaged per branch-end rotation", {"averaging": (3, 0.005)}, "both"),
    ("avg5x5mm", "five stations 5 mm apart averaged per branch-end rotation", {"averaging": (5, 0.005)}, "both"),
)


def _old_floor(model, seed):
    """The earlier default: sigma floored at 1e-3 x the largest |response| of the same kind."""
    exact = simulate(model, "joint", noise=0.05, seed=seed, cases=20)
    rot = np.array([r[3].startswith("r") for r in exact.rows])
    ex = np.abs(exact.exact)
    return (1e-3 * ex[~rot].max(), 1e-3 * ex[rot].max())


def causes(out: str, *, seed: int = 1, fast: bool = False) -> dict:
    t0 = time.perf_counter()
    cube = frame.example("cube")
    w = Writer(out, "causes", meta("causes", out, seed, fast, "Table 2's run (cube, joint sensors, 20 load "
                                   "cases, 5% relative noise, reference-point rotations) with one setting changed"))
    rows, res = [], {}
    for key, label, kw, layout in SETTINGS:
        layout, draws = layout if isinstance(layout, tuple) else (layout, 1)
        model = cube if (layout, draws) == ("both", 1) else cube.with_load_layout(layout, cases=20, seed=draws)
        kw = dict(kw)
        if kw.get("floor") == "old":
            kw["floor"] = _old_floor(model, seed)
        meas = simulate(model, "joint", noise=0.05, seed=seed, cases=20, **kw)
        r = identify(model, meas, initial=start(model, 1.5))
        bound = set(r["at_bound"])
        sd = np.array([math.nan if n in bound or s is None else 100 * s / v for n, s, v in zip(r["names"], r["std"], r["values"])])
        err = 100 * np.abs(r["values"] / 1e4 - 1)
        res[key] = {"label": label, "std_pct": sd.tolist(), "error_pct": err.tolist(), "chi2": r["chi2"], "dof": r["dof"]}
        rows.append([label, float(np.nanmin(sd)), float(np.nanmedian(sd)), float(np.nanmax(sd)), float(err.max()),
                     f"{r['chi2']:.1f} / {r['dof']}", ", ".join(bound) or "none"])
    rows.append(["paper, Table 2", min(PAPER_T2_STD), float(np.median(PAPER_T2_STD)), max(PAPER_T2_STD),
                 1.84, "", ""])
    w.table("causes_table2", "What each setting does to Table 2's standard deviations",
            ["setting", "std % min", "median", "max", "largest |error| %", "chi2 / dof", "springs at a bound"],
            rows, ["", ".2f", ".2f", ".2f", ".2f", "", ""],
            "Same seed and load-case draws in every row. The averaging rows read each branch-end rotation as the "
            "mean of the stations (noise 1/sqrt(N) of one station's) while the model predicts the branch-end "
            "rotation: the smaller std comes with a representation error that chi2 shows.")
    spread = _draw_spread(cube, w, seed=seed, n_draws=8 if fast else 40)
    w.finish()
    return {"seed": seed, "rows": res, "draw_spread": spread, "command": command("causes", out, seed, fast), "files": w.files,
            "seconds": time.perf_counter() - t0}


def _draw_spread(cube, w: Writer, *, seed: int, n_draws: int) -> dict:
    """Table 2's std per spring over many draws of the paper's load layout (the paper does not
    print its load cases): where each printed std sits among ours, and how often a draw
    matches all nine printed values to 30%."""
    stds = []
    for draw in range(1, n_draws + 1):
        model = cube.with_load_layout("both", cases=20, seed=draw)
        meas = simulate(model, "joint", noise=0.05, seed=seed, cases=20)
        r = identify(model, meas, initial=start(model, 1.5))
        bound = set(r["at_bound"])
        stds.append([math.nan if n in bound or s is None else 100 * s / v for n, s, v in zip(r["names"], r["std"], r["values"])])
    sd = np.array(stds)  # draws x 9
    paper = np.array(PAPER_T2_STD)
    within = np.abs(sd / paper - 1) <= 0.3
    rows = []
    for i, name in enumerate(r["names"]):
        col = sd[:, i]
        ok = col[np.isfinite(col)]
        rows.append([name.split(".")[-1], paper[i], float(np.min(ok)), float(np.median(ok)), float(np.max(ok)),
                     100 * float(np.mean(ok <= paper[i])), 100 * float(np.mean(within[:, i]))])
    all9 = int(np.sum(np.all(within, axis=1)))
    w.table("causes_table2_draws", "Table 2's standard deviations over draws of the load cases",
            ["spring", "paper std %", "ours: min", "median", "max", "draws below the paper's %",
             "draws within 30% of the paper's %"],
            rows, ["", ".2f", ".2f", ".2f", ".2f", ".0f", ".0f"],
            f"{n_draws} draws of the paper's layout (20 cases at both ends of the branch members, "
            f"`with_load_layout('both', seed=draw)`), noise seed {seed}. The paper prints neither its load cases "
            f"nor their count for Table 2. {all9} of {n_draws} draws have all nine within 30% of the printed "
            "values.")
    return {"n_draws": n_draws, "std_pct": sd.tolist(), "all_nine_within_30pct": all9,
            "paper_in_range": [bool(np.nanmin(sd[:, i]) <= paper[i] <= np.nanmax(sd[:, i])) for i in range(9)]}
