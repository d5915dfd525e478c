"""The ``flexjoint`` command line. MODEL is a model file or a bundled example's name.

Streams: stdout carries only the output a command is asked for (``info``'s report, the CSV or
JSON of ``solve``, ``export``, ``identify``, ``compare`` and ``diagnose`` when ``--out`` is
omitted, ``demo``'s walk-through), so that it can be piped (``| python -m json.tool``); every
note, summary, progress line and ``wrote FILE`` goes to stderr."""

from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

from . import __version__, _core, analysis, frame
from ._files import atomic_write, check_writable, refuse_overwrite
from .errors import FlexjointError
from .identify import deterministic as _deterministic
from .identify import has_zone, result_json
from .identify import identify as _identify
from .simulate import is_own_sidecar, read_csv, refuse_over_sidecar, sidecar_path, write_csv
from .simulate import simulate as _simulate


def _say(*parts) -> None:
    """Human text (notes, summaries, ``wrote FILE``): stderr, never mixed with machine output."""
    print(*parts, file=sys.stderr)


def _emit(text: str, out: str | None) -> None:
    """Machine output: to ``--out`` (atomically) when given, else to stdout."""
    if out:
        atomic_write(out, text)
        _say(f"wrote {out}")
    else:
        sys.stdout.write(text)
        sys.stdout.flush()


def _model(args):
    """The command's model with its --ordering / --threads solver settings (validated in the core)."""
    from .solver import with_solver

    return with_solver(frame.load(args.model), getattr(args, "ordering", None), getattr(args, "threads", None))


def _solver_args(s: argparse.ArgumentParser) -> None:
    s.add_argument("--ordering", help="sparse ordering: auto, metis, amd, node-amd (default auto; docs/benchmarks.md)")
    s.add_argument("--threads", type=int, help="threads of the numeric factorization (default FLEXJOINT_THREADS, "
                   "else every core; used from 3e4 unknowns)")


def _cmd_info(args) -> int:
    model = frame.load(args.model)
    info = frame.info(model)
    if args.json:
        print(json.dumps(info))  # the same document as flexjoint.info()
    else:
        print(f"model {info['name']}: {info['nodes']} nodes, {info['elements']} elements, "
              f"{info['dofs']} DOFs ({info['free_dofs']} free), {info['load_cases']} load cases")
        for j in info["joints"]:
            print(f"  joint {j['id']} at node {j['node']}: branches {j['branches']}, {j['model']} model, "
                  f"{j['parameters']} parameters ({', '.join(j['names'])})")
        for name, n in info["sensor_sets"].items():
            print(f"  sensor set '{name}': {n} DOFs")
    return 0


def _cmd_solve(args) -> int:
    model = _model(args)
    sensors = None if args.sensors is None else _sensors(model, args.sensors)
    _emit(analysis.responses_csv(model, sensors=sensors), args.out)
    return 0


def _cmd_export(args) -> int:
    from . import interop

    model = frame.load(args.model)
    _emit(interop.export(model, args.format, args.result), args.out)
    return 0


def _cmd_import(args) -> int:
    from . import interop
    from .errors import InputError

    joints = {}
    for spec in args.joint or []:
        gid, _, k = spec.partition(":")
        try:
            if int(gid) < 0:
                raise ValueError
            joints[int(gid)] = float(k) if k else None
        except ValueError:
            raise InputError(f"--joint '{spec}': expected GRID or GRID:K (an integer GRID id, a stiffness)") from None
        if joints[int(gid)] is None:
            if args.joint_k is None:
                raise InputError(f"--joint {spec}: give the springs' start value as GRID:K or with --joint-k")
            joints[int(gid)] = args.joint_k
            flag = f"--joint-k {args.joint_k:g} (for --joint {spec})"
        else:
            flag = f"--joint {spec}"
        if not (0 < joints[int(gid)] < float("inf")):
            raise InputError(f"{flag}: the springs' start stiffness must be a positive finite number (N m/rad)")
    model, notes = interop.from_bdf(args.deck, joints=joints, ignore=[c.upper() for c in args.ignore or []])
    for n in notes:
        _say(f"note: {n}")
    _emit(model.to_json(), args.out)
    return 0


def _sensors(model, spec: str):
    """--sensors: a sensor-set name of the model (``all``: every sensor of every set, the core's
    alias) or a CSV file with the header node,branch,dof."""
    import os

    from .errors import FileFormatError, InputError, ModelError

    if not os.path.exists(spec):
        try:
            return model.sensor_set(spec)
        except ModelError:
            from ._core import ALL_SENSORS

            names = model.sensor_set_names()
            sets = ", ".join([*names, ALL_SENSORS]) if names else "it has none"
            raise InputError(f"--sensors '{spec}' is neither a sensor set of model '{model.name}' ({sets}) "
                             "nor a file") from None
    labels = []
    from ._files import read_text

    lines = list(enumerate(read_text(spec, "sensors file").splitlines(), start=1))
    body = [(i, ln.strip()) for i, ln in lines if ln.strip() and not ln.lstrip().startswith("#")]
    if not body or [x.strip().lower() for x in body[0][1].split(",")] != ["node", "branch", "dof"]:
        raise FileFormatError(f"{spec}, line {body[0][0] if body else 1}: expected the header 'node,branch,dof'")
    for i, ln in body[1:]:
        parts = [x.strip() for x in ln.split(",")]
        try:
            node, branch, dof = parts
            ids = (int(node), int(branch) if branch else None)
        except ValueError:
            raise FileFormatError(f"{spec}, line {i}: expected 'node,branch,dof' (branch may be empty), "
                                  f"found '{ln}'") from None
        for what, v in zip(("node", "branch"), ids):
            if v is not None and not 0 <= v <= _U64_MAX:
                raise FileFormatError(f"{spec}, line {i}: {what} {v} is not a valid id (0 to {_U64_MAX})")
        labels.append((ids[0], ids[1], dof))
    if not labels:
        raise FileFormatError(f"{spec}: no sensors listed after the header")
    return labels


