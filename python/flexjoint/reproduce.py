"""Reproduce the paper's section VI (Tables 2, 4, 5, Figs. 4 and 6) and section VII (Table 6,
MDSE energies) on the bundled examples, our numbers beside the paper's.

One function per study, each writing Markdown and CSV tables and PNG plots into a directory and
returning its key numbers::

    cube(out)      Table 2 (probabilistic vs deterministic) and Fig. 4 (convergence)
    bias(out)      Fig. 6 (k_z31 against the number of load cases, force bias 0.9 vs none)
    car(out)       Tables 4 and 5 (car, joint-only vs away sensors, 5..20 load cases)
    coupling(out)  Table 6 / MDSE energies, coupled truth on the cube, assembly-level energies

The command line is ``flexjoint reproduce cube|car|bias|coupling --out DIR [--seed S] [--fast]``.
``fast`` runs a reduced version (fewer seeds and load-case counts) for the test suite.
Energies: the paper prints F^T K^-1 F for the unit MDSE load, twice Eq. 12b's 1/2 F^T K^-1 F;
both are written."""

from __future__ import annotations

import csv
import io
import json
import math
import os
import time

import numpy as np

from . import _core, frame
from ._files import atomic_write, write_json
from .compare import assembly_level, joint_level, loaded_dofs, with_joint_model
from .errors import IdentifiabilityError
from .identify import deterministic, identify
from .simulate import Measurements, simulate

__all__ = ["STUDIES", "bias", "car", "coupling", "cube", "main", "run"]

# ---------------------------------------------------------------------------------------------
# The paper's numbers (as printed).

CUBE_TRUTH = 1.0e4  # N*m, every spring of J7
CAR_TRUTH = 1.15e5  # N*m, every spring of J1
NAMES9 = ["kx12", "ky12", "kz12", "kx23", "ky23", "kz23", "kx31", "ky31", "kz31"]

# Table 2 (cube; values in 1e4 N*m, std in % of the estimate)
PAPER_T2_DET = [1.2562, 0.9663, 0.9775, 0.9726, 1.3021, 1.1297, 0.9514, 0.9370, 0.9662]
PAPER_T2_PROB = [1.0097, 1.0112, 1.0147, 0.9982, 1.0076, 0.9978, 0.9937, 0.9945, 1.0184]
PAPER_T2_STD = [0.67, 0.60, 0.48, 1.22, 0.99, 0.61, 1.02, 0.41, 0.79]
PAPER_FIG4 = {"combined": 4, "newton": 9}  # iterations to convergence (text of section VI-A)

# Table 4 (car, 5 load cases; values in 1e5 N*m, std in % of the actual value)
PAPER_T4_JOINT = [1.0644, 1.1628, 1.1423, 1.2184, 1.1663, 1.1553, 1.2624, 1.1426, 1.1423]
PAPER_T4_JOINT_STD = [2.50, 2.77, 3.69, 3.99, 3.16, 2.27, 6.42, 1.47, 4.28]
PAPER_T4_AWAY = [1.1892, 1.1712, 1.1782, 1.1596, 1.1783, 1.1365, 1.1198, 1.1407, 1.1876]
PAPER_T4_AWAY_STD = [2.09, 2.42, 3.82, 3.33, 2.81, 2.07, 5.30, 1.30, 3.94]
# Table 5 (car, away sensors; std in % of the actual value) for 5, 8, 10, 15, 20 load cases
PAPER_T5_CASES = [5, 8, 10, 15, 20]
PAPER_T5 = [
    [2.09, 1.61, 1.28, 0.61, 0.47],
    [2.42, 1.94, 1.58, 0.88, 0.56],
    [3.82, 2.97, 2.17, 1.13, 0.68],
    [3.33, 2.33, 1.85, 1.08, 0.64],
    [2.81, 1.98, 1.43, 0.92, 0.55],
    [2.07, 1.57, 1.23, 0.54, 0.41],
    [5.30, 3.79, 2.33, 2.00, 1.23],
    [1.30, 0.88, 0.63, 0.51, 0.37],
    [3.94, 3.12, 1.79, 1.45, 1.07],
]

# Table 6 as printed (N*m), upper triangle row-major k11..k66 of the reduced 6x6 joint matrix
# (branch 3 clamped).
EXACT = [0.6098e7, -0.7255e6, -0.7805e5, 0.2627e5, -0.1502e6, 0.2830e7, 0.6098e7, 0.7805e5, -0.2551e5,
         0.1374e5, -0.1502e6, 0.3122e6, -0.1530e4, -0.2551e5, 0.2627e5, 0.3122e6, 0.7805e5, 0.7805e5,
         0.6098e7, -0.7255e6, 0.6098e7]
COUPLED = [0.6093e7, -0.7237e6, -0.7896e5, 0.3134e5, -0.1431e6, 0.2812e7, 0.6240e7, 0.7428e5, -0.4054e5,
           0.7228e5, -0.1295e6, 0.3108e6, -0.9172e3, -0.2547e5, 0.1992e5, 0.3009e6, 0.8608e5, 0.7609e5,
           0.6006e7, -0.6980e6, 0.6032e7]
