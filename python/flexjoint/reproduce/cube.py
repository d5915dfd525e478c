"""Cube (section VI-A): Table 2 (probabilistic vs deterministic) and Fig. 4 (convergence of the
combined schedule and of Newton alone, damped and as Eq. 11 writes it)."""

from __future__ import annotations

import math
import time

import numpy as np

from .. import frame
from ..identify import deterministic, identify
from ..simulate import simulate
from ._writer import Writer, command, meta, pct, start, std_of
from .ledger import Ledger
from .paper import CUBE_TRUTH, NAMES9, PAPER_FIG4, PAPER_T2_DET, PAPER_T2_PROB, PAPER_T2_STD

SETUP = ("the bundled cube (loads at both ends of the three branch members, section VI), joint J7 "
         "(9 springs, truth 1e4 N*m), joint sensors, sigma = 5% of each reading (section VI-A), "
         "reference-point rotations")
START = 1.5  # x truth; the paper states no start
STARTS = (1.5, 0.1, 10.0, 100.0)
SCHEDULES = (("combined", True), ("newton", True), ("combined", False), ("newton", False))


def _label(schedule: str, damped: bool) -> str:
    return f"{schedule}{'' if damped else ' undamped'}"


def _table2(model, seed: int, nc: int) -> dict:
    meas = simulate(model, "joint", noise=0.05, seed=seed, cases=nc)
    r = identify(model, meas, initial=start(model, START))
    d = deterministic(model, meas, initial=start(model, START))
    meas_abs = simulate(model, "joint", noise=0.05, seed=seed, cases=nc, reference=False)
    da = deterministic(model, meas_abs, initial=start(model, START))
    return {"prob": (r["values"] / CUBE_TRUTH).tolist(), "std": (std_of(r) / CUBE_TRUTH).tolist(),
            "std_pct": [pct(s, v) for s, v in zip(std_of(r), r["values"])],
            "det": (d["values"] / CUBE_TRUTH).tolist(), "det_abs": (da["values"] / CUBE_TRUTH).tolist(),
            "chi2": r["chi2"], "dof": r["dof"], "readings": len(meas.rows), "det_selected": d["selected"]}


def _write_table2(w: Writer, t2: dict) -> None:
    rows = []
    for i, n in enumerate(NAMES9):
        row = [n, PAPER_T2_DET[i], PAPER_T2_PROB[i], PAPER_T2_STD[i]]
        for nc in (20, 10):
            row += [t2[nc]["det"][i], t2[nc]["det_abs"][i], t2[nc]["prob"][i], t2[nc]["std_pct"][i]]
        rows.append(row)
    note = (f"Values in 1e4 N*m (truth 1.0000); std in % of the estimate. Both approaches start at {START} x "
            f"truth. 20 cases: {t2[20]['readings']} readings, chi2 {t2[20]['chi2']:.1f} on {t2[20]['dof']} dof; "
            f"10 cases: {t2[10]['readings']} readings, chi2 {t2[10]['chi2']:.1f} on {t2[10]['dof']} dof. The "
            "deterministic approach uses 9 readings (the most independent sensitivity rows, pivoted QR) of the "
            f"same pool: 20 cases {t2[20]['det_selected']}, 10 cases {t2[10]['det_selected']}. 'det. ref.' uses "
            "the reference-point readings of the probabilistic column; 'det. abs.' readings with every rotation "
            "measured absolutely (diagonal V_m, same seed).")
    w.table("cube_table2", "Table 2: cube, probabilistic vs deterministic (ours vs paper)",
            ["parameter", "paper det.", "paper prob.", "paper std %", "ours det. ref. (20 cases)",
             "ours det. abs. (20)", "ours prob. (20)", "ours std % (20)", "ours det. ref. (10 cases)",
             "ours det. abs. (10)", "ours prob. (10)", "ours std % (10)"], rows,
            ["", ".4f", ".4f", ".2f"] + [".4f", ".4f", ".4f", ".2f"] * 2, note)


def _summary(model, seeds, cases) -> dict:
    """RMS relative error of the 9 springs per run, deterministic vs probabilistic, over seeds."""
    def rms(v):
        return float(np.sqrt(np.mean((np.asarray(v) / CUBE_TRUTH - 1) ** 2)))

    out = {}
    for nc in cases:
        e = {"det": [], "det_abs": [], "prob": []}
        at_bound = {"det": 0, "det_abs": 0}
        for s in seeds:
            meas = simulate(model, "joint", noise=0.05, seed=s, cases=nc)
            meas_abs = simulate(model, "joint", noise=0.05, seed=s, cases=nc, reference=False)
            e["prob"].append(rms(identify(model, meas, initial=start(model, START))["values"]))
            for key, mm in (("det", meas), ("det_abs", meas_abs)):
                d = deterministic(model, mm, initial=start(model, START))
                e[key].append(rms(d["values"]))
                at_bound[key] += int(np.any(d["values"] < 0.01 * CUBE_TRUTH))
        out[nc] = {**e, "at_bound": at_bound}
    return out