def _load_measurements(args):
    """MEAS.csv with its covariance (--covariance, else MEAS.cov.csv when present), saying which
    (without one, the result's notes say V_m is diagonal: read_csv's note)."""
    meas = read_csv(args.meas, covariance=args.covariance or "auto")
    if meas.covariance_source:
        _say(f"note: covariance V_m from {meas.covariance_source}")
    return meas


def _positive_factor(text: str) -> float:
    """argparse type of --initial: a positive finite factor."""
    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    if not (v > 0 and v < float("inf")):
        raise argparse.ArgumentTypeError(f"FACTOR must be a positive finite number (the start is nominal x "
                                         f"FACTOR), got '{text}'")
    return v


def _key_factor(text: str) -> tuple[str, float]:
    """argparse type of --prior-for: NAME=F (the core checks the name and the factor)."""
    name, sep, value = text.partition("=")
    try:
        if not sep or not name.strip():
            raise ValueError
        return name.strip(), float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected NAME=F (a joint id or a spring name, and a number), "
                                         f"got '{text}'") from None


def _floor_arg(text: str):
    try:
        v = [float(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected T or T,R (numbers), got '{text}'") from None
    if len(v) not in (1, 2):
        raise argparse.ArgumentTypeError(f"expected T or T,R, got '{text}'")
    return (v[0], v[-1])


def _average_arg(text: str):
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        return (int(parts[0]), float(parts[1]))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected N,SPACING (an integer and a length in m), got '{text}'") from None


def _cmd_simulate(args) -> int:
    refuse_over_sidecar(args.out)  # before any work
    model = _model(args)
    meas = _simulate(model, _sensors(model, args.sensors), noise=args.noise, seed=args.seed, bias=args.bias,
                     reference=not args.no_reference, cases=args.cases, floor=args.floor,
                     averaging=args.average)
    cov = sidecar_path(args.out)
    stale = is_own_sidecar(cov)
    written = write_csv(meas, args.out)  # the sidecar whenever V_m has off-diagonal terms
    _say(f"wrote {args.out} ({len(meas.rows)} readings)" + (f" and {written}" if written else ""))
    if not written and stale:
        _say(f"removed {cov}, the covariance of the readings {args.out} replaced")
    return 0


def _g(x) -> str:
    """A number of a summary line at five significant digits (None as "none")."""
    return "none" if x is None else f"{x:.5g}"


def _cmd_design(args) -> int:
    from .design import design, designed_model

    model = _model(args)

    def read_json(path):
        with open(path, encoding="utf-8") as f:
            return json.load(f)

    candidates = read_json(args.candidates) if args.candidates else None
    compare = read_json(args.compare) if args.compare else None
    plan = design(model, args.sensors, args.inclinometers, args.cases, goal=args.goal, criterion=args.criterion,
                  candidates=candidates, noise=args.noise, floor=args.floor, target=args.target, compare=compare,
                  alpha=args.alpha, progress=True)
    if args.model_out:
        atomic_write(args.model_out, designed_model(model, plan).to_json())
        _say(f"wrote {args.model_out}: the model with the plan's {len(plan['cases'])} load cases and sensor set "
             f"'design'; run the test with: flexjoint simulate {args.model_out} --sensors design --noise "
             f"{args.noise} --floor {args.floor[0]},{args.floor[1]} --no-reference --out MEAS.csv")
    if args.html:
        from .design_page import design_page

        design_page(model, plan, args.html)
        _say(f"wrote {args.html}: the plan as a page (structure with the chosen channels, std per spring)")
    fig = plan["figures"]
    _say(f"design: {len(plan['channels'])} channels, cases {', '.join(plan['cases'])}; worst predicted std of "
         f"ln k {_g(fig['worst_std'])} (target {_g(plan['target'])}: {'met' if plan['target_met'] else 'missed'})")
    disc = fig.get("discrimination")
    if disc:
        worst = " / ".join(disc["worst_pair"]) if disc["worst_pair"] else "none"
        _say(f"  families told apart: smallest separation {_g(disc['min_separation'])} ({worst}; separable from "
             f"{disc['threshold']:.2f}); {len(disc['unseparated'])} pair(s) below it, {len(disc['inseparable'])} "
             "that no layout of the candidates separates")
        for x in disc["inseparable"]:
            _say(f"    {x['families'][0]} / {x['families'][1]}: {x['reason']}")
    for note in plan["notes"]:
        _say(f"  {note}")
    if plan.get("compare"):
        _say(f"compared layout: worst predicted std of ln k {_g(plan['compare']['worst_std'])}")
        cd = plan["compare"].get("discrimination")
        if cd:
            _say(f"  smallest separation {_g(cd['min_separation'])}; {len(cd['unseparated'])} pair(s) below "
                 f"{cd['threshold']:.2f}")
    _emit(json.dumps(plan, indent=1) + "\n", args.out)
    return 0


def _cmd_identify(args) -> int:

    from .compare import with_joint_model

    model = _model(args)
    if args.region_length is not None:
        model = model.with_region_length(args.region_length)
        _say(f"note: each joint's region ends {args.region_length:g} m from its node on every branch (an "
             "interface node inserted there, the branch element split)")
    info = frame.info(model)
    if args.joint_model in ("rigid-zone", "rigid-zone-coupled"):
        if args.joint_model == "rigid-zone-coupled":
            model = with_joint_model(model, "coupled")
        model = with_joint_model(model, "rigid-zone")
        springs = "coupled joint matrix" if args.joint_model == "rigid-zone-coupled" else "springs"
        _say(f"note: a rigid zone (start: 0.25 x each branch member) is identified with the {springs}")
    elif args.joint_model == "full" and any(j["model"] != "full" for j in info["joints"]):
        model = with_joint_model(model, "full")
        _say("note: joints identified with the full model (a 6(n-1) x 6(n-1) matrix on the branches' far nodes, "
             "the branch elements rigid); initial parameters: the stiffness of each joint's region as the model "
             "file has it (docs/joint-models.md)")
    elif args.joint_model and any(j["model"] != args.joint_model for j in info["joints"]):
        model = with_joint_model(model, args.joint_model)
        _say(f"note: joints identified with the {args.joint_model} model (the model file says "
             f"{sorted({j['model'] for j in info['joints']})}); initial parameters converted by least squares "
             "on the reduced joint stiffness")
    meas = _load_measurements(args)
    initial = [k * args.initial for k in model.nominal_parameters()]
    ext = {"offsets": args.zone_offsets, "kt": args.zone_kt}
    for flag, what in (("offsets", "a full offset vector per branch (instead of a zone length)"),
                       ("kt", "translational springs at the branch ends")):
        if ext[flag]:
            _say(f"note: {what} identified with the joint")
    if args.prior_for and args.prior_factor is None:
        from .errors import InputError

        raise InputError("--prior-for needs --prior-factor F (the factor of every spring it does not name)")
    own = dict(args.prior_for or [])
    if len(own) < len(args.prior_for or []):
        from collections import Counter

        from .errors import InputError

        twice = sorted(k for k, n in Counter(k for k, _ in args.prior_for).items() if n > 1)
        raise InputError(f"--prior-for: {', '.join(twice)} given more than once (each joint or spring at most once)")
    if args.prior_factor is not None:
        ext["prior"] = {"factor": args.prior_factor, "factors": own}
    if args.report_undetermined:
        ext["refuse_undetermined"] = False
    start = {"initial": initial, "schedule": args.schedule}
    if has_zone(model) or args.zone_offsets or args.zone_kt:
        # the rigid-zone estimator starts from the model's values by its own schedule: the
        # defaults are not passed, anything else is refused by name (fj.identify)
        start = {"initial": None if args.initial == 1.0 else initial,
                 "schedule": None if args.schedule == _core.IDENTIFY_DEFAULTS["schedule"] else args.schedule}
    res = _identify(model, meas, progress=True, **start, **ext)
    doc = result_json(model, res)
    from ._files import dumps_json

    _print_result(doc)
    _emit(dumps_json(doc, "RESULT.json") + "\n", args.out)
    return 0


def _print_result(doc) -> None:
    """The result as a table on stderr; a poorly determined parameter is marked with '!'."""
    poor = set(doc.get("poorly_determined", []))
    for jid, j in doc["joints"].items():
        _say(f"joint {jid} ({j.get('label', j['model'])} model):")
        _say(f"  {'parameter':10s} {'value':>14s} {'std':>12s} {'std %':>7s}")
        for name, p in j["parameters"].items():
            if p["std"] is None:
                why = "(at bound)" if p.get("at_bound") else "(not seen)"
                _say(f"  {name:10s} {p['value']:14.6e} {why:>12s}")
                continue
            rel = f"{100 * p['std'] / abs(p['value']):7.2f}" if p["value"] != 0 else "      -"
            flag = "  !" if f"{jid}.{name}" in poor else ""
            _say(f"  {name:10s} {p['value']:14.6e} {p['std']:12.4e} {rel}{flag}")
    _say(f"chi2 = {doc['chi2']:.2f} on {doc['dof']} dof, {doc['iterations']} iterations, "
         f"converged: {doc['converged']}, condition "
         + (f"{doc['condition']:.2e}" if doc["condition"] is not None else "infinite (singular information)")
         + (f"; {len(poor)} poorly determined (!)" if poor else ""))
    if "compliance" in doc:
        # a full joint: the compliance entries carry the honest uncertainties
        if all(p["std"] is None for p in doc["compliance"].values()):
            _say("compliance entries (C_f = K_f^-1; no std: each lies in a direction this test does not see, "
                 "see the notes; all of them are under 'compliance' in the RESULT.json):")
        else:
            _say("compliance entries (C_f = K_f^-1; their std are the honest ones, the stiffness std above their "
                 "conservative first-order map; all of them are under 'compliance' in the RESULT.json):")
        _say(f"  {'entry':10s} {'value':>14s} {'std':>12s} {'std %':>7s}")
        for name, p in doc["compliance"].items():
            if p["std"] is None:  # in a direction the readings do not see (--report-undetermined)
                _say(f"  {name:10s} {p['value']:14.6e} {'(not seen)':>12s}")
                continue
            rel = f"{100 * p['std'] / abs(p['value']):7.2f}" if p["value"] != 0 else "      -"
            _say(f"  {name:10s} {p['value']:14.6e} {p['std']:12.4e} {rel}")
    for n in doc["notes"]:
        _say(f"note: {n}")


def _cmd_compare(args) -> int:
    from . import compare as cmp
    from .errors import InputError, ModelError

    model = frame.load(args.model)
    info = frame.info(model)
    if not info["joints"]:
        raise ModelError(f"model '{args.model}' has no flexible joints: nothing to compare")
    paths = (args.result_a, args.result_b)
    docs = [cmp._load_result_file(p, role) for p, role in zip(paths, ("RESULT_A", "RESULT_B"))]  # each read once
    parsed = [cmp.read_result(d, model, source=p) for d, p in zip(docs, paths)]
    kinds = [next(iter(r.values()))[0] for r in parsed]
    from .identify import joint_model_label

    labels = [joint_model_label(next(iter(d["joints"].values()))) for d in docs]
    # the more complex model goes first: uncoupled < coupled < full
    rank = {"uncoupled": 0, "coupled": 1, "full": 2}
    if rank[kinds[0]] < rank[kinds[1]]:
        raise InputError(f"RESULT_A '{paths[0]}' is {kinds[0]} and RESULT_B '{paths[1]}' {kinds[1]}: the complex "
                         f"({kinds[1]}) model goes first; swap the two files")
    if args.level == "joint":
        jid = info["joints"][0]["id"]
        n = len(info["joints"][0]["branches"])
        out = cmp.joint_level(docs[0], docs[1], n, joint=jid, model=model, sources=paths)
    else:
        out = cmp.assembly_level(model, docs[0], docs[1], loaded=args.loaded, sources=paths)
    a, b = (f"{k} ({os.path.basename(p)})" for k, p in zip(labels, paths))
    _say(f"MDSE ({out['level']} level): dominant component {out['dominant']}, eigenvalue {out['eigenvalue']:.4e}")
    _say(f"  energy (1/2 F^T K^-1 F, Eq. 12b): {a} {out['energy_complex']:.4e}, {b} {out['energy_simple']:.4e}"
         f" N*m ({100 * out['relative_difference']:.1f}% difference)")
    if "energy_flexible" in out:
        _say(f"  infinitely flexible joint: {out['energy_flexible']:.4e} N*m")
    elif "energy_flexible_note" in out:
        _say(f"  {out['energy_flexible_note']}")
    from ._files import dumps_json

    _emit(dumps_json(out, "MDSE comparison") + "\n", args.out)
    return 0


def _option(text: str) -> tuple[str, float]:
    """One ``--option NAME=VALUE`` of ``diagnose`` (the core checks the name and the value)."""
    from .errors import InputError

    name, sep, value = text.partition("=")
    try:
        if not sep:
            raise ValueError
        return name.strip(), float(value)
    except ValueError:
        raise InputError(f"--option {text!r}: expected NAME=NUMBER (names: "
                         f"{', '.join(_core.DIAGNOSE_OPTIONS)})") from None


def _cmd_diagnose(args) -> int:

    from ._files import dumps_json
    from .diagnose import diagnose
    from .report_page import report

    model = _model(args)
    meas = _load_measurements(args)
    options = dict(_option(o) for o in args.option or [])
    rep = diagnose(model, meas, alpha=args.alpha, draws=args.draws, seed=args.seed, loo=False if args.no_loo else None,
                   baseline=args.baseline, progress=True, **options)
    if os.path.isfile(args.model):  # a model file (not a bundled example's name): its name and bytes' hash
        from ._files import read_bytes, sha256_bytes

        # the model was read in this working directory: its realpath now is the one it was read at
        rep["provenance"]["model"].update(file=args.model, realpath=os.path.realpath(args.model),
                                          sha256=sha256_bytes(read_bytes(args.model, "model")), hash_of="file bytes")
    adapted = rep["adapted_model"]
    text = dumps_json({**rep, "adapted_model": None if adapted is None else json.loads(adapted.to_json())},
                      "REPORT.json") + "\n"
    v = rep["verdict"]
    _say(f"gap detected: {rep['gap_detected']} (chi2 {rep['chi2']:.1f} on {rep['dof']} dof, p = {rep['p_value']:.3g}; "
         f"screening p = {rep['screening_p_value']:.3g})")
    for note in rep["notes"]:
        _say(f"note: {note}")
    if v["effect"] == "unidentified":
        _say(f"verdict: detected, not identified, localized near node(s) {v['localized_near']}")
    else:
        cl = v["cluster"]
        what = {"identified": "", "partly_explained": f"partly explained ({100 * (v['share'] or 0):.0f}% of the excess) "
                "by "}.get(v["status"], "")
        _say(f"verdict: {what}{v['effect']}" + (f" (one of {cl})" if len(cl) > 1 else "")
             + (f" at {v['location']}" if v.get("location") else ""))
    for s in rep["shrinkage"]["steps"]:
        _say(f"  adopted {s['effect']} at {s['location']}: chi2 {s['chi2_before']:.1f} -> {s['chi2_after']:.1f} "
             f"(exact refit, LR p = {s['lr_p_value']:.3g})")
    if args.adapted_model:
        if adapted is None:
            _say("no effect adopted: no adapted model written")
        else:
            atomic_write(args.adapted_model, adapted.to_json())
            _say(f"wrote {args.adapted_model}")
    if args.html:
        report(model, rep, args.html)
        _say(f"wrote {args.html}")
    _emit(text, args.out)
    return 0


def _cmd_demo(args) -> int:
    model = frame.example("cube")
    info = frame.info(model)
    print(f"cube: {info['nodes']} nodes, {info['elements']} elements, {info['dofs']} DOFs, "
          f"{info['load_cases']} load cases, joint at node {info['joints'][0]['node']}")
    sol = analysis.solve(model)
    U = sol["displacements"]
    labels = model.dof_labels()
    jdofs = model.joint_dofs(0)
    print("joint branch rotations, load case 1 (mrad):")
    for g in jdofs:
        node, branch, dof = labels[g]
        print(f"  node {node} branch {branch} {dof}: {1e3 * U[g, 0]: .6f}")
    print("strain energy per load case (N*m), first 5:", np.array2string(sol["total_energy"][:5], precision=5))
    print("joint share of strain energy, case 1: "
          f"{100 * sol['joint_energy'][0, 0] / sol['total_energy'][0]:.2f} %")
    print("\nidentification (Table 2 style): 10 load cases, 5% noise, reference-point rotations, "
          "start 50% off")
    meas = _simulate(model, "joint", noise=0.05, seed=1, cases=10)
    start = [1.5 * k for k in model.nominal_parameters()]
    res = _identify(model, meas, initial=start)
    det = _deterministic(model, meas, initial=start)
    truth = model.nominal_parameters()[0]
    print(f"  {'parameter':10s} {'true':>8s} {'deterministic':>14s} {'probabilistic':>14s} {'std %':>7s}   (x 1e4 N*m)")
    for i, name in enumerate(model.joint_parameter_names(0)):
        v, s_ = res["values"][i], res["std"][i]
        print(f"  {name:10s} {truth[i] / 1e4:8.4f} {det['values'][i] / 1e4:14.4f} {v / 1e4:14.4f} {100 * s_ / v:7.2f}")
    print(f"chi2 = {res['chi2']:.2f} on {res['dof']} dof, {res['iterations']} iterations, converged: {res['converged']}; "
          f"the deterministic approach solves exactly {len(det['selected'])} readings (as many as springs), "
          "so their noise goes straight into the estimates; the probabilistic one weighs all "
          f"{len(meas.rows)} readings")
    return 0


def _cmd_study(args) -> int:
    from ._files import dumps_json
    from .studies import load_spec, study
    from .studies.run import main_progress

    spec = load_spec(args.spec)
    refuse_overwrite({"--out": args.out, "the spec's output": spec.output}, {})
    _say(f"study: {spec.kind}, {len(spec.tasks)} tasks, results in {spec.output}")
    res = study(spec, scheduler=args.scheduler, workers=args.workers, chunk=args.chunk,
                progress=main_progress(len(spec.tasks)))
    for n in res["notes"]:
        _say(f"note: {n}")
    _say(f"study: {len(res['computed'])} rows computed ({res['scheduler']}), {res['skipped']} already in "
         f"{res['output']}, {res['seconds']:.1f} s")
    doc = {k: res[k] for k in ("output", "tasks", "skipped", "scheduler", "summary", "notes")}
    doc["computed"] = len(res["computed"])
    _emit(dumps_json(doc, "study summary") + "\n", args.out)
    return 0


def _cmd_reproduce(args) -> int:
    from . import reproduce

    return reproduce.main(args)


_U64_MAX = 2**64 - 1


def _count(text: str) -> int:
    """argparse type of every integer flag (counts and seeds): 0 .. 2^64-1."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not an integer") from None
    if not 0 <= v <= _U64_MAX:
        raise argparse.ArgumentTypeError(f"{v} is out of range (0 to {_U64_MAX})")
    return v


def _checked_integers(parser: argparse.ArgumentParser) -> None:
    """Every ``type=int`` flag of every subcommand takes a non-negative count or seed, so that a
    negative or huge value is a usage error, not an OverflowError from the native core."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sp in action.choices.values():
                _checked_integers(sp)
        elif action.type is int:
            action.type = _count


def _paths(args) -> tuple[dict, dict]:
    """(outputs, inputs) of a parsed command line, flag -> path, for the overwrite check."""
    import os

    inputs = {}
    model = getattr(args, "model", None)
    if model and model not in frame.EXAMPLES:
        inputs["MODEL"] = model
    for flag, attr in (("SPEC.toml", "spec"), ("MEAS", "meas"), ("--covariance", "covariance"), ("RESULT_A", "result_a"),
                       ("RESULT_B", "result_b"), ("--result", "result"), ("DECK.bdf", "deck"),
                       ("--candidates", "candidates"), ("--compare", "compare")):
        if getattr(args, attr, None):
            inputs[flag] = getattr(args, attr)
    if getattr(args, "meas", None) and not getattr(args, "covariance", None):
        inputs["MEAS's covariance file"] = sidecar_path(args.meas)
    sensors = getattr(args, "sensors", None)
    if isinstance(sensors, str) and os.path.exists(sensors):  # design's --sensors is a count
        inputs["--sensors"] = sensors
    outputs = {}
    if args.command != "reproduce":  # reproduce's --out is a directory of new files
        for flag, attr in (("--out", "out"), ("--html", "html"), ("--adapted-model", "adapted_model"),
                           ("--model-out", "model_out")):
            if getattr(args, attr, None):
                outputs[flag] = getattr(args, attr)
    if args.command == "simulate" and not args.no_reference:
        outputs["--out's covariance file"] = sidecar_path(args.out)
    return outputs, inputs


class _Help(argparse.RawDescriptionHelpFormatter):
    """--help shows a flag's default where it has one worth showing: not for a required flag,
    a switch, a default of None, or a help text that already states it."""

    def _get_help_string(self, action):
        text = action.help or ""
        d = action.default
        if (action.required or d is None or d is False or d is argparse.SUPPRESS or "default" in text
                or not action.option_strings):
            return text
        return text + " (default: %(default)s)"


def _command(sub, name: str, **kw) -> argparse.ArgumentParser:
    return sub.add_parser(name, formatter_class=_Help, **kw)


_MODEL_HELP = "model file (JSON) or bundled example: " + ", ".join(frame.EXAMPLES)

_COMPARE_HOW = """the two RESULT.json files are written by identify with the two joint models, e.g.:
  flexjoint simulate cube --out meas.csv
  flexjoint identify cube meas.csv --joint-model coupled --out coupled.json
  flexjoint identify cube meas.csv --joint-model uncoupled --out uncoupled.json
  flexjoint compare cube coupled.json uncoupled.json --level joint
The coupled (complex) result goes first; swapped files are an error."""

_REPRODUCE_STUDIES = {
    "cube": "Table 2 and Fig. 4 (the cube, section VI-A)",
    "bias": "Fig. 6 (force bias)",
    "car": "Tables 4 and 5 (the car, section VI-B)",
    "coupling": "Table 6 and the section VII energies",
    "coverage": "calibration of Eq. 10's uncertainty",
    "causes": "the runs that explain the differences from the paper",
    "all": "every study, then ledger.json and reproduction.md",
}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="flexjoint", formatter_class=_Help, description=(
        "flexjoint: identify flexible-joint stiffness in space-frame models from static measurements. MODEL is "
        f"a model file or a bundled example's name ({', '.join(frame.EXAMPLES)}). Output meant for programs (JSON, "
        "CSV) goes to stdout or --out; notes and summaries go to stderr."))
    p.add_argument("--version", action="version", version=f"flexjoint {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    s = _command(sub, "info", help="print a model's counts, joints and sensor sets")
    s.add_argument("model", help=_MODEL_HELP)
    s.add_argument("--json", action="store_true", help="print the same as a JSON object (flexjoint.info())")
    s.set_defaults(func=_cmd_info)
    s = _command(sub, "solve", help="static solve; write the responses CSV")
    s.add_argument("model", help=_MODEL_HELP)
    s.add_argument("--out", help="CSV file to write (stdout when omitted)")
    s.add_argument("--sensors", help="a sensor-set name (all: every sensor of the model) or a CSV file with the "
                   "header node,branch,dof (every DOF when omitted)")
    _solver_args(s)
    s.set_defaults(func=_cmd_solve)
    s = _command(sub, "export", help="write a model as a model file, an OpenSeesPy script or a Nastran deck (docs/interop.md)")
    s.add_argument("model", help=_MODEL_HELP)
    s.add_argument("--result", help="RESULT.json of identify: its joint models and parameters are written in")
    s.add_argument("--format", default="json", choices=["json", "opensees", "bdf"],
                   help="json: the model file; opensees: a standalone OpenSeesPy script that solves every load "
                        "case and writes the displacements CSV; bdf: a Nastran bulk-data deck to INCLUDE "
                        "(CELAS2 or GENEL joints)")
    s.add_argument("--out", help="file to write (stdout when omitted)")
    s.set_defaults(func=_cmd_export)
    s = _command(sub, "import", help="read a Nastran bulk-data deck into a model file (docs/interop.md)")
    s.add_argument("deck", metavar="DECK.bdf", help="Nastran bulk data (docs/interop.md: the cards read, refused and noted)")
    s.add_argument("--out", help="model file (JSON) to write (stdout when omitted)")
    s.add_argument("--joint", action="append", metavar="GRID[:K]",
                   help="make the bars on GRID an uncoupled joint, every spring at K (N m/rad; or --joint-k); "
                        "repeatable")
    s.add_argument("--joint-k", type=float, help="start value of the springs of --joint GRIDs given without :K")
    s.add_argument("--ignore", action="append", metavar="CARD",
                   help="leave out every CARD (e.g. CQUAD4) that changes the stiffness, constraints or loads "
                        "and would otherwise be refused; listed as notes; repeatable")
    s.set_defaults(func=_cmd_import)
    s = _command(sub, "simulate", help="simulate noisy measurements (section V)")
    s.add_argument("model", help=_MODEL_HELP)
    sd = _core.SIMULATE_DEFAULTS  # the core's defaults, stated once
    s.add_argument("--noise", type=float, default=sd["noise"],
                   help="relative sigma, sigma = NOISE x |reading| (the paper's 5%%); 0 gives exact readings, "
                        "weighted with sigma = 5%% x |reading|")
    s.add_argument("--floor", type=_floor_arg, metavar="T[,R]",
                   help="absolute floor on sigma: T for translations (m), R for rotations (rad; default T); "
                        "needed when a reading is exactly 0")
    s.add_argument("--average", type=_average_arg, metavar="N,SPACING",
                   help="read each branch-end rotation as the mean of N stations SPACING m apart along the "
                        "branch (section V)")
    s.add_argument("--seed", type=int, default=sd["seed"], help="seed of the noise")
    s.add_argument("--bias", type=float, default=sd["bias"], help="true loads = nominal x BIAS")
    s.add_argument("--sensors", default="joint",
                   help="a sensor-set name: joint (the joint's DOFs), all (every sensor of the model; for the "
                        "bundled examples the 'away' set: the joint plus the branches' far ends), or another set "
                        "of the model; or a CSV file with the header node,branch,dof")
    s.add_argument("--cases", type=int, help="use the first N load cases (all of them when omitted)")
    s.add_argument("--no-reference", action="store_true",
                   help="measure every rotation absolutely (diagonal V_m: no covariance file is written)")
    s.add_argument("--out", required=True, help="readings CSV to write; the covariance V_m goes to OUT.cov.csv "
                   "beside it")
    _solver_args(s)
    s.set_defaults(func=_cmd_simulate)
    s = _command(sub, "identify", help="identify joint parameters from measurements (section IV)")
    s.add_argument("model", help=_MODEL_HELP)
    s.add_argument("meas", help="readings CSV (case,node,branch,dof,value,sigma); MEAS.cov.csv beside it is read "
                   "when present")
    s.add_argument("--joint-model", choices=["uncoupled", "coupled", "rigid-zone", "rigid-zone-coupled", "full"],
                   help="identify with this joint model instead of the model file's: uncoupled (one spring per "
                        "branch pair and axis) or coupled (a full symmetric matrix), the two inputs of compare; "
                        "rigid-zone: the model's springs plus a rigid zone on every branch; rigid-zone-coupled: "
                        "the coupled matrix plus the zone; full: one 6(n-1) x 6(n-1) matrix on the branches' far "
                        "nodes, the branch elements rigid (docs/joint-models.md)")
    s.add_argument("--region-length", type=float, metavar="L",
                   help="end each joint's region L m from its node on every branch: an interface node is inserted "
                        "there and the branch element split, so that a model whose branch elements are whole "
                        "members can use --joint-model full or a rigid zone (docs/joint-models.md)")
    s.add_argument("--zone-offsets", action="store_true",
                   help="with a rigid zone: identify a full offset vector per branch (3 components) instead of a "
                        "length along the member axis (offset<branch>x|y|z in RESULT.json)")
    s.add_argument("--zone-kt", action="store_true",
                   help="identify translational springs between the joint centre and each branch end too "
                        "(kt<branch>x|y|z, N/m; from the model's kt, else EA/L of the branch member)")
    s.add_argument("--schedule", default=_core.IDENTIFY_DEFAULTS["schedule"], choices=list(_core.SCHEDULES),
                   help="combined: 3 fixed-point steps (the paper's), then the bounded trust-region driver; "
                        "newton: the driver alone; fixed-point: the fixed point alone")
    s.add_argument("--prior-factor", type=float, default=None, metavar="F",
                   help="log-normal prior on each uncoupled spring around its nominal value, std of ln k = ln F "
                        "(F > 1): the maximum a-posteriori estimate with its posterior covariance")
    s.add_argument("--prior-for", type=_key_factor, action="append", default=None, metavar="NAME=F",
                   help="with --prior-factor: joint NAME's springs (J1) or one spring (J1.kx12, over its joint's) "
                        "get their own factor F; repeatable")
    s.add_argument("--report-undetermined", action="store_true",
                   help="fit what the readings determine instead of refusing a design that cannot determine every "
                        "parameter: the directions they do not see are named, the dof count the others, and the "
                        "std of the parameters they touch is withheld")
    s.add_argument("--initial", type=_positive_factor, default=1.0, metavar="FACTOR",
                   help="start at nominal x FACTOR")
    s.add_argument("--covariance", help="dense V_m CSV, one row per reading (default: MEAS.cov.csv when present)")
    s.add_argument("--out", help="RESULT.json to write (stdout when omitted)")
    _solver_args(s)
    s.set_defaults(func=_cmd_identify)
    s = _command(sub, "compare", help="compare two identified joint models by the MDSE load (section VII)",
                 epilog=_COMPARE_HOW)
    s.add_argument("model", help=_MODEL_HELP)
    s.add_argument("result_a", metavar="RESULT_A", help="RESULT.json of the complex (coupled) model: "
                   "identify --joint-model coupled")
    s.add_argument("result_b", metavar="RESULT_B", help="RESULT.json of the simple (uncoupled) model: "
                   "identify --joint-model uncoupled")
    s.add_argument("--level", default="joint", choices=["joint", "assembly"],
                   help="joint: the joint alone, one branch clamped; assembly: each joint model in the structure")
    s.add_argument("--loaded", default="far-ends",
                   help="assembly level: far-ends, free (every free DOF) or a sensor-set name")
    s.add_argument("--out", help="JSON file to write (stdout when omitted)")
    s.set_defaults(func=_cmd_compare)
    s = _command(sub, "diagnose", help="diagnose the sim-to-real gap: where, which effect, how far it shrinks")
    s.add_argument("model", help=_MODEL_HELP)
    s.add_argument("meas", help="readings CSV; MEAS.cov.csv beside it is read when present")
    s.add_argument("--out", help="REPORT.json to write (stdout when omitted)")
    s.add_argument("--html", help="also write a self-contained HTML report")
    s.add_argument("--adapted-model", help="write the model with the adopted effects added (JSON model file)")
    s.add_argument("--covariance", help="dense V_m CSV, one row per reading (default: MEAS.cov.csv when present)")
    dd = _core.DIAGNOSE_DEFAULTS  # the core's defaults, stated once (None passes them through)
    s.add_argument("--alpha", type=float, help=f"significance level of the gap and effect tests (default {dd['alpha']})")
    s.add_argument("--draws", type=int, help=f"Monte Carlo draws for the calibration (default {dd['draws']})")
    s.add_argument("--seed", type=int, help=f"seed of the Monte Carlo draws (default {dd['seed']})")
    s.add_argument("--no-loo", action="store_true", help="skip leave-one-load-case-out prediction")
    s.add_argument("--baseline", choices=["model", "rigid-zone"], default="model",
                   help="joint model to diagnose against: the model's own, or the rigid zone identified first "
                        "and then held (docs/joint-models.md)")
    s.add_argument("--option", action="append", metavar="NAME=VALUE",
                   help="a threshold of the diagnosis by name (repeatable; names and defaults in "
                        "docs/diagnosis.md: max_refits, refit_top, cluster_chi2, loo_noise_level, ...)")
    _solver_args(s)
    s.set_defaults(func=_cmd_diagnose)
    s = _command(sub, "design", help="design a static test: where to put the gauges and inclinometers, which "
                 "load cases to run (docs/design.md)")
    s.add_argument("model", help=_MODEL_HELP)
    s.add_argument("--candidates", metavar="C.json", help="candidate channels, cases and fixed channels (JSON: "
                   "channels, cases, fixed; default: every unsupported node translation, every joint branch "
                   "rotation, the model's load cases)")
    dd = _core.DESIGN_DEFAULTS  # the core's defaults, stated once
    s.add_argument("--sensors", type=int, default=dd["sensors"], help="gauges (translations) to place (default: "
                   f"{dd['sensors']})")
    s.add_argument("--inclinometers", type=int, default=dd["inclinometers"], help="inclinometers (rotations) to "
                   f"place (default: {dd['inclinometers']})")
    s.add_argument("--cases", type=int, default=dd["cases"], help=f"load cases to run (default: {dd['cases']})")
    s.add_argument("--goal", default=dd["goal"], choices=["identify", "discriminate", "both"],
                   help="identify: the joint springs; discriminate: tell the diagnosis' effect families apart "
                        "(maximin separation with the joints refitted); both: the compound of the two")
    s.add_argument("--alpha", type=float, default=dd["alpha"], help="level at which two families count as "
                   f"separable (discriminate, both; default: {dd['alpha']})")
    s.add_argument("--criterion", default=dd["criterion"], choices=["D", "A", "E", "MV"],
                   help="D: ln det of the Fisher information of ln k; A: its trace of the inverse; E: its "
                        "smallest eigenvalue; MV: its largest diagonal entry of the inverse (the worst spring)")
    s.add_argument("--noise", type=float, default=dd["noise"], help="relative sigma of a reading, as simulate "
                   f"--noise (default: {dd['noise']})")
    s.add_argument("--floor", type=_floor_arg, default=dd["floor"], metavar="T[,R]",
                   help="absolute floor on sigma: T for translations (m), R for rotations (rad) "
                        f"(default: {','.join(map(str, dd['floor']))})")
    s.add_argument("--target", type=float, default=dd["target"], help="target on every spring's predicted std of "
                   f"ln k (default: {dd['target']})")
    s.add_argument("--compare", metavar="LAYOUT.json", help="a layout (JSON: channels, cases) evaluated beside "
                   "the design")
    s.add_argument("--out", help="PLAN.json to write (stdout when omitted)")
    s.add_argument("--model-out", metavar="PLAN.model.json", help="also write the model with the chosen load "
                   "cases and a sensor set 'design'")
    s.add_argument("--html", metavar="PLAN.html", help="also write the plan as a self-contained HTML page")
    _solver_args(s)
    s.set_defaults(func=_cmd_design)
    s = _command(sub, "demo", help="run the main job on the bundled cube (walk-through on stdout)")
    s.set_defaults(func=_cmd_demo)
    s = _command(sub, "study", help="run a study (coverage, sweep, diagnosis) from a SPEC.toml on Dask "
                 "(docs/studies.md)")
    s.add_argument("spec", metavar="SPEC.toml", help="the study spec: kind, seeds, output (JSON lines), model and "
                   "settings (docs/studies.md)")
    s.add_argument("--scheduler", default="local",
                   help="local: a Dask LocalCluster on this machine (worker processes, one per core); "
                        "tcp://HOST:8786: a running Dask cluster's scheduler; sync: in this process, without Dask")
    s.add_argument("--workers", type=int, help="worker processes of the local cluster (default: one per core)")
    s.add_argument("--chunk", type=int, help="study tasks per Dask task (default: up to 32, at least 4 chunks per "
                   "worker)")
    s.add_argument("--out", help="the summary JSON to write (stdout when omitted); the rows go to the spec's "
                   "output file")
    s.set_defaults(func=_cmd_study)
    from .reproduce import STUDIES

    assert set(_REPRODUCE_STUDIES) == {*STUDIES, "all"}
    s = _command(sub, "reproduce", help="reproduce the paper's tables and figures (sections VI-VII)",
                 epilog="studies:\n" + "\n".join(f"  {k:9s} {v}" for k, v in _REPRODUCE_STUDIES.items())
                 + '\nfigures need matplotlib: pip install "flexjoint[plot]"; without it the tables are written')
    s.add_argument("study", choices=list(_REPRODUCE_STUDIES), metavar="STUDY",
                   help="one of: " + ", ".join(_REPRODUCE_STUDIES) + " (listed below)")
    s.add_argument("--out", required=True, help="directory for the Markdown/CSV tables and PNG plots")
    s.add_argument("--seed", type=int, default=1, help="seed of the simulated measurements")
    s.add_argument("--fast", action="store_true", help="reduced run (fewer seeds and load-case counts)")
    s.set_defaults(func=_cmd_reproduce)
    _checked_integers(p)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        outputs, inputs = _paths(args)
        refuse_overwrite(outputs, inputs)  # before any work
        check_writable(outputs)
        return args.func(args)
    except FlexjointError as e:
        print(f"flexjoint: error: {type(e).__name__}: {e}", file=sys.stderr)
        return 2
    except (OSError, ValueError) as e:  # files that cannot be opened or written, malformed JSON
        print(f"flexjoint: error: {type(e).__name__}: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
