"""Monte Carlo calibration of the reported uncertainty (Eq. 10) under the paper's noise model:
the share of 95% intervals (estimate +/- 1.96 std) that cover the truth, for the uncoupled cube
of Table 2 and the coupled cube of Table 6, over independent noise draws."""

from __future__ import annotations

import time

import numpy as np

from .. import frame
from ..identify import identify
from ..simulate import simulate
from ._writer import Writer, command, meta, std_of
from .coupling import coupled_cube
from .ledger import Ledger


def coverage_of(model, replicates: int, seed: int, cases: int = 20) -> dict:
    """Coverage of the 95% intervals of every parameter over `replicates` seeds, identification
    started at the truth (the optimum does not depend on the start; this measures Eq. 10)."""
    truth = np.concatenate(model.nominal_parameters())
    hits, z = [], []
    for s in range(seed, seed + replicates):
        meas = simulate(model, "joint", noise=0.05, seed=s, cases=cases)
        r = identify(model, meas)
        e = (r["values"] - truth) / std_of(r)
        z.append(e)
        hits.append(np.abs(e) <= 1.959964)
    hits, z = np.array(hits), np.array(z)
    return {"coverage": float(hits.mean()), "per_parameter": hits.mean(axis=0).tolist(),
            "z_std": float(z.std()), "replicates": replicates, "intervals": int(hits.size)}


def coverage(out: str, *, seed: int = 1, fast: bool = False) -> dict:
    """300 replicates per joint model (``fast``: 40)."""
    t0 = time.perf_counter()
    n = 40 if fast else 300
    w = Writer(out, "coverage", meta("coverage", out, seed, fast, "joint sensors, 20 load cases, sigma = 5% of "
                                     "each reading, reference-point rotations, seeds seed..seed+N-1"))
    res = {"uncoupled": coverage_of(frame.example("cube"), n, seed),
           "coupled": coverage_of(coupled_cube(), n, seed)}
    rows = [[k, v["replicates"], v["intervals"], v["coverage"], min(v["per_parameter"]), max(v["per_parameter"]),
             v["z_std"]] for k, v in res.items()]
    w.table("coverage_intervals", "Coverage of the 95% intervals (Monte Carlo)",
            ["joint model", "replicates", "intervals", "coverage", "lowest per parameter", "highest", "std of z"],
            rows, ["", "", "", ".3f", ".3f", ".3f", ".3f"],
            "z = (estimate - truth)/std; a calibrated std gives coverage 0.95 and std of z 1. Uncoupled: the "
            "bundled cube (9 springs of 1e4 N*m); coupled: the cube with Table 6's exact matrix (21 parameters).")
    w.finish()
    led = Ledger()
    cmd = command("coverage", out, seed, fast)
    for k, v in res.items():
        led.add(f"coverage.{k}", 0.95, v["coverage"], unit="share of 95% intervals", command=cmd,
                note=f"{v['replicates']} replicates; not a number of the paper: the calibration of Eq. 10")
    return {**res, "ledger": led, "files": w.files, "seconds": time.perf_counter() - t0}