UNCOUPLED = [0.166e7, 0, 0, -0.4847e6, 0, 0, 0.3281e7, 0, 0, -0.7254e6, 0, 0.4401e6, 0, 0, -0.1941e6,
             0.1328e7, 0, 0, 0.2553e7, 0, 0.2063e7]
# Section VII energies as printed (N*m): joint level (MDSE of the two estimated models) and
# assembly level (cube with the coupled / uncoupled / infinitely flexible joint).
PAPER_JOINT_E = {"complex": 0.3358e-5, "simple": 0.0808e-5}
PAPER_ASSEMBLY_E = {"complex": 0.6154e-4, "simple": 0.5928e-4, "flexible": 0.6743e-4}

# ---------------------------------------------------------------------------------------------
# Output helpers.


def _fmt(v, spec: str) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "—"
    if isinstance(v, str):
        return v
    return format(v, spec) if spec else str(v)


def _csv_cell(v):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    if isinstance(v, (float, np.floating)):
        return f"{float(v):.8g}"
    return str(v)


class _Writer:
    """Collects the tables of one study: TABLE.md / TABLE.csv per table and STUDY.md with all."""

    def __init__(self, out: str, study: str, meta: str):
        os.makedirs(out, exist_ok=True)
        self.out, self.study, self.meta = out, study, meta
        self.sections: list[str] = []
        self.files: list[str] = []

    def table(self, name, title, header, rows, fmt=None, note: str | None = None) -> None:
        fmt = fmt or [""] * len(header)
        md = [f"### {title}", "", self.meta, ""]
        if note:
            md += [note, ""]
        md += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        for r in rows:
            md.append("| " + " | ".join(_fmt(v, f) for v, f in zip(r, fmt)) + " |")
        text = "\n".join(md) + "\n"
        path = os.path.join(self.out, f"{name}.md")
        atomic_write(path, text)
        cpath = os.path.join(self.out, f"{name}.csv")
        buf = io.StringIO(newline="")
        buf.write(f"# {title}\n# {self.meta}\n")
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(header)
        for r in rows:
            w.writerow([_csv_cell(v) for v in r])
        atomic_write(cpath, buf.getvalue())
        self.sections.append(text)
        self.files += [path, cpath]

    def text(self, text: str) -> None:
        self.sections.append(text.rstrip() + "\n")

    def figure(self, fig, name: str) -> str:
        path = os.path.join(self.out, f"{name}.png")
        png = io.BytesIO()
        fig.savefig(png, format="png", dpi=130, bbox_inches="tight")
        atomic_write(path, png.getvalue())
        import matplotlib.pyplot as plt

        plt.close(fig)
        self.files.append(path)
        self.sections.append(f"![{name}]({name}.png)\n")
        return path

    def finish(self) -> str:
        path = os.path.join(self.out, f"{self.study}.md")
        atomic_write(path, f"# flexjoint reproduce {self.study}\n\n" + "\n".join(self.sections))
        self.files.append(path)
        return path


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _command(study: str, out: str, seed: int, fast: bool) -> str:
    return f"flexjoint reproduce {study} --out {out} --seed {seed}" + (" --fast" if fast else "")


def _meta(study, out, seed, fast, extra="") -> str:
    return (f"Seed {seed}; command: `{_command(study, out, seed, fast)}`; flexjoint {_core.__version__}"
            + (f"; {extra}" if extra else "") + ".")


def _start(model, factor):
    return [factor * k for k in model.nominal_parameters()]


def _pct(std, value):
    return 100.0 * float(std) / abs(float(value))


# ---------------------------------------------------------------------------------------------
# Cube: Table 2 and Fig. 4.


