"""Fig. 6: the k_z31 estimate and its 95% interval against the number of load cases, true loads
= nominal x 0.9 against unbiased, for loads at the joint and loads away from it (Fig. 6's text:
"the bias used is 0.9 for both the cases when loads are applied at the joint and when loads are
applied away from the joint")."""

from __future__ import annotations

import math
import time

import numpy as np

from .. import frame
from ..errors import IdentifiabilityError
from ..identify import identify
from ..simulate import simulate
from ._writer import Writer, command, meta, pct, start, std_of
from .ledger import Ledger
from .paper import CUBE_TRUTH, NAMES9

LAYOUTS = ("at_joint", "away")
BIASES = (1.0, 0.9)


def _curve(model, ns, seed: int, b: float) -> dict:
    j = NAMES9.index("kz31")
    d = {"n": [], "value": [], "std": [], "error": []}
    for n in ns:
        meas = simulate(model, "joint", noise=0.05, seed=seed, bias=b, cases=n)
        d["n"].append(n)
        try:
            r = identify(model, meas, initial=start(model, 1.5))
            d["value"].append(float(r["values"][j]))
            d["std"].append(float(std_of(r)[j]))
            d["error"].append("")
        except IdentifiabilityError as e:
            d["value"].append(math.nan)
            d["std"].append(math.nan)
            d["error"].append(f"IdentifiabilityError: {str(e)[:90]}")
    return d


def bias(out: str, *, seed: int = 1, fast: bool = False) -> dict:
    """Fig. 6 for both load layouts. ``fast``: 1, 2, 5, 10, 20 load cases."""
    t0 = time.perf_counter()
    cube = frame.example("cube")
    ns = [1, 2, 5, 10, 20] if fast else list(range(1, 21))
    w = Writer(out, "bias", meta("bias", out, seed, fast, "cube, joint sensors, 5% relative noise, "
                                 "reference-point rotations, start 1.5 x truth, the first N of 20 load cases"))
    data = {}
    for layout in LAYOUTS:
        model = cube.with_load_layout(layout, cases=20, seed=1)
        for b in BIASES:
            data[(layout, b)] = _curve(model, ns, seed, b)
    rows = []
    for layout in LAYOUTS:
        for i, n in enumerate(ns):
            row = [layout, n]
            for b in BIASES:
                v, s = data[(layout, b)]["value"][i], data[(layout, b)]["std"][i]
                row += [v / CUBE_TRUTH, pct(s, v) if not math.isnan(v) else math.nan]
            row.append("; ".join(f"bias {b}: {data[(layout, b)]['error'][i]}" for b in BIASES
                                 if data[(layout, b)]["error"][i]) or "ok")
            rows.append(row)
    w.table("bias_fig6", "Fig. 6 data: k_z31 vs number of load cases, bias 0.9 vs none, two load layouts",
            ["loads", "cases", "unbiased k_z31 (1e4)", "std %", "bias 0.9 k_z31 (1e4)", "std %", "status"], rows,
            ["", "", ".4f", ".2f", ".4f", ".2f", ""],
            "Truth 1.0000e4 N*m; 95% interval = estimate +/- 1.96 std. at_joint: forces at the joint node and "
            "moments on the three branch ends; away: forces and moments at the far ends of the branch members. "
            "A missing value (—): the estimator raised IdentifiabilityError (too few readings).")
    plt = w.plotter("bias_fig6")
    if plt is not None:
        fig, axes = plt.subplots(1, 2, figsize=(12, 4.4), sharey=True)
        for ax, layout in zip(axes, LAYOUTS):
            for b, color, dx in ((1.0, "tab:blue", -0.12), (0.9, "tab:red", 0.12)):
                d = data[(layout, b)]
                n = np.array(d["n"], float)
                v, s = np.array(d["value"]) / CUBE_TRUTH, np.array(d["std"]) / CUBE_TRUTH
                ok = ~np.isnan(v)
                ax.errorbar(n[ok] + dx, v[ok], yerr=1.96 * s[ok], fmt="o-", ms=4, capsize=3, color=color,
                            label="no bias" if b == 1.0 else "force bias 0.9")
            ax.axhline(1.0, color="0.4", lw=0.8, ls="--")
            ax.set_ylim(0.4, 2.0)
            ax.set(xlabel="number of load cases", title=f"loads {layout.replace('_', ' ')}")
            ax.legend(fontsize=8)
        axes[0].set_ylabel("k_z31 / 1e4 N*m (95% interval)")
        fig.suptitle(f"Fig. 6 (ours): k_z31, cube, 5% noise, seed {seed}")
        fig.tight_layout()
        w.figure(fig, "bias_fig6")
    w.finish()
    led = Ledger()
    cmd = command("bias", out, seed, fast)
    i10 = ns.index(10)
    for layout in LAYOUTS:
        d = data[(layout, 1.0)]
        led.add(f"fig6.{layout}.std_pct_at_10_cases", 5.0, pct(d["std"][i10], d["value"][i10]),
                unit="% of estimate", command=cmd,
                note="the text of Fig. 6: 'roughly 5% of the estimates' with 10 load cases, unbiased")
        b = data[(layout, 0.9)]
        led.add(f"fig6.{layout}.biased_error_pct_at_20_cases", None, 100 * (b["value"][-1] / CUBE_TRUTH - 1),
                unit="% of truth", command=cmd,
                note="the paper prints no number: the biased estimate's error does not vanish with 20 cases")
    return {"seed": seed, "cases": ns, "data": {f"{k[0]}@{k[1]}": v for k, v in data.items()}, "ledger": led,
            "files": w.files, "seconds": time.perf_counter() - t0}
