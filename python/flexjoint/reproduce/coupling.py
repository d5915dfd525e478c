"""Section VII: Table 6 (the coupled and the uncoupled model identified on the cube whose joint
is Table 6's "Exact" matrix) and the MDSE energies at joint level (branch 3 clamped) and at
assembly level (the MDSE load free to act on every free DOF)."""

from __future__ import annotations

import math
import time

import numpy as np

from .. import _core, frame
from ..compare import assembly_level, joint_level, with_joint_model
from ..errors import IdentifiabilityError
from ..identify import identify
from ..simulate import Measurements, simulate
from ._writer import Writer, command, meta, pct, std_of
from .ledger import Ledger
from .paper import COUPLED, EXACT, PAPER_ASSEMBLY_E, PAPER_JOINT_E, UNCOUPLED


def _doc(kind: str, values) -> dict:
    """A RESULT.json-shaped document of the cube's 3-branch joint J7 (values by name)."""
    names = _core.parameter_names(kind, 3)
    return {"joints": {"J7": {"model": kind, "parameters": {n: {"value": float(v)} for n, v in zip(names, values)}}}}


def exact_measurements(meas: Measurements) -> Measurements:
    """The same readings with their exact values (no noise), the same V_m."""
    rows = [r[:4] + (float(e),) + r[5:] for r, e in zip(meas.rows, meas.exact)]
    return Measurements(rows, meas.V_m, meas.exact)


def coupled_cube():
    """The bundled cube with Table 6's "Exact" reduced matrix as its true coupled joint."""
    return with_joint_model(frame.example("cube"), "coupled", [EXACT])


def _joint_level(w: Writer) -> dict:
    m = joint_level(_doc("coupled", COUPLED), _doc("coupled", UNCOUPLED), 3)
    f = np.array(m["load"])
    w.table("coupling_joint", "Section VII, joint level: MDSE of Table 6's estimated matrices as printed",
            ["dominant DOF", "largest load component", "2E coupled (N*m)", "paper", "2E uncoupled (N*m)", "paper",
             "difference %", "paper %"],
            [[m["dominant"], float(f[np.argmax(abs(f))]), m["energy_complex_paper"], PAPER_JOINT_E["complex"],
              m["energy_simple_paper"], PAPER_JOINT_E["simple"], 100 * m["relative_difference"], 76.0]],
            ["", ".4f", ".4e", ".4e", ".4e", ".4e", ".1f", ".0f"],
            "Branch 3 clamped, unit MDSE load. The paper's printed energies are F^T K^-1 F = 2E, twice Eq. 12b's "
            "E = 1/2 F^T K^-1 F (2E is shown; E is half).")
    return m


def _identify_both(cube_c, meas, sens: str) -> dict:
    """The coupled model (from 1.2 x exact) and the uncoupled model (from the least-squares
    uncoupled fit of the exact matrix) on the same readings."""
    out = {}
    try:
        out["coupled"] = identify(cube_c, meas, initial=[1.2 * np.array(EXACT)])
    except IdentifiabilityError as e:
        out["coupled_error"] = str(e)
    cube_u = with_joint_model(cube_c, "uncoupled")
    # Two starts, the better fit kept: the least-squares uncoupled fit of the exact matrix and the
    # paper's own Table 6 uncoupled estimate (the uncoupled model misfits, so it has local minima).
    paper_u = _core.convert_parameters("coupled", 3, np.array(UNCOUPLED, float), "uncoupled")
    fits = [identify(cube_u, meas, initial=k) for k in (cube_u.nominal_parameters(), [paper_u])]
    out["uncoupled"] = min(fits, key=lambda r: r["chi2"])
    out["sensors"] = sens
    return out


def _write_table6(w: Writer, runs: dict, names) -> None:
    header = ["parameter", "exact (N*m)", "paper coupled", "paper uncoupled"]
    rows = [[n, EXACT[i], COUPLED[i], UNCOUPLED[i]] for i, n in enumerate(names)]
    for s, r in runs.items():
        header += [f"ours coupled ({s})", "std %", "(est - exact)/std"]
        c = r.get("coupled")
        for i, row in enumerate(rows):
            if c is None:
                row += [math.nan, math.nan, math.nan]
            else:
                row += [c["values"][i], pct(std_of(c)[i], c["values"][i]), (c["values"][i] - EXACT[i]) / std_of(c)[i]]
    for s, r in runs.items():
        header += [f"ours uncoupled ({s}), as 6x6"]
        K = _core.convert_parameters("uncoupled", 3, r["uncoupled"]["values"], "coupled")
        for i, row in enumerate(rows):
            row.append(K[i])
    chi = "; ".join(f"{s}: coupled chi2 {r['coupled']['chi2']:.1f}, uncoupled chi2 {r['uncoupled']['chi2']:.1f} on "
                    f"{r['uncoupled']['dof']} dof" if "coupled" in r else f"{s}: coupled {r['coupled_error'][:100]}"
                    for s, r in runs.items())
    w.table("coupling_table6", "Table 6: coupled and uncoupled models identified on the coupled cube",
            header, rows, ["", ".4e", ".4e", ".4e"] + [".4e", ".2f", ".2f"] * len(runs) + [".4e"] * len(runs),
            "Reduced 6x6 matrices (branch 3 clamped), upper triangle k11..k66. 20 load cases, sigma = 5% of each "
            "reading, reference-point rotations. " + chi + ".")