def cube(out: str, *, seed: int = 1, fast: bool = False) -> dict:
    """Table 2 (probabilistic vs deterministic, 20 and 10 load cases) and Fig. 4 (objective and
    step per iteration, combined vs Newton only, from 1.5x, 3x and 0.3x the truth; iteration
    counts over 20 seeds; ``fast``: 3 seeds, counts from 1.5x only, summary for 20 cases only). 5% noise, reference-point rotations."""
    t0 = time.perf_counter()
    model = frame.example("cube")
    n_seeds = 3 if fast else 20
    summary_cases = (20,) if fast else (20, 10)
    seeds = list(range(seed, seed + n_seeds))
    w = _Writer(out, "cube", _meta("cube", out, seed, fast,
                                              "cube, joint J7 (9 springs, truth 1e4 N*m), joint sensors, "
                                              "5% noise, reference-point rotations"))
    start = 1.5
    res = {"seed": seed, "seeds": seeds}

    # --- Table 2
    t2 = {}
    for nc in (20, 10):
        meas = simulate(model, "joint", noise=0.05, seed=seed, cases=nc)
        r = identify(model, meas, initial=_start(model, start))
        d = deterministic(model, meas, initial=_start(model, start))
        meas_abs = simulate(model, "joint", noise=0.05, seed=seed, cases=nc, reference=False)
        da = deterministic(model, meas_abs, initial=_start(model, start))
        t2[nc] = {"prob": (r["values"] / CUBE_TRUTH).tolist(),
                  "std_pct": [_pct(s, v) for s, v in zip(r["std"], r["values"])],
                  "det": (d["values"] / CUBE_TRUTH).tolist(), "det_abs": (da["values"] / CUBE_TRUTH).tolist(),
                  "chi2": r["chi2"], "dof": r["dof"],
                  "readings": len(meas.rows), "det_selected": d["selected"]}
    rows = []
    for i, n in enumerate(NAMES9):
        row = [n, PAPER_T2_DET[i], PAPER_T2_PROB[i], PAPER_T2_STD[i]]
        for nc in (20, 10):
            row += [t2[nc]["det"][i], t2[nc]["det_abs"][i], t2[nc]["prob"][i], t2[nc]["std_pct"][i]]
        rows.append(row)
    note = (f"Values in 1e4 N*m (truth 1.0000); std in % of the estimate. Probabilistic and deterministic "
            f"both start at {start} x truth. 20 cases: {t2[20]['readings']} readings, chi2 "
            f"{t2[20]['chi2']:.1f} on {t2[20]['dof']} dof; 10 cases: {t2[10]['readings']} readings, chi2 "
            f"{t2[10]['chi2']:.1f} on {t2[10]['dof']} dof. The deterministic approach uses 9 readings "
            f"(the most independent sensitivity rows, pivoted QR) out of the same pool: "
            f"20 cases {t2[20]['det_selected']}, 10 cases {t2[10]['det_selected']}. 'det. ref.' uses the "
            f"same reference-point readings as the probabilistic column; 'det. abs.' uses readings with every "
            f"rotation measured absolutely (diagonal V_m, same seed).")
    w.table("cube_table2", "Table 2: cube, probabilistic vs deterministic (ours vs paper)",
            ["parameter", "paper det.", "paper prob.", "paper std %", "ours det. ref. (20 cases)",
             "ours det. abs. (20)", "ours prob. (20)", "ours std % (20)", "ours det. ref. (10 cases)",
             "ours det. abs. (10)", "ours prob. (10)", "ours std % (10)"], rows,
            ["", ".4f", ".4f", ".2f"] + [".4f", ".4f", ".4f", ".2f"] * 2, note)
    res["table2"] = t2

    # --- Table 2 over seeds: RMS relative error, deterministic vs probabilistic
    summ = {}
    for nc in summary_cases:
        e = {"det": [], "det_abs": [], "prob": []}
        at_bound = {"det": 0, "det_abs": 0}

        def rms(v):
            return float(np.sqrt(np.mean((np.asarray(v) / CUBE_TRUTH - 1) ** 2)))

        for s in seeds:
            meas = simulate(model, "joint", noise=0.05, seed=s, cases=nc)
            meas_abs = simulate(model, "joint", noise=0.05, seed=s, cases=nc, reference=False)
            r = identify(model, meas, initial=_start(model, start))
            e["prob"].append(rms(r["values"]))
            for key, mm in (("det", meas), ("det_abs", meas_abs)):
                d = deterministic(model, mm, initial=_start(model, start))
                e[key].append(rms(d["values"]))
                at_bound[key] += int(np.any(d["values"] < 0.01 * CUBE_TRUTH))
        summ[nc] = {**e, "at_bound": at_bound}
    paper_det = float(np.sqrt(np.mean((np.array(PAPER_T2_DET) - 1) ** 2)))
    paper_prob = float(np.sqrt(np.mean((np.array(PAPER_T2_PROB) - 1) ** 2)))
    rows = [["paper (one run, cases not stated)", "deterministic", paper_det, math.nan, math.nan, ""],
            ["paper (one run, cases not stated)", "probabilistic", paper_prob, math.nan, math.nan, ""]]
    for nc in summary_cases:
        s = summ[nc]
        for key, label in (("det", "deterministic, reference-point readings"),
                           ("det_abs", "deterministic, absolute rotations"),
                           ("prob", "probabilistic, reference-point readings")):
            rows.append([f"ours, {nc} cases, seeds {seeds[0]}-{seeds[-1]}", label, float(np.mean(s[key])),
                         float(np.median(s[key])), float(np.max(s[key])),
                         f"{s['at_bound'][key]}/{len(seeds)}" if key in s["at_bound"] else ""])
    w.table("cube_table2_summary", "Table 2 summary: RMS relative error of the 9 springs",
            ["run", "approach", "RMS error mean", "median", "max", "runs with a spring < 1% of truth"], rows,
            ["", "", ".3f", ".3f", ".3f", ""],
            "RMS over the 9 springs of (estimate / truth - 1), per run; then mean / median / max over runs. "
            "A deterministic spring near 0 means the exact root of the 9x9 system has a non-positive spring "
            "and the damped Newton stopped at the positivity boundary.")
    res["table2_summary"] = summ

    # --- Fig. 4: convergence histories from the same start, seed `seed`, 20 cases
    meas = simulate(model, "joint", noise=0.05, seed=seed, cases=20)
    starts = [1.5, 3.0, 0.3]
    count_starts = [1.5] if fast else starts
    hist = {}
    for f in starts:
        chi0 = identify(model, meas, initial=_start(model, f), max_iterations=0)["chi2"]
        for sch in ("combined", "newton"):
            r = identify(model, meas, initial=_start(model, f), schedule=sch)
            hist[(sch, f)] = {"objective": [chi0] + [h["objective"] for h in r["history"]],
                              "step": [h["max_relative_step"] for h in r["history"]],
                              "method": [h["method"] for h in r["history"]],
                              "iterations": r["iterations"], "converged": r["converged"]}
    rows = []
    for (sch, f), h in hist.items():
        for it, obj in enumerate(h["objective"]):
            rows.append([f, sch, it, "start" if it == 0 else h["method"][it - 1], obj,
                         math.nan if it == 0 else h["step"][it - 1]])
    w.table("cube_fig4_history", "Fig. 4 data: objective (chi2) and max relative step per iteration",
            ["start (x truth)", "schedule", "iteration", "method", "chi2", "max relative step"], rows,
            ["", "", "", "", ".4f", ".3e"],
            "20 load cases; iteration 0 is the start. Stopping rule (the library's default): max relative "
            "step < 1e-9 or relative change of chi2 < 1e-14. "
            "Combined = 3 fixed-point steps, then Newton (Gauss-Newton).")

    # --- iteration counts over seeds
    def eng(h, tol=1e-3):
        return next((i + 1 for i, s in enumerate(h) if s < tol), math.nan)

    counts = {}
    for f in count_starts:
        for sch in ("combined", "newton"):
            counts[(sch, f)] = {"iterations": [], "to_1e-3": [], "converged": 0}
    for s in seeds:
        m = simulate(model, "joint", noise=0.05, seed=s, cases=20)
        for f in count_starts:
            for sch in ("combined", "newton"):
                r = identify(model, m, initial=_start(model, f), schedule=sch)
                c = counts[(sch, f)]
                c["iterations"].append(r["iterations"])
                c["to_1e-3"].append(eng([h["max_relative_step"] for h in r["history"]]))
                c["converged"] += int(r["converged"])
    rows = []
    for (sch, f), c in counts.items():
        it, e3 = np.array(c["iterations"], float), np.array(c["to_1e-3"], float)
        rows.append([f, sch, float(it.mean()), int(it.min()), int(it.max()), float(np.nanmean(e3)),
                     int(np.nanmin(e3)), int(np.nanmax(e3)), f"{c['converged']}/{len(seeds)}",
                     PAPER_FIG4[sch] if f == 1.5 else math.nan])
    w.table("cube_fig4_iterations", f"Fig. 4: iterations over seeds {seeds[0]}-{seeds[-1]} (20 load cases)",
            ["start (x truth)", "schedule", "iterations mean", "min", "max", "to step < 1e-3: mean", "min",
             "max", "converged", "paper (start not stated)"], rows,
            ["", "", ".2f", "", "", ".2f", "", "", "", ".0f"],
            "'iterations' uses the library's stopping rule (max relative step < 1e-9 or relative chi2 "
            "change < 1e-14); 'to step < 1e-3' is the first "
            "iteration whose step is below 0.1% (an engineering tolerance).")
    res["fig4"] = {f"{sch}@{f}": {"objective": h["objective"], "step": h["step"], "iterations": h["iterations"]}
                   for (sch, f), h in hist.items()}
    res["iterations"] = {f"{sch}@{f}": c for (sch, f), c in counts.items()}

    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    colors = {"combined": "tab:blue", "newton": "tab:red"}
    styles = {1.5: "-", 3.0: "--", 0.3: ":"}
    for (sch, f), h in hist.items():
        lab = f"{'fixed-point x3 + Newton' if sch == 'combined' else 'Newton only'}, start {f} x truth"
        ax[0].semilogy(range(len(h["objective"])), h["objective"], styles[f], marker="o", ms=3,
                       color=colors[sch], label=lab)
        ax[1].semilogy(range(1, len(h["step"]) + 1), np.maximum(h["step"], 1e-16), styles[f], marker="o",
                       ms=3, color=colors[sch], label=lab)
    ax[0].axhline(t2[20]["dof"], color="0.6", lw=0.8)
    ax[0].set(xlabel="iteration", ylabel="objective chi2 (whitened)", title="objective vs iteration")
    ax[1].axhline(1e-9, color="0.6", lw=0.8)
    ax[1].set(xlabel="iteration", ylabel="max relative step", title="max relative parameter step")
    ax[0].legend(fontsize=7)
    fig.suptitle(f"Fig. 4 (ours): cube, 20 load cases, 5% noise, seed {seed}")
    fig.tight_layout()
    w.figure(fig, "cube_fig4")
    w.finish()
    res["files"] = w.files
    res["seconds"] = time.perf_counter() - t0
    return res