def _write_summary(w: Writer, summ: dict, seeds) -> None:
    paper_det = float(np.sqrt(np.mean((np.array(PAPER_T2_DET) - 1) ** 2)))
    paper_prob = float(np.sqrt(np.mean((np.array(PAPER_T2_PROB) - 1) ** 2)))
    rows = [["paper (one run, cases not stated)", "deterministic", paper_det, math.nan, math.nan, ""],
            ["paper (one run, cases not stated)", "probabilistic", paper_prob, math.nan, math.nan, ""]]
    for nc, s in summ.items():
        for key, label in (("det", "deterministic, reference-point readings"),
                           ("det_abs", "deterministic, absolute rotations"),
                           ("prob", "probabilistic, reference-point readings")):
            rows.append([f"ours, {nc} cases, seeds {seeds[0]}-{seeds[-1]}", label, float(np.mean(s[key])),
                         float(np.median(s[key])), float(np.max(s[key])),
                         f"{s['at_bound'][key]}/{len(seeds)}" if key in s["at_bound"] else ""])
    w.table("cube_table2_summary", "Table 2 summary: RMS relative error of the 9 springs",
            ["run", "approach", "RMS error mean", "median", "max", "runs with a spring < 1% of truth"], rows,
            ["", "", ".3f", ".3f", ".3f", ""],
            "RMS over the 9 springs of (estimate / truth - 1), per run; then mean / median / max over runs.")


def _first_below(steps, tol=1e-3):
    return next((i + 1 for i, s in enumerate(steps) if s < tol), math.nan)


def _runs(model, meas, f: float) -> dict:
    """Every schedule from f x truth on one set of measurements."""
    chi0 = identify(model, meas, initial=start(model, f), max_iterations=0)["chi2"]
    out = {}
    for sch, damped in SCHEDULES:
        r = identify(model, meas, initial=start(model, f), schedule=sch, damped=damped)
        err = float(np.max(np.abs(r["values"] / CUBE_TRUTH - 1)))
        out[(sch, damped)] = {"objective": [chi0] + [h["objective"] for h in r["history"]],
                              "step": [h["max_relative_step"] for h in r["history"]],
                              "method": [h["method"] for h in r["history"]], "iterations": r["iterations"],
                              "converged": bool(r["converged"]) and err < 0.5, "max_error": err}
    return out


def _counts(model, seeds, starts) -> dict:
    counts = {(sch, d, f): {"iterations": [], "to_1e-3": [], "converged": 0}
              for f in starts for sch, d in SCHEDULES}
    for s in seeds:
        meas = simulate(model, "joint", noise=0.05, seed=s, cases=20)
        for f in starts:
            for (sch, d), h in _runs(model, meas, f).items():
                c = counts[(sch, d, f)]
                if h["converged"]:
                    c["converged"] += 1
                    c["iterations"].append(h["iterations"])
                    c["to_1e-3"].append(_first_below(h["step"]))
    return counts


def _write_counts(w: Writer, counts: dict, seeds) -> None:
    rows = []
    for (sch, d, f), c in counts.items():
        it, e3 = np.array(c["iterations"], float), np.array(c["to_1e-3"], float)
        ok = len(it) > 0
        rows.append([f, _label(sch, d), float(it.mean()) if ok else math.nan, float(np.nanmean(e3)) if ok else math.nan,
                     f"{c['converged']}/{len(seeds)}",
                     PAPER_FIG4[sch] if (f == START and not d) else math.nan])
    w.table("cube_fig4_iterations", f"Fig. 4: iterations over seeds {seeds[0]}-{seeds[-1]} (20 load cases)",
            ["start (x truth)", "schedule", "iterations (step < 1e-9)", "iterations to step < 1e-3",
             "converged to the truth", "paper"], rows, ["", "", ".2f", ".2f", "", ".0f"],
            "Means over the runs that converged to the truth (every spring within 50%). 'undamped' takes every "
            "full Gauss-Newton step of Eq. 11, as the paper writes it; the damped schedules halve a step that "
            "raises chi2 or leaves the positive springs. Combined = 3 fixed-point steps (Eqs. 6-10), then "
            "Newton; its count includes the 3 fixed-point steps. The paper states neither its start nor its "
            "tolerance; its 4 and 9 are set beside the undamped runs from 1.5 x truth.")


