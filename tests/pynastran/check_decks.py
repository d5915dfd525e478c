"""Every deck flexjoint exports, read by pyNastran (an independent reader) with cross-referencing,
and its joint matrices rebuilt from pyNastran's parse against ``Model.joint_stiffness``.

Two steps in two environments (pyNastran 1.4.1 pins numpy < 2, flexjoint's tests run on numpy 2):

    python tests/pynastran/check_decks.py export DIR        # flexjoint's environment
    PYN/bin/python tests/pynastran/check_decks.py check DIR # pyNastran's (no flexjoint import)

``export`` writes, per case (cube, car, coupled, identified, offsets, kt), ``NAME.bdf`` and
``NAME.json``: each joint's branch GRIDs (from the deck's comments) and its 3n x 3n rotational
stiffness K_J (``Model.joint_stiffness`` at the parameters written). ``check`` reads each deck with
``BDF.read_bdf(xref=True, punch=True)`` and rebuilds K_J from the parsed cards: the CELAS2 springs
between branch rotations (uncoupled joints) or the GENEL's [[K, -KS], [-SᵀK, SᵀKS]] on its UI + UD
lists (coupled joints), and compares them to 1e-12 of the largest entry. tests/python/test_pynastran_peer.py runs both steps when
``FLEXJOINT_PYNASTRAN_PYTHON`` names pyNastran's interpreter (``.ci/run`` sets it)."""

from __future__ import annotations

import json
import os
import re
import sys

CASES = ("cube", "car", "coupled", "identified", "offsets", "kt")
RTOL = 1e-12  # of the largest entry: the written reals are Python's repr where it fits 16 characters


def _models():
    import flexjoint as fj

    cube = fj.example("cube")
    yield "cube", cube, None
    yield "car", fj.example("car"), None
    yield "coupled", fj.with_joint_model(cube, "coupled"), None
    meas = fj.simulate(cube, seed=3, cases=8)
    yield "identified", cube, fj.result_json(cube, fj.identify(cube, meas))
    d = json.loads(cube.to_json())
    d["joints"][0]["offsets"] = [[0.004, -0.02, 0.003], [-0.03, 0.005, -0.002], [0.002, -0.003, -0.015]]
    yield "offsets", fj.Model.from_json(json.dumps(d), "cube offsets"), None
    d = json.loads(cube.to_json())
    d["joints"][0]["kt"] = [[2e7, 3e7, 4e7], [5e7, 6e7, 7e7], [8e7, 9e7, 1e8]]
    yield "kt", fj.Model.from_json(json.dumps(d), "cube kt"), None


def export(out: str) -> None:
    import numpy as np
    from flexjoint import interop
    from flexjoint.interop._common import with_result

    os.makedirs(out, exist_ok=True)
    for name, model, result in _models():
        deck = interop.to_bdf(model, result)
        written = with_result(model, result) if result is not None else model
        doc = json.loads(written.to_json())
        grids = {}
        for m in re.finditer(r'^\$ joint (\S+) node \d+ branch (\d+) element \d+: GRID (\d+)$', deck, re.MULTILINE):
            grids.setdefault(json.loads(m.group(1)), {})[int(m.group(2))] = int(m.group(3))
        joints = []
        for ji, jt in enumerate(doc["joints"]):
            K = np.asarray(written.joint_stiffness(ji, np.asarray(jt["parameters"], dtype=float)))
            g = grids[jt["id"]]
            joints.append({"id": jt["id"], "model": jt["model"], "grids": [g[b] for b in sorted(g)],
                           "K_J": K.tolist()})
        with open(os.path.join(out, f"{name}.bdf"), "w", encoding="utf-8") as f:
            f.write(deck)
        with open(os.path.join(out, f"{name}.json"), "w", encoding="utf-8") as f:
            json.dump({"joints": joints}, f)


def _rebuilt(bdf, joint):
    """K_J of ``joint`` (its branch GRIDs' rotations, in order) from pyNastran's parsed cards."""
    import numpy as np

    grids = joint["grids"]
    n = len(grids)
    index = {(g, c): 3 * b + (c - 4) for b, g in enumerate(grids) for c in (4, 5, 6)}
    K = np.zeros((3 * n, 3 * n))
    for e in bdf.elements.values():
        if e.type == "CELAS2":
            a, b = e.node_ids
            ia, ib = index.get((a, e.c1)), index.get((b, e.c2))
            if ia is None or ib is None:
                continue  # another joint's spring, or a translational one (kt)
            K[ia, ia] += e.k
            K[ib, ib] += e.k
            K[ia, ib] -= e.k
            K[ib, ia] -= e.k
        elif e.type == "GENEL":
            dofs = [(int(g), int(c)) for g, c in [*e.ul.tolist(), *e.ud.tolist()]]
            if not all(d in index for d in dofs):
                continue
            m, d = len(e.ul), len(e.ud)
            Kc = np.zeros((m, m))
            it = iter(np.asarray(e.k, dtype=float))
            for j in range(m):
                for i in range(j, m):
                    Kc[i, j] = Kc[j, i] = next(it)
            S = np.asarray(e.s, dtype=float).reshape(m, d)
            KS = Kc @ S
            Ke = np.block([[Kc, -KS], [-KS.T, S.T @ KS]])
            idx = [index[x] for x in dofs]
            K[np.ix_(idx, idx)] += Ke
    return K


def check(directory: str) -> list[str]:
    import numpy as np
    from pyNastran.bdf.bdf import BDF

    failures = []
    for name in CASES:
        bdf = BDF(debug=False)
        bdf.read_bdf(os.path.join(directory, f"{name}.bdf"), xref=True, punch=True)
        with open(os.path.join(directory, f"{name}.json"), encoding="utf-8") as f:
            expected = json.load(f)
        for jt in expected["joints"]:
            want = np.asarray(jt["K_J"])
            got = _rebuilt(bdf, jt)
            err = np.max(np.abs(got - want)) / np.max(np.abs(want))
            status = "ok" if err <= RTOL else "FAILED"
            print(f"{name}: joint {jt['id']} ({jt['model']}): max |K_J(pyNastran) - K_J| / max |K_J| = {err:.2e} "
                  f"{status}")
            if err > RTOL:
                failures.append(f"{name} joint {jt['id']}: {err:.2e}")
    return failures


def main(argv) -> int:
    if len(argv) != 3 or argv[1] not in ("export", "check"):
        print(__doc__, file=sys.stderr)
        return 2
    if argv[1] == "export":
        export(argv[2])
        return 0
    failures = check(argv[2])
    if failures:
        print("pyNastran disagrees: " + "; ".join(failures), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