def _assembly(w: Writer, cube_c, runs: dict) -> dict:
    rows, out = [], {}
    for s, r in runs.items():
        if "coupled" not in r:
            continue
        pairs = (("estimated coupled vs estimated uncoupled (the paper's comparison)", r["coupled"]["values"]),
                 ("exact coupled vs estimated uncoupled", np.array(EXACT)))
        for label, kc in pairs:
            a = assembly_level(cube_c, _doc("coupled", kc), _doc("uncoupled", r["uncoupled"]["values"]),
                               loaded="free")
            ec, es, ef = a["energy_complex_paper"], a["energy_simple_paper"], a["energy_flexible_paper"]
            rows.append([f"{label}, {s} sensors", a["dominant"], ec, es, ef, 100 * (ec - es) / ec,
                         100 * (ec - es) / (ef - ec)])
            out[(s, label)] = {"dominant": a["dominant"], "coupled": ec, "uncoupled": es, "flexible": ef}
    pa = PAPER_ASSEMBLY_E
    rows.append(["paper", "not stated", pa["complex"], pa["simple"], pa["flexible"],
                 100 * (pa["complex"] - pa["simple"]) / pa["complex"],
                 100 * (pa["complex"] - pa["simple"]) / (pa["flexible"] - pa["complex"])])
    w.table("coupling_assembly", "Section VII, assembly level: the cube with each joint model, MDSE load on every "
            "free DOF", ["comparison", "MDSE dominant DOF", "2E coupled (N*m)", "2E uncoupled (N*m)",
                         "2E infinitely flexible (N*m)", "(Ec-Es)/Ec %", "(Ec-Es)/(Ef-Ec) %"], rows,
            ["", "", ".4e", ".4e", ".4e", ".2f", ".1f"],
            "The MDSE load may act on every free DOF of the cube, the joint's branch rotations included; "
            "2E = F^T C F (the paper's convention). 'Infinitely flexible' = K_J = 0 under the same load.")
    return out


SCALES = (1.0, 0.1, 0.01)


def _scale_study(w: Writer, seed: int) -> list:
    """What sets the size of the coupling effect at assembly level: the same identification with
    the exact joint matrix scaled (a softer joint relative to the members), and the MDSE load on
    every free DOF or only on the far ends of the branch members."""
    rows = []
    for f in SCALES:
        cube_f = with_joint_model(frame.example("cube"), "coupled", [f * np.array(EXACT)])
        r = _identify_both(cube_f, simulate(cube_f, "joint", noise=0.05, seed=seed, cases=20), "joint")
        if "coupled" not in r:
            rows.append([f, "", math.nan, math.nan, math.nan, math.nan, math.nan])
            continue
        for loaded in ("free", "far-ends"):
            a = assembly_level(cube_f, _doc("coupled", r["coupled"]["values"]),
                               _doc("uncoupled", r["uncoupled"]["values"]), loaded=loaded)
            ec, es, ef = a["energy_complex_paper"], a["energy_simple_paper"], a["energy_flexible_paper"]
            rows.append([f, loaded, ec, es, ef, 100 * (ec - es) / ec, 100 * (ec - es) / (ef - ec)])
    pa = PAPER_ASSEMBLY_E
    rows.append(["paper", "not stated", pa["complex"], pa["simple"], pa["flexible"],
                 100 * (pa["complex"] - pa["simple"]) / pa["complex"],
                 100 * (pa["complex"] - pa["simple"]) / (pa["flexible"] - pa["complex"])])
    w.table("coupling_scale", "Section VII, assembly level: the joint's stiffness and where the MDSE load acts",
            ["joint = factor x Table 6 exact", "MDSE load on", "2E coupled", "2E uncoupled", "2E flexible",
             "(Ec-Es)/Ec %", "(Ec-Es)/(Ef-Ec) %"], rows, ["", "", ".4e", ".4e", ".4e", ".2f", ".1f"],
            "Both models identified from the cube's readings as in Table 6 (20 cases, joint sensors, 5% noise). "
            "Table 6's matrix is 6-115 x stiffer than the members' 4EI/L; a softer joint makes coupling matter "
            "more, and a load that may act on the branch rotations makes the flexible joint far more flexible.")
    return rows


