"""The ``flexjoint`` command line. MODEL is a model file or a bundled example's name."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from . import analysis, frame
from .errors import FlexjointError


def _cmd_info(args) -> int:
    model = frame.load(args.model)
    info = frame.info(model)
    if args.json:
        out = {k: info[k] for k in ("nodes", "elements", "dofs", "load_cases")}
        out["joints"] = [
            {k: j[k] for k in ("id", "node", "branches", "model", "parameters")} for j in info["joints"]
        ]
        print(json.dumps(out))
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
    model = frame.load(args.model)
    text = analysis.responses_csv(model, sensors=args.sensors)
    if args.out:
        with open(args.out, "w", encoding="utf-8") as f:
            f.write(text)
        print(f"wrote {args.out}")
    else:
        sys.stdout.write(text)
    return 0


def _cmd_export(args) -> int:
    model = frame.example(args.name)
    with open(args.out, "w", encoding="utf-8") as f:
        f.write(model.to_json())
    print(f"wrote {args.out}")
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
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="flexjoint", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("info", help="print model counts")
    s.add_argument("model")
    s.add_argument("--json", action="store_true", help="print a JSON object")
    s.set_defaults(func=_cmd_info)
    s = sub.add_parser("solve", help="static solve; write the responses CSV")
    s.add_argument("model")
    s.add_argument("--out", help="CSV file to write (stdout when omitted)")
    s.add_argument("--sensors", help="sensor-set name (every DOF when omitted)")
    s.set_defaults(func=_cmd_solve)
    s = sub.add_parser("export", help="write a bundled example as a model file")
    s.add_argument("name", choices=frame.EXAMPLES)
    s.add_argument("--out", required=True)
    s.set_defaults(func=_cmd_export)
    s = sub.add_parser("demo", help="run the main job on the bundled cube")
    s.set_defaults(func=_cmd_demo)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except FlexjointError as e:
        print(f"flexjoint: error: {type(e).__name__}: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