# ---------------------------------------------------------------------------------------------
# Bias: Fig. 6.


def bias(out: str, *, seed: int = 1, fast: bool = False) -> dict:
    """Fig. 6: the k_z31 estimate with its 95% interval against the number of load cases (the
    first N of the 20), true loads = nominal x 0.9 vs unbiased. Cases the estimator cannot
    identify (IdentifiabilityError) are recorded as missing."""
    t0 = time.perf_counter()
    model = frame.example("cube")
    ns = [1, 2, 5, 10, 15, 20] if fast else list(range(1, 21))
    biases = (1.0, 0.9)
    w = _Writer(out, "bias", _meta("bias", out, seed, fast,
                                              "cube, joint sensors, 5% noise, reference-point rotations, "
                                              "start 1.5 x truth, the first N load cases"))
    j = NAMES9.index("kz31")
    data = {b: {"n": [], "value": [], "std": [], "error": []} for b in biases}
    for b in biases:
        for n in ns:
            meas = simulate(model, "joint", noise=0.05, seed=seed, bias=b, cases=n)
            d = data[b]
            d["n"].append(n)
            try:
                r = identify(model, meas, initial=_start(model, 1.5))
                d["value"].append(float(r["values"][j]))
                d["std"].append(float(r["std"][j]))
                d["error"].append("")
            except IdentifiabilityError as e:
                d["value"].append(math.nan)
                d["std"].append(math.nan)
                d["error"].append(f"IdentifiabilityError: {str(e)[:90]}")
    rows = []
    for i, n in enumerate(ns):
        row = [n]
        for b in biases:
            v, s = data[b]["value"][i], data[b]["std"][i]
            row += [v / CUBE_TRUTH, _pct(s, v) if not math.isnan(v) else math.nan,
                    (v - 1.96 * s) / CUBE_TRUTH, (v + 1.96 * s) / CUBE_TRUTH]
        row.append("; ".join(f"bias {b}: {data[b]['error'][i]}" for b in biases if data[b]["error"][i]) or "ok")
        rows.append(row)
    missing = [n for i, n in enumerate(ns) if any(data[b]["error"][i] for b in biases)]
    w.table("bias_fig6", "Fig. 6 data: k_z31 vs number of load cases, bias 0.9 vs none",
            ["cases", "unbiased k_z31 (1e4)", "std %", "95% lo", "95% hi", "bias 0.9 k_z31 (1e4)", "std %",
             "95% lo", "95% hi", "status"], rows,
            ["", ".4f", ".2f", ".4f", ".4f", ".4f", ".2f", ".4f", ".4f", ""],
            "Truth 1.0000e4 N*m. 95% interval = estimate +/- 1.96 std. Missing (—): the estimator raised "
            f"IdentifiabilityError (too few readings to determine all 9 springs), at {missing or 'none'} "
            "case(s).")
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    for b, color, dx in ((1.0, "tab:blue", -0.12), (0.9, "tab:red", 0.12)):
        d = data[b]
        n = np.array(d["n"], float)
        v, s = np.array(d["value"]) / CUBE_TRUTH, np.array(d["std"]) / CUBE_TRUTH
        ok = ~np.isnan(v)
        ax.errorbar(n[ok] + dx, v[ok], yerr=1.96 * s[ok], fmt="o-", ms=4, capsize=3, color=color,
                    label="no bias" if b == 1.0 else "force bias 0.9")
    if missing:
        ax.plot(missing, [0.45] * len(missing), "kx", ms=8, label="not identifiable (missing)")
    ax.axhline(1.0, color="0.4", lw=0.8, ls="--")
    ax.set_ylim(0.4, 2.0)
    ax.set(xlabel="number of load cases", ylabel="k_z31 / 1e4 N*m (95% interval)",
           title=f"Fig. 6 (ours): k_z31, cube, 5% noise, seed {seed}")
    ax.set_xticks(ns)
    ax.legend(fontsize=8)
    fig.tight_layout()
    w.figure(fig, "bias_fig6")
    w.finish()
    res = {"seed": seed, "cases": ns, "missing": missing,
           "data": {str(b): {k: v for k, v in d.items()} for b, d in data.items()},
           "files": w.files, "seconds": time.perf_counter() - t0}
    return res