def coupling(out: str, *, seed: int = 1, fast: bool = False) -> dict:
    """Section VII on the coupled cube. ``fast``: joint sensors only."""
    t0 = time.perf_counter()
    sensor_sets = ("joint",) if fast else ("joint", "away")
    w = Writer(out, "coupling", meta("coupling", out, seed, fast, "the bundled cube with Table 6's 'Exact' "
                                     "coupled joint, 20 load cases, 5% relative noise, reference-point rotations"))
    cmd = command("coupling", out, seed, fast)
    jl = _joint_level(w)
    cube_c = coupled_cube()
    names = cube_c.joint_parameter_names(0)
    runs = {}
    for s in sensor_sets:
        meas = simulate(cube_c, s, noise=0.05, seed=seed, cases=20)
        runs[s] = _identify_both(cube_c, meas, s)
        runs[s]["noise_free_uncoupled_chi2"] = identify(
            with_joint_model(cube_c, "uncoupled"), exact_measurements(meas),
            initial=with_joint_model(cube_c, "uncoupled").nominal_parameters())["chi2"]
    _write_table6(w, runs, names)
    asm = _assembly(w, cube_c, runs)
    scale_rows = _scale_study(w, seed)
    w.finish()
    led = Ledger()
    c = runs["joint"].get("coupled")
    for i, n in enumerate(names):
        led.add(f"table6.{n}", COUPLED[i], None if c is None else c["values"][i],
                ours_std=None if c is None else std_of(c)[i], unit="N*m", command=cmd,
                note=f"coupled estimate, joint sensors, 20 cases; exact {EXACT[i]:.4e}")
    led.add("sec7.joint.energy_coupled", PAPER_JOINT_E["complex"], jl["energy_complex_paper"], unit="N*m",
            command=cmd, note="2E = F^T K^-1 F of Table 6's printed coupled estimate, branch 3 clamped")
    led.add("sec7.joint.energy_uncoupled", PAPER_JOINT_E["simple"], jl["energy_simple_paper"], unit="N*m",
            command=cmd, note="2E of Table 6's printed uncoupled estimate under the same MDSE load")
    a = asm.get(("joint", "estimated coupled vs estimated uncoupled (the paper's comparison)"))
    pa = PAPER_ASSEMBLY_E
    for key, pk in (("coupled", "complex"), ("uncoupled", "simple"), ("flexible", "flexible")):
        led.add(f"sec7.assembly.energy_{key}", pa[pk], None if a is None else a[key], unit="N*m", command=cmd,
                note="2E under the assembly MDSE load (every free DOF), our estimates, joint sensors")
    led.add("sec7.assembly.relative_difference_pct", 100 * (pa["complex"] - pa["simple"]) / pa["complex"],
            None if a is None else 100 * (a["coupled"] - a["uncoupled"]) / a["coupled"], unit="%", command=cmd,
            note="(Ec - Es)/Ec; the paper's 3.7% from its printed energies")
    led.add("sec7.assembly.flexible_gap_share_pct", 100 * (pa["complex"] - pa["simple"]) / (pa["flexible"] - pa["complex"]),
            None if a is None else 100 * (a["coupled"] - a["uncoupled"]) / (a["flexible"] - a["coupled"]),
            unit="%", command=cmd, note="(Ec - Es)/(Ef - Ec); the paper: 'roughly 40%'")
    res = {"seed": seed, "joint": {k: jl[k] for k in ("dominant", "energy_complex_paper", "energy_simple_paper",
                                                      "relative_difference")},
           "runs": {s: {"coupled": None if "coupled" not in r else {k: r["coupled"][k] for k in
                                                                    ("values", "std", "chi2", "dof", "converged")},
                        "coupled_error": r.get("coupled_error"),
                        "uncoupled": {k: r["uncoupled"][k] for k in ("values", "std", "chi2", "dof")},
                        "noise_free_uncoupled_chi2": r["noise_free_uncoupled_chi2"]} for s, r in runs.items()},
           "assembly": {f"{s}: {label}": v for (s, label), v in asm.items()},
           "scale": scale_rows,
           "ledger": led, "files": w.files, "seconds": time.perf_counter() - t0}
    return res
