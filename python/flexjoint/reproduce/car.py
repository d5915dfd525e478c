"""Car (section VI-B): Table 4 (5 load cases, joint-only vs away sensors) and Table 5 (away
sensors, 5 to 20 load cases). The car is our own body-in-white with the paper's counts and
section properties (docs/car.md); its loads act at the far ends of the joint's members."""

from __future__ import annotations

import time

from .. import frame
from ..identify import identify
from ..simulate import simulate
from ._writer import Writer, command, meta, pct, start, std_of
from .ledger import Ledger
from .paper import (
    CAR_TRUTH,
    NAMES9,
    PAPER_T4_AWAY,
    PAPER_T4_AWAY_STD,
    PAPER_T4_JOINT,
    PAPER_T4_JOINT_STD,
    PAPER_T5,
    PAPER_T5_CASES,
)


def car(out: str, *, seed: int = 1, fast: bool = False) -> dict:
    """Table 4 (5 load cases, joint-only vs away sensors) and Table 5 (away sensors, 5, 8, 10, 15,
    20 load cases; 5 and 10 in ``fast`` mode), std in % of the actual 1.15e5 N*m."""
    t0 = time.perf_counter()
    model = frame.example("car")
    w = Writer(out, "car", meta("car", out, seed, fast,
                                             "car, joint J1 (9 springs, truth 1.15e5 N*m), 5% noise, "
                                             "reference-point rotations, start 1.5 x truth"))
    runs = {}
    for sens in ("joint", "away"):
        meas = simulate(model, sens, noise=0.05, seed=seed, cases=5)
        r = identify(model, meas, initial=start(model, 1.5))
        runs[(sens, 5)] = (r, len(meas.rows))
    rows = []
    for i, n in enumerate(NAMES9):
        rj, ra = runs[("joint", 5)][0], runs[("away", 5)][0]
        rows.append([n, rj["values"][i] / 1e5, pct(std_of(rj)[i], CAR_TRUTH), PAPER_T4_JOINT[i],
                     PAPER_T4_JOINT_STD[i], ra["values"][i] / 1e5, pct(std_of(ra)[i], CAR_TRUTH),
                     PAPER_T4_AWAY[i], PAPER_T4_AWAY_STD[i]])
    rj, ra = runs[("joint", 5)][0], runs[("away", 5)][0]
    w.table("car_table4", "Table 4: car, 5 load cases, joint-only vs away sensors (ours vs paper)",
            ["parameter", "ours joint-only value (1e5)", "std % of actual", "paper value", "paper std %",
             "ours away value (1e5)", "std % of actual", "paper value", "paper std %"], rows,
            ["", ".4f", ".2f", ".4f", ".2f", ".4f", ".2f", ".4f", ".2f"],
            f"Truth 1.1500e5 N*m. Joint-only: {runs[('joint', 5)][1]} readings, chi2 {rj['chi2']:.1f} on "
            f"{rj['dof']} dof; away: {runs[('away', 5)][1]} readings, chi2 {ra['chi2']:.1f} on {ra['dof']} dof.")
    ncases = [5, 10] if fast else PAPER_T5_CASES
    for n in ncases:
        if ("away", n) not in runs:
            meas = simulate(model, "away", noise=0.05, seed=seed, cases=n)
            runs[("away", n)] = (identify(model, meas, initial=start(model, 1.5)), len(meas.rows))
    rows = []
    for i, name in enumerate(NAMES9):
        row = [name]
        for n in ncases:
            r = runs[("away", n)][0]
            row += [pct(std_of(r)[i], CAR_TRUTH), PAPER_T5[i][PAPER_T5_CASES.index(n)]]
        rows.append(row)
    header = ["parameter"] + [x for n in ncases for x in (f"ours {n} cases", f"paper {n}")]
    w.table("car_table5", "Table 5: car, away sensors, std % of actual vs number of load cases", header, rows,
            [""] + [".2f"] * (2 * len(ncases)),
            "Values of the same runs: " + "; ".join(
                f"{n} cases: " + ", ".join(f"{v / 1e5:.4f}" for v in runs[('away', n)][0]["values"])
                for n in ncases) + " (1e5 N*m).")
    std5 = {n: [pct(s, CAR_TRUTH) for s in std_of(runs[("away", n)][0])] for n in ncases}
    plt = w.plotter("car_table5")
    if plt is not None:
        fig, ax = plt.subplots(figsize=(7.5, 4.5))
        for i, name in enumerate(NAMES9):
            c = f"C{i}"
            ax.plot(ncases, [std5[n][i] for n in ncases], "o-", color=c, ms=4, label=name)
            ax.plot(PAPER_T5_CASES, PAPER_T5[i], "s:", color=c, ms=3, alpha=0.6)
        ax.set(xlabel="number of load cases", ylabel="std (% of actual)",
               title=f"Table 5 (ours solid, paper dotted): car, away sensors, seed {seed}")
        ax.set_xticks(PAPER_T5_CASES)
        ax.legend(fontsize=7, ncol=3)
        fig.tight_layout()
        w.figure(fig, "car_table5")
    w.finish()
    led = Ledger()
    cmd = command("car", out, seed, fast)
    for sens, vals, stds in (("joint", PAPER_T4_JOINT, PAPER_T4_JOINT_STD), ("away", PAPER_T4_AWAY, PAPER_T4_AWAY_STD)):
        r = runs[(sens, 5)][0]
        for i, name in enumerate(NAMES9):
            led.add(f"table4.{sens}.{name}", vals[i], r["values"][i] / 1e5, ours_std=std_of(r)[i] / 1e5,
                    unit="1e5 N*m", command=cmd, note="5 load cases; our own car (docs/car.md), truth 1.15")
            led.add(f"table4.{sens}_std_pct.{name}", stds[i], pct(std_of(r)[i], CAR_TRUTH), unit="% of actual",
                    command=cmd, note="5 load cases")
    for n in ncases:
        for i, name in enumerate(NAMES9):
            led.add(f"table5.std_pct.{n}.{name}", PAPER_T5[i][PAPER_T5_CASES.index(n)], std5[n][i],
                    unit="% of actual", command=cmd, note=f"away sensors, {n} load cases")
    return {"seed": seed, "cases": ncases, "ledger": led,
            "table4": {s: {"values": (runs[(s, 5)][0]["values"] / 1e5).tolist(),
                           "std_pct": [pct(x, CAR_TRUTH) for x in std_of(runs[(s, 5)][0])]}
                       for s in ("joint", "away")},
            "table5": std5, "files": w.files, "seconds": time.perf_counter() - t0}