def _figure(w: Writer, hist: dict, seed: int) -> None:
    plt = w.plotter("cube_fig4")
    if plt is None:
        return
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.4), sharey=True)
    colors = {1.5: "tab:blue", 0.1: "tab:green", 10.0: "tab:orange", 100.0: "tab:red"}
    for (f, sch, d), h in hist.items():
        a = ax[0 if d else 1]
        a.semilogy(range(len(h["objective"])), h["objective"], "-" if sch == "combined" else ":", marker="o",
                   ms=2.5, color=colors[f], label=f"{sch}, start {f:g} x")
    for a, title in zip(ax, ("damped (halving)", "undamped (Eq. 11 as written)")):
        a.set(xlabel="iteration", title=title)
        a.legend(fontsize=6, ncol=2)
    ax[0].set_ylabel("chi2 (whitened objective)")
    fig.suptitle(f"Fig. 4 (ours): cube, 20 load cases, 5% noise, seed {seed}; solid combined, dotted Newton only")
    fig.tight_layout()
    w.figure(fig, "cube_fig4")


def cube(out: str, *, seed: int = 1, fast: bool = False) -> dict:
    """Table 2 and Fig. 4 on the bundled cube. ``fast``: 3 seeds, starts 1.5 and 100 only."""
    t0 = time.perf_counter()
    model = frame.example("cube")
    seeds = list(range(seed, seed + (3 if fast else 20)))
    w = Writer(out, "cube", meta("cube", out, seed, fast, SETUP))
    cmd = command("cube", out, seed, fast)
    t2 = {nc: _table2(model, seed, nc) for nc in (20, 10)}
    _write_table2(w, t2)
    summ = _summary(model, seeds, (20,) if fast else (20, 10))
    _write_summary(w, summ, seeds)
    meas = simulate(model, "joint", noise=0.05, seed=seed, cases=20)
    hist = {}
    for f in STARTS:
        for (sch, d), h in _runs(model, meas, f).items():
            hist[(f, sch, d)] = h
    rows = [[f, _label(sch, d), it, "start" if it == 0 else h["method"][it - 1], obj,
             math.nan if it == 0 else h["step"][it - 1]]
            for (f, sch, d), h in hist.items() for it, obj in enumerate(h["objective"])]
    w.table("cube_fig4_history", "Fig. 4 data: objective (chi2) and max relative step per iteration",
            ["start (x truth)", "schedule", "iteration", "method", "chi2", "max relative step"], rows,
            ["", "", "", "", ".4f", ".3e"], "20 load cases, seed of the table; iteration 0 is the start.")
    counts = _counts(model, seeds, (1.5, 100.0) if fast else STARTS)
    _write_counts(w, counts, seeds)
    _figure(w, hist, seed)
    w.finish()
    led = Ledger()
    t = t2[20]
    for i, n in enumerate(NAMES9):
        led.add(f"table2.prob.{n}", PAPER_T2_PROB[i], t["prob"][i], ours_std=t["std"][i], unit="1e4 N*m",
                command=cmd, note="20 load cases; truth 1")
        led.add(f"table2.std_pct.{n}", PAPER_T2_STD[i], t["std_pct"][i], unit="% of estimate", command=cmd,
                note="20 load cases")
        led.add(f"table2.det.{n}", PAPER_T2_DET[i], t["det"][i], unit="1e4 N*m", command=cmd,
                note="9 readings of the same 20 cases (pivoted QR)")
    for sch in ("combined", "newton"):
        c = counts[(sch, False, START)]
        led.add(f"fig4.iterations.{sch}", PAPER_FIG4[sch], float(np.mean(c["to_1e-3"])) if c["to_1e-3"] else None,
                unit="iterations", command=cmd,
                note=f"undamped Eq. 11 from {START} x truth (the paper states no start), mean over {len(seeds)} "
                     f"seeds to a 0.1% step ({float(np.mean(c['iterations'])) if c['iterations'] else math.nan:.2f} "
                     f"to the library's 1e-9 step); converged in {c['converged']}/{len(seeds)}")
    return {"seed": seed, "seeds": seeds, "table2": t2, "table2_summary": summ,
            "iterations": {f"{_label(s, d)}@{f}": c for (s, d, f), c in counts.items()},
            "ledger": led, "files": w.files, "seconds": time.perf_counter() - t0}