# ---------------------------------------------------------------------------------------------
# Car: Tables 4 and 5.


def car(out: str, *, seed: int = 1, fast: bool = False) -> dict:
    """Table 4 (5 load cases, joint-only vs away sensors) and Table 5 (away sensors, 5, 8, 10, 15,
    20 load cases; 5 and 10 in ``fast`` mode), std in % of the actual 1.15e5 N*m."""
    t0 = time.perf_counter()
    model = frame.example("car")
    w = _Writer(out, "car", _meta("car", out, seed, fast,
                                             "car, joint J1 (9 springs, truth 1.15e5 N*m), 5% noise, "
                                             "reference-point rotations, start 1.5 x truth"))
    runs = {}
    for sens in ("joint", "away"):
        meas = simulate(model, sens, noise=0.05, seed=seed, cases=5)
        r = identify(model, meas, initial=_start(model, 1.5))
        runs[(sens, 5)] = (r, len(meas.rows))
    rows = []
    for i, n in enumerate(NAMES9):
        rj, ra = runs[("joint", 5)][0], runs[("away", 5)][0]
        rows.append([n, rj["values"][i] / 1e5, _pct(rj["std"][i], CAR_TRUTH), PAPER_T4_JOINT[i],
                     PAPER_T4_JOINT_STD[i], ra["values"][i] / 1e5, _pct(ra["std"][i], CAR_TRUTH),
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
            runs[("away", n)] = (identify(model, meas, initial=_start(model, 1.5)), len(meas.rows))
    rows = []
    for i, name in enumerate(NAMES9):
        row = [name]
        for n in ncases:
            r = runs[("away", n)][0]
            row += [_pct(r["std"][i], CAR_TRUTH), PAPER_T5[i][PAPER_T5_CASES.index(n)]]
        rows.append(row)
    header = ["parameter"] + [x for n in ncases for x in (f"ours {n} cases", f"paper {n}")]
    w.table("car_table5", "Table 5: car, away sensors, std % of actual vs number of load cases", header, rows,
            [""] + [".2f"] * (2 * len(ncases)),
            "Values of the same runs: " + "; ".join(
                f"{n} cases: " + ", ".join(f"{v / 1e5:.4f}" for v in runs[('away', n)][0]["values"])
                for n in ncases) + " (1e5 N*m).")
    std5 = {n: [_pct(s, CAR_TRUTH) for s in runs[("away", n)][0]["std"]] for n in ncases}
    plt = _plt()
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
    return {"seed": seed, "cases": ncases,
            "table4": {s: {"values": (runs[(s, 5)][0]["values"] / 1e5).tolist(),
                           "std_pct": [_pct(x, CAR_TRUTH) for x in runs[(s, 5)][0]["std"]]}
                       for s in ("joint", "away")},
            "table5": std5, "files": w.files, "seconds": time.perf_counter() - t0}


# ---------------------------------------------------------------------------------------------
# Coupling: section VII.


def _doc(kind: str, values) -> dict:
    """A RESULT.json-shaped document of the cube's 3-branch joint J7 (values by name)."""
    names = _core.parameter_names(kind, 3)
    return {"joints": {"J7": {"model": kind, "parameters": {n: {"value": float(v)} for n, v in zip(names, values)}}}}


def _exact_measurements(meas: Measurements) -> Measurements:
    """The same readings with their exact values (no noise), the same V_m."""
    rows = [r[:4] + (float(e),) + r[5:] for r, e in zip(meas.rows, meas.exact)]
    return Measurements(rows, meas.V_m, meas.exact)


def _relative_rotations(model) -> tuple[float, float, float]:
    """Median, 10th and 90th percentile of |theta_a - theta_b| / max(|theta_a|, |theta_b|) over the
    joint's branch pairs, rotation planes and load cases (exact responses)."""
    U = model.solve()["displacements"]
    node = json.loads(model.info_json())["joints"][0]["node"]
    branches = json.loads(model.info_json())["joints"][0]["branches"]
    r = []
    for d in ("rx", "ry", "rz"):
        th = [U[model.dof_index(node, d, b)] for b in branches]
        for a in range(len(th)):
            for b in range(a + 1, len(th)):
                r.append(np.abs(th[a] - th[b]) / np.maximum(np.abs(th[a]), np.abs(th[b])))
    r = np.concatenate(r)
    return float(np.median(r)), float(np.percentile(r, 10)), float(np.percentile(r, 90))


def coupling(out: str, *, seed: int = 1, fast: bool = False) -> dict:
    """Section VII: MDSE on the Table 6 matrices as printed; the cube with Table 6's "Exact"
    matrix as its true coupled joint, 20 load cases, 5% noise: coupled identification (and its
    Cramer-Rao std from exact data), uncoupled identification, assembly-level MDSE energies.
    ``fast``: joint sensors only."""
    sensor_sets = ("joint",) if fast else ("joint", "away")
    t0 = time.perf_counter()
    w = _Writer(out, "coupling", _meta("coupling", out, seed, fast,
                                                  "cube with the Table 6 'Exact' coupled joint, 20 load "
                                                  "cases, 5% noise, reference-point rotations"))
    res: dict = {"seed": seed}

    # --- joint level, Table 6 as printed
    pairs = [("paper's estimated coupled vs estimated uncoupled (the paper's comparison)", COUPLED, UNCOUPLED),
             ("Table 6 exact vs estimated uncoupled", EXACT, UNCOUPLED)]
    rows, jl = [], []
    for label, a, b in pairs:
        m = joint_level(_doc("coupled", a), _doc("coupled", b), 3)
        jl.append(m)
        f = np.array(m["load"])
        rows.append([label, m["dominant"], float(f[np.argmax(abs(f))]), m["eigenvalue"], m["energy_complex"],
                     m["energy_complex_paper"], PAPER_JOINT_E["complex"], m["energy_simple"],
                     m["energy_simple_paper"], PAPER_JOINT_E["simple"], 100 * m["relative_difference"], 76.0])
    w.table("coupling_joint", "Table 6 / joint-level MDSE (branch 3 clamped), matrices as printed",
            ["comparison", "dominant DOF", "largest load component", "eigenvalue (1/(N*m))",
             "E complex = 1/2 F^T K^-1 F", "2E complex", "paper complex", "E simple", "2E simple",
             "paper simple", "difference %", "paper %"], rows,
            ["", "", ".4f", ".4e", ".4e", ".4e", ".4e", ".4e", ".4e", ".4e", ".1f", ".0f"],
            "Unit MDSE load F (|F| = 1 N*m). The paper's printed energies equal F^T K^-1 F = 2E, twice "
            "Eq. 12b's 1/2 F^T K^-1 F; the paper's 'theta_x2 (k44)' is our theta_x2.")
    res["joint"] = [{k: m[k] for k in ("dominant", "eigenvalue", "energy_complex", "energy_simple",
                                       "energy_complex_paper", "energy_simple_paper", "relative_difference")}
                    for m in jl]

    # --- the cube with the exact coupled joint
    cube_c = with_joint_model(frame.example("cube"), "coupled", [EXACT])
    cube_u = with_joint_model(cube_c, "uncoupled")
    cnames = cube_c.joint_parameter_names(0)
    k_ex = np.array(EXACT)
    ei = 4 * 200e9 * 1.333e-8 / 0.2
    relrot = {name: _relative_rotations(m) for name, m in (("coupled", cube_c), ("cube", frame.example("cube")))}
    meas = {s: simulate(cube_c, s, noise=0.05, seed=seed, cases=20) for s in sensor_sets}
    crlb, attempts = {}, []
    for s in sensor_sets:
        r = identify(cube_c, _exact_measurements(meas[s]), initial=[k_ex])
        crlb[s] = [_pct(sd, v) for sd, v in zip(r["std"], k_ex)]
        for f in (1.0, 1.5):
            try:
                r = identify(cube_c, meas[s], initial=[f * k_ex])
                ratio = r["values"] / k_ex
                attempts.append([s, f, "converged" if r["converged"] else "not converged", r["iterations"],
                                 f"estimate/exact in [{ratio.min():.2f}, {ratio.max():.2f}]"])
            except IdentifiabilityError as e:
                attempts.append([s, f, "IdentifiabilityError", math.nan, str(e)[:160]])
    rows = [[n, v] + [crlb[s][i] for s in sensor_sets] for i, (n, v) in enumerate(zip(cnames, EXACT))]
    w.table("coupling_crlb", "Coupled joint on the cube: Cramer-Rao std of the 21 parameters",
            ["parameter", "exact (Table 6, N*m)"] + [f"CRLB std % ({s} sensors)" for s in sensor_sets],
            rows, ["", ".4e"] + [".1f"] * len(sensor_sets),
            "From identifying on exact (noise-free) readings with the simulated 5% V_m, started at the truth: "
            "the covariance (Eq. 10) at the truth, i.e. the best any unbiased estimator can do with 20 load "
            f"cases. Members' 4EI/L = {ei:.3g} N*m; the Table 6 matrix has diagonal 3.1e5..6.1e6 N*m "
            "(6x..115x stiffer). The relative rotation of two branches, |theta_a - theta_b| / "
            "max(|theta_a|, |theta_b|) over the 20 load cases, 3 planes and 3 pairs, has median "
            f"{100 * relrot['coupled'][0]:.2f}% (10-90%: {100 * relrot['coupled'][1]:.2f}-"
            f"{100 * relrot['coupled'][2]:.1f}%) here, against {100 * relrot['cube'][0]:.0f}% on the "
            "1e4 N*m cube of Table 2: the joint's deformation is buried in 5% noise.")
    w.table("coupling_attempts", "Coupled identification from the noisy readings",
            ["sensors", "start (x exact)", "outcome", "iterations", "detail"], attempts,
            ["", ".1f", "", ".0f", ""])
    res["crlb"] = crlb
    res["relative_rotation"] = relrot
    res["attempts"] = attempts

    # --- the uncoupled model from the same measurements
    unc_rows, unc = [], {}
    paper_unc = _core.convert_parameters("coupled", 3, np.array(UNCOUPLED, float), "uncoupled")
    lsq = cube_u.nominal_parameters()[0]
    for s in sensor_sets:
        for label, mm in ((f"noise-free fit ({s} sensors)", _exact_measurements(meas[s])),
                          (f"5% noise ({s} sensors)", meas[s])):
            unc[label] = identify(cube_u, mm, initial=[lsq])
            unc_rows.append(label)
    rows = []
    for i, n in enumerate(NAMES9):
        row = [n, lsq[i], paper_unc[i]]
        for label in unc_rows:
            r = unc[label]
            row += [r["values"][i], _pct(r["std"][i], r["values"][i])]
        rows.append(row)
    header = ["spring", "start: LSQ fit of exact K (N*m)", "paper's Table 6 uncoupled (N*m)"]
    for label in unc_rows:
        header += [f"{label}", "std %"]
    w.table("coupling_uncoupled", "Uncoupled model identified from the coupled cube's readings", header, rows,
            ["", ".4e", ".4e"] + [".4e", ".1f"] * len(unc_rows),
            "Start: the least-squares uncoupled fit of the exact reduced matrix (with_joint_model). chi2: "
            + "; ".join(f"{label} {unc[label]['chi2']:.2f} on {unc[label]['dof']} dof" for label in unc_rows)
            + ". The noise-free chi2 is the misfit caused by ignoring the coupling alone; compare with the "
            "~dof expected from 5% noise. A std of ~1e12% marks a spring that ended at the positivity "
            "boundary (a constrained optimum, where Eq. 10 does not apply).")
    res["uncoupled_chi2"] = {label: (float(unc[label]["chi2"]), int(unc[label]["dof"])) for label in unc_rows}

    # --- assembly level
    dofs = loaded_dofs(cube_c)
    labels = cube_c.dof_labels()
    nodes = sorted({labels[g][0] for g in dofs}, key=[labels[g][0] for g in dofs].index)
    cands = [("paper's Table 6 uncoupled", paper_unc)] + [(f"ours: {label}", unc[label]["values"])
                                                         for label in unc_rows]
    rows, asm = [], []
    for label, k in cands:
        a = assembly_level(cube_c, _doc("coupled", EXACT), _doc("uncoupled", k))
        asm.append({"label": label, **{key: a[key] for key in
                                       ("dominant", "energy_complex", "energy_simple", "energy_flexible")}})
        gap = a["energy_flexible"] - a["energy_complex"]
        rows.append([label, a["dominant"], a["energy_complex_paper"], a["energy_simple_paper"],
                     a["energy_flexible_paper"], 100 * a["relative_difference"],
                     100 * (a["energy_complex"] - a["energy_simple"]) / gap if gap else math.nan])
    pa = PAPER_ASSEMBLY_E
    rows.append(["paper (cube-complex vs cube-simple)", "not stated", pa["complex"], pa["simple"], pa["flexible"],
                 100 * (pa["complex"] - pa["simple"]) / pa["complex"],
                 100 * (pa["complex"] - pa["simple"]) / (pa["flexible"] - pa["complex"])])
    w.table("coupling_assembly", "Assembly level: cube with the exact coupled joint vs an uncoupled joint",
            ["uncoupled joint", "MDSE dominant DOF", "2E coupled exact (N*m)", "2E uncoupled (N*m)",
             "2E infinitely flexible (N*m)", "(Ec-Es)/Ec %", "(Ec-Es)/(Ef-Ec) %"], rows,
            ["", "", ".4e", ".4e", ".4e", ".2f", ".1f"],
            f"Loaded DOFs: all 6 DOFs of the far ends of the joint's branches, nodes {nodes} "
            f"({len(dofs)} DOFs); unit MDSE load of each pair (so the 'coupled' energy differs per row). "
            "Energies are 2E = F^T C F (the paper's convention); E = 1/2 F^T C F is half. "
            "'Infinitely flexible' = K_J = 0 under the same load.")
    res["assembly"] = asm
    res["loaded_nodes"] = nodes

    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.3))
    x = np.arange(len(cnames))
    for k, s in enumerate(sensor_sets):
        wd = 0.8 / len(sensor_sets)
        ax[0].bar(x + (k - (len(sensor_sets) - 1) / 2) * wd, crlb[s], wd, label=f"{s} sensors")
    ax[0].set_yscale("log")
    ax[0].axhline(100, color="k", lw=0.8, ls="--")
    ax[0].set_xticks(x, cnames, rotation=90, fontsize=7)
    ax[0].set(ylabel="Cramer-Rao std (% of exact)", title="coupled joint: 21 parameters, 20 cases, 5% noise")
    ax[0].legend(fontsize=8)
    labs = ["paper\n(as printed)"] + [c["label"].replace("ours: ", "").replace("paper's Table 6 uncoupled",
                                                                             "paper's Table 6\nuncoupled")
                                      .replace(" fit", "").replace(" (", "\n(").replace(" sensors", "")
                                      for c in asm]
    vals = [[pa["complex"], pa["simple"], pa["flexible"]]] + [
        [2 * c["energy_complex"], 2 * c["energy_simple"], 2 * c["energy_flexible"]] for c in asm]
    xx = np.arange(len(labs))
    for k, (name, col) in enumerate((("coupled (exact)", "tab:blue"), ("uncoupled", "tab:orange"),
                                      ("infinitely flexible", "tab:gray"))):
        ax[1].bar(xx + (k - 1) * 0.27, [v[k] for v in vals], 0.27, color=col, label=name)
    ax[1].set_xticks(xx, labs, fontsize=7)
    ax[1].set(ylabel="2E = F^T C F (N*m), unit MDSE load", title="assembly level, far ends of branches loaded")
    ax[1].legend(fontsize=8)
    fig.tight_layout()
    w.figure(fig, "coupling")
    w.finish()
    res["files"] = w.files
    res["seconds"] = time.perf_counter() - t0
    return res


# ---------------------------------------------------------------------------------------------

STUDIES = {"cube": cube, "bias": bias, "car": car, "coupling": coupling}


def run(study: str, out: str, *, seed: int = 1, fast: bool = False) -> dict:
    """Run one study (``cube``, ``bias``, ``car``, ``coupling``) into ``out``."""
    return STUDIES[study](out, seed=seed, fast=fast)


def _missing_as_null(obj):
    """The study tables mark a run that failed (or a paper value that is not given) with NaN;
    in the JSON summary that mark is written as null, the JSON for 'no value'. Infinity is
    not a mark and is left for the JSON writer to refuse."""
    if isinstance(obj, float) and math.isnan(obj):
        return None
    if isinstance(obj, dict):
        return {k: _missing_as_null(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_missing_as_null(v) for v in obj]
    return obj


def main(args) -> int:
    """``flexjoint reproduce`` (argparse namespace with study, out, seed, fast)."""
    res = run(args.study, args.out, seed=args.seed, fast=args.fast)
    for f in res["files"]:
        print(f"wrote {f}")
    summary = os.path.join(args.out, f"{args.study}.json")
    doc = json.loads(json.dumps({k: v for k, v in res.items() if k != "files"}, default=_json_default))
    write_json(summary, _missing_as_null(doc))
    print(f"wrote {summary}")
    print(f"{args.study}: {res['seconds']:.1f} s")
    return 0


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(type(o).__name__)
