"""``flexjoint export --format bdf`` / ``flexjoint.interop.to_bdf``: the deck is parsed back by a
small independent large-field reader (below; no pyNastran) and checked against the core:

* the joint's springs: the stiffness the deck puts on the branch rotations (CELAS2 between the
  branch GRIDs for the uncoupled model; GENEL [[K, -KS], [-S^T K, S^T K S]] for the coupled one)
  equals ``Model.joint_stiffness`` (K_J), to 1e-11 relative to max |K_J| (16-character fields
  carry 12 significant digits);
* the loads: FORCE/MOMENT of each SID equal the core's load matrix ``Model.loads()`` at every
  DOF, to 1e-11 relative;
* the model's cards: one GRID per node plus one per extra joint branch, one CBAR per element on
  the branch's own GRID at a joint, SPC1 on the clamped node."""

import json
import re
import subprocess
import sys

import flexjoint as fj
import numpy as np
import pytest
from flexjoint import interop

# The exporter writes bulk data only (no case control): the import applies every SPC set and says so.
BULK_ONLY_SPC = "no case control: every SPC/SPC1 set of the deck is applied (1)"

RTOL = 1e-11
DOFS = ("ux", "uy", "uz", "rx", "ry", "rz")


def _real(text):
    """A Nastran real: Python syntax, or a mantissa with an implicit exponent (1.5+3, -2.0-4)."""
    t = text.strip()
    m = re.fullmatch(r"([+-]?[0-9.]+)([+-][0-9]+)", t)
    return float(f"{m.group(1)}e{m.group(2)}") if m else float(t)


def read_deck(text):
    """[(card name, [fields 2..]), ...] of a large-field deck, and its comment lines."""
    cards, comments = [], []
    for line in text.splitlines():
        if line.startswith("$"):
            comments.append(line)
            continue
        if not line.strip():
            continue
        head = line[:8].strip()
        cells = [line[8 + 16 * i:8 + 16 * (i + 1)].strip() for i in range(4)]
        if head == "*":
            cards[-1][1].extend(cells)
        else:
            assert head.endswith("*"), line
            cards.append((head[:-1], cells))
    return cards, comments


def _joint_grids(comments):
    """{(joint id, branch number 1..n): GRID} from the deck's joint comments."""
    out = {}
    for c in comments:
        m = re.fullmatch(r"\$ joint (\S+) node \d+ branch (\d+) element \d+: GRID (\d+)", c)
        if m:
            out[(json.loads(m.group(1)), int(m.group(2)))] = int(m.group(3))
    return out


def _joint_stiffness_from_deck(cards, grids, jid, n):
    """The 3n x 3n stiffness the deck's CELAS2 and GENEL put on the joint's branch rotations."""
    where = {(grids[(jid, b + 1)], 4 + c): 3 * b + c for b in range(n) for c in range(3)}
    K = np.zeros((3 * n, 3 * n))
    for name, f in cards:
        if name == "CELAS2" and len(f) > 5 and f[4] and f[5]:
            a, b = (int(f[2]), int(f[3])), (int(f[4]), int(f[5]))
            if a in where and b in where:
                k = _real(f[1])
                i, j = where[a], where[b]
                K[i, i] += k
                K[j, j] += k
                K[i, j] -= k
                K[j, i] -= k
        if name == "GENEL":
            vals = [v for v in f[2:]]
            iu, ik, is_ = vals.index("UD"), vals.index("K"), vals.index("S")
            ui = [v for v in vals[:iu] if v]
            ud = [v for v in vals[iu + 1:ik] if v]
            kv = [_real(v) for v in vals[ik + 1:is_] if v]
            sv = [_real(v) for v in vals[is_ + 1:] if v]
            di = [where[(int(ui[2 * p]), int(ui[2 * p + 1]))] for p in range(len(ui) // 2)]
            dd = [where[(int(ud[2 * p]), int(ud[2 * p + 1]))] for p in range(len(ud) // 2)]
            m, nd = len(di), len(dd)
            Kc = np.zeros((m, m))
            it = iter(kv)
            for j in range(m):
                for i in range(j, m):
                    Kc[i, j] = Kc[j, i] = next(it)
            S = np.array(sv).reshape(m, nd)
            full = np.block([[Kc, -Kc @ S], [-S.T @ Kc, S.T @ Kc @ S]])
            idx = di + dd
            K[np.ix_(idx, idx)] += full
    return K


def _distinct(example="cube"):
    """The example with nine distinct springs, so that a mix-up of branch, pair or axis fails."""
    d = json.loads(fj.example(example).to_json())
    d["joints"][0]["parameters"] = [1e4 * (0.5 + 0.3 * i) for i in range(9)]
    return fj.Model.from_json(json.dumps(d))


@pytest.mark.parametrize("kind", ["uncoupled", "coupled"])
@pytest.mark.parametrize("example", ["cube", "car"])
def test_joint_stiffness_of_the_deck_is_K_J(example, kind):
    base = _distinct(example)
    m = fj.with_joint_model(base, kind)
    if kind == "coupled":  # a full K_c with every coupling term non-zero
        d = json.loads(m.to_json())
        for jt in d["joints"]:
            n = len(jt["branches"])
            mm = 3 * n - 3
            rng = np.random.default_rng(7)
            a = rng.normal(size=(mm, mm))
            kc = 1e4 * (a @ a.T / mm + np.eye(mm))
            jt["parameters"] = [float(kc[i, j]) for i in range(mm) for j in range(i, mm)]
        m = fj.Model.from_json(json.dumps(d))
    cards, comments = read_deck(interop.to_bdf(m))
    grids = _joint_grids(comments)
    names = {c for c, _ in cards}
    assert ("GENEL" in names) == (kind == "coupled")
    for j, jid in enumerate(m.joint_ids):
        n = len(json.loads(m.info_json())["joints"][j]["branches"])
        KJ = np.asarray(m.joint_stiffness(j, m.nominal_parameters()[j]))
        K = _joint_stiffness_from_deck(cards, grids, jid, n)
        assert np.max(np.abs(K - KJ)) <= RTOL * np.max(np.abs(KJ)), np.max(np.abs(K - KJ))


def test_model_cards_and_loads(tmp_path):
    m = _distinct()
    d = json.loads(m.to_json())
    out = tmp_path / "cube.bdf"
    r = subprocess.run([sys.executable, "-m", "flexjoint.cli", "export", "cube", "--format", "bdf", "--out",
                        str(out)], check=False, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    cards, comments = read_deck(out.read_text())
    grids = _joint_grids(comments)
    jt = d["joints"][0]
    n = len(jt["branches"])
    count = {}
    for c, _ in cards:
        count[c] = count.get(c, 0) + 1
    assert count["GRID"] == len(d["nodes"]) + n - 1
    assert count["CBAR"] == len(d["elements"])
    assert count["PBAR"] == count["MAT1"] == len(d["sections"])
    grid_of_branch = {e: grids[(jt["id"], k + 1)] for k, e in enumerate(jt["branches"])}
    for c, f in cards:
        if c == "CBAR":
            e = next(x for x in d["elements"] if x["id"] == int(f[0]))
            want = [grid_of_branch[e["id"]] if nd == jt["node"] else nd for nd in e["nodes"]]
            assert [int(f[2]), int(f[3])] == want
    spc = [(f[1], int(f[2])) for c, f in cards if c == "SPC1"]
    assert spc == [("123456", d["supports"][0]["node"])]
    # Loads: deck vs the core's load matrix, DOF by DOF.
    F = np.asarray(fj.example("cube").loads())
    index = {lab: i for i, lab in enumerate(m.dof_labels())}
    label_of_grid = {g: (jt["node"], jt["branches"][k - 1]) for (_, k), g in grids.items()}
    G = np.zeros_like(F)
    for c, f in cards:
        if c in ("FORCE", "MOMENT"):
            sid, g, scale = int(f[0]), int(f[1]), _real(f[3])
            node, branch = label_of_grid.get(g, (g, None))
            for q in range(3):
                dof = DOFS[q + (3 if c == "MOMENT" else 0)]
                b = branch if c == "MOMENT" and node == jt["node"] else None
                G[index[(node, b, dof)], sid - 1] += scale * _real(f[4 + q])
    assert np.max(np.abs(G - F)) <= RTOL * np.max(np.abs(F))


def test_rigid_springs_refused():
    d = json.loads(fj.example("cube").to_json())
    d["joints"][0]["rigid"] = ["kx12"]
    d["joints"][0]["parameters"] = d["joints"][0]["parameters"][1:]
    m = fj.Model.from_json(json.dumps(d))
    with pytest.raises(fj.JointError, match="rigid springs"):
        interop.to_bdf(m)


def _solve_deck_in_opensees(cards, case_sid):
    """The deck interpreted by Nastran's definitions and solved in OpenSeesPy (uncoupled joints:
    CELAS2 and RBE2 only): {GRID: 6 displacements} under load set ``case_sid``.

    CBAR: v lies in the element's x-y plane (plane 1), so OpenSees' vecxz (in the x-z plane) is
    x × v; I1 (plane 1, about z) is OpenSees' Iz and I2 its Iy; K1, K2 scale A to the shear
    areas; WA/WB (OFFT GGG) are global rigid end offsets (-jntOffset). RBE2: GN independent,
    CM on every GMi (equalDOF). CELAS2 between components C1 and C2 (basic = global axes), or to
    ground when G2 is blank. SPC1: fix. FORCE/MOMENT: F·(N1, N2, N3) at G."""
    import openseespy.opensees as ops

    def ints(f, i):
        return int(f[i]) if i < len(f) and f[i] else None

    grids = {int(f[0]): [_real(v) for v in f[2:5]] for c, f in cards if c == "GRID"}
    mats = {int(f[0]): (_real(f[1]), _real(f[2])) for c, f in cards if c == "MAT1"}
    props = {int(f[0]): f for c, f in cards if c == "PBAR"}
    ops.wipe()
    ops.model("basic", "-ndm", 3, "-ndf", 6)
    for g, p in grids.items():
        ops.node(g, *p)
    tag = max(grids) + 1
    fix = {}
    for c, f in cards:
        if c == "SPC1":
            for g in [int(v) for v in f[2:] if v]:
                for comp in f[1]:
                    fix.setdefault(g, [0] * 6)[int(comp) - 1] = 1
    ele = 10 ** 6
    for c, f in cards:
        if c == "CBAR":
            eid, pid, ga, gb = (int(v) for v in f[:4])
            v = np.array([_real(x) for x in f[4:7]])
            w = [(_real(x) if x else 0.0) for x in (f[10:16] + [""] * 6)[:6]] if len(f) > 10 else [0.0] * 6
            a = np.array(grids[ga]) + w[:3]
            b = np.array(grids[gb]) + w[3:]
            x = (b - a) / np.linalg.norm(b - a)
            vecxz = np.cross(x, v)
            p = props[pid]
            E, G = mats[int(p[1])]
            A, I1, I2, J = (_real(p[i]) for i in (2, 3, 4, 5))
            k1 = _real(p[16]) if len(p) > 16 and p[16] else None
            k2 = _real(p[17]) if len(p) > 17 and p[17] else None
            ops.geomTransf("Linear", eid, *vecxz, "-jntOffset", *w)
            if k1 is None:
                ops.element("elasticBeamColumn", eid, ga, gb, A, E, G, J, I2, I1, eid)
            else:
                ops.element("ElasticTimoshenkoBeam", eid, ga, gb, E, G, A, J, I2, I1, k1 * A, k2 * A, eid)
        elif c == "CELAS2":
            k, g1, c1, g2, c2 = _real(f[1]), int(f[2]), int(f[3]), ints(f, 4), ints(f, 5)
            if g2 is None:
                g2, c2 = tag, c1
                ops.node(tag, *grids[g1])
                fix[tag] = [1] * 6
                tag += 1
                g1, g2 = g2, g1
            assert c1 == c2, "a spring between two different components is not used by flexjoint's writer"
            ops.uniaxialMaterial("Elastic", ele, k)
            ops.element("zeroLength", ele, g1, g2, "-mat", ele, "-dir", c1)
            ele += 1
    for g, flags in fix.items():
        ops.fix(g, *flags)
    for c, f in cards:
        if c == "RBE2":
            gn, cm = int(f[1]), [int(x) for x in f[2]]
            for g in [int(v) for v in f[3:] if v]:
                ops.equalDOF(gn, g, *cm)
        elif c == "GENEL":
            raise AssertionError("GENEL has no OpenSees peer here")
    ops.timeSeries("Linear", 1)
    ops.pattern("Plain", 1, 1)
    for c, f in cards:
        if c in ("FORCE", "MOMENT") and int(f[0]) == case_sid:
            s = _real(f[3])
            vals = [s * _real(x) for x in f[4:7]]
            ops.load(int(f[1]), *(vals + [0.0] * 3 if c == "FORCE" else [0.0] * 3 + vals))
    ops.system("FullGeneral")
    ops.constraints("Transformation")
    ops.numberer("RCM")
    ops.algorithm("Linear")
    ops.integrator("LoadControl", 1.0)
    ops.analysis("Static")
    assert ops.analyze(1) == 0
    out = {g: np.array(ops.nodeDisp(g)) for g in grids}
    ops.wipe()
    return out


def _peer_model(timoshenko):
    """The cube with kt, default orientations on every other element, ground springs, and either
    rigid offsets or Timoshenko sections (Iy != Iz, Asy != Asz): not both, because OpenSees'
    ElasticTimoshenkoBeam ignores -jntOffset."""
    d = json.loads(_distinct().to_json())
    jt = d["joints"][0]
    jt["kt"] = [[2e7, 3e7, 4e7], [5e7, 6e7, 7e7], [8e7, 9e7, 1e8]]
    if timoshenko:
        for s in d["sections"]:
            s["Iz"] = 2.0 * s["Iy"]
            s["Asy"], s["Asz"] = 0.5 * s["A"], 0.7 * s["A"]
    else:
        jt["offsets"] = [[0.01, -0.02, 0.005], [0.0, 0.015, -0.01], [-0.012, 0.0, 0.02]]
    for e in d["elements"][::2]:
        e.pop("orientation", None)
    d["supports"].append({"node": d["nodes"][-1]["id"], "springs": [{"dof": "uz", "k": 3e5}, {"dof": "rx", "k": 2e4}]})
    return fj.Model.from_json(json.dumps(d))


@pytest.mark.parametrize("which", ["cube-offsets", "cube-timoshenko", "car"])
def test_deck_solved_by_opensees_matches_flexjoint(which):
    """The whole deck (uncoupled joint) read by Nastran's card definitions and solved in
    OpenSeesPy gives flexjoint's displacements, to 1e-8 relative per load case (as the peer
    test). Cube variants (:func:`_peer_model`): kt, default orientations, ground springs, and
    offsets (WA/WB) or Timoshenko sections (K1, K2)."""
    m = _distinct("car") if which == "car" else _peer_model(which == "cube-timoshenko")
    cards, comments = read_deck(interop.to_bdf(m))
    grids = _joint_grids(comments)
    joints = {j["node"]: j for j in json.loads(m.info_json())["joints"]}
    U = np.asarray(m.solve()["displacements"])
    labels = m.dof_labels()
    for k in range(min(U.shape[1], 6)):
        disp = _solve_deck_in_opensees(cards, k + 1)
        got = np.empty(len(labels))
        for i, (node, branch, dof) in enumerate(labels):
            g = node
            if branch is not None and node in joints:
                jt = joints[node]
                g = grids[(jt["id"], jt["branches"].index(branch) + 1)]
            got[i] = disp[g][DOFS.index(dof)]
        scale = np.max(np.abs(got))
        err = np.max(np.abs(U[:, k] - got))
        assert scale > 0 and err <= 1e-8 * scale, f"case {k + 1}: relative {err / scale:.3e}"


def test_cli_bdf_with_a_coupled_result_and_bad_results(tmp_path):
    """export --result of a coupled identification: the GENEL carries the identified K_c (its
    stiffness is K_J of the identified parameters); a damaged or foreign result is a named error
    (exit 2, no traceback, nothing written)."""
    cube = fj.example("cube")
    coupled = fj.with_joint_model(cube, "coupled")
    meas = fj.simulate(cube, "joint", noise=0.05, seed=2, cases=12)
    res = fj.identify(coupled, meas)
    rpath = tmp_path / "coupled.json"
    rpath.write_text(json.dumps(fj.result_json(coupled, res)))
    out = tmp_path / "cube.bdf"
    cmd = [sys.executable, "-m", "flexjoint.cli", "export", "cube", "--format", "bdf", "--out", str(out)]
    r = subprocess.run([*cmd, "--result", str(rpath)], check=False, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    cards, comments = read_deck(out.read_text())
    values = np.asarray(res["values"], dtype=float)
    KJ = np.asarray(coupled.joint_stiffness(0, values))
    K = _joint_stiffness_from_deck(cards, _joint_grids(comments), coupled.joint_ids[0], 3)
    assert np.max(np.abs(K - KJ)) <= RTOL * np.max(np.abs(KJ))
    assert np.max(np.abs(KJ - coupled.joint_stiffness(0, coupled.nominal_parameters()[0]))) > 1e-3 * np.max(np.abs(KJ))
    out.unlink()
    bad = tmp_path / "bad.json"
    for text, err in (("{not json", "FileFormatError"), (json.dumps({"joints": {"J9": {"model": "uncoupled",
                      "parameters": {}}}}), "JointError")):
        bad.write_text(text)
        r = subprocess.run([*cmd, "--result", str(bad)], check=False, capture_output=True, text=True)
        assert r.returncode == 2 and err in r.stderr and "Traceback" not in r.stderr, r.stderr
        assert not out.exists()


@pytest.mark.parametrize("which", ["cube", "car", "cube-coupled", "cube-offsets-springs"])
def test_round_trip_bdf_import(which, tmp_path):
    """model -> export --format bdf -> import -> the same model: node, element, joint and load
    counts, DOF labels, joint parameters (1e-11: 12-digit fields) and every displacement of every
    load case (1e-10 relative to the case's largest)."""
    if which == "car":
        m = _distinct("car")
    elif which == "cube-coupled":
        m = fj.with_joint_model(_distinct(), "coupled")
    elif which == "cube-offsets-springs":
        d = json.loads(_distinct().to_json())
        d["joints"][0]["offsets"] = [[0.01, -0.02, 0.005], [0.0, 0.015, -0.01], [-0.012, 0.0, 0.02]]
        d["supports"].append({"node": d["joints"][0]["node"], "fixed": ["rz"], "springs": [{"dof": "rx", "k": 2e4}]})
        d["supports"].append({"node": 8, "springs": [{"dof": "uz", "k": 3e5}]})
        m = fj.Model.from_json(json.dumps(d))
    else:
        m = _distinct()
    deck = tmp_path / "m.bdf"
    deck.write_text(interop.to_bdf(m))
    out = tmp_path / "m.json"
    r = subprocess.run([sys.executable, "-m", "flexjoint.cli", "import", str(deck), "--out", str(out)],
                       check=False, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    # every card of the exporter's deck is understood; the one note says which SPC sets a deck
    # without case control (bulk data to INCLUDE) was given: all (issue 25 item 8)
    assert [ln for ln in r.stderr.splitlines() if ln.startswith("note:")] == [f"note: {BULK_ONLY_SPC}"], r.stderr
    m2 = fj.load(str(out))
    a, b = json.loads(m.to_json()), json.loads(m2.to_json())
    for key in ("nodes", "elements", "joints", "load_cases"):
        assert len(a[key]) == len(b[key])
    assert m.dof_labels() == m2.dof_labels()
    assert m.case_names == m2.case_names
    assert m.joint_ids == m2.joint_ids  # from the exporter's comments
    assert [s["id"] for s in a["sections"]] == [s["id"] for s in b["sections"]]
    for p, q in zip(m.nominal_parameters(), m2.nominal_parameters()):
        assert np.max(np.abs(p - q)) <= RTOL * np.max(np.abs(p))
    U, U2 = np.asarray(m.solve()["displacements"]), np.asarray(m2.solve()["displacements"])
    scale = np.max(np.abs(U), axis=0)
    assert np.all(np.max(np.abs(U - U2), axis=0) <= 1e-10 * scale)


def test_import_refuses_what_it_cannot_represent(tmp_path):
    """kt joints round-trip (translational CELAS2 to the centre GRID); an undefined coordinate
    system is refused, an unknown card without stiffness noted."""
    d = json.loads(_distinct().to_json())
    d["joints"][0]["kt"] = [[2e7, 3e7, 4e7], [5e7, 6e7, 7e7], [8e7, 9e7, 1e8]]
    m = fj.Model.from_json(json.dumps(d))
    m2, notes = interop.from_bdf(interop.to_bdf(m))
    assert notes == [BULK_ONLY_SPC] and m2.dof_labels() == m.dof_labels()
    assert json.loads(m2.to_json())["joints"][0]["kt"] == d["joints"][0]["kt"]
    U, U2 = np.asarray(m.solve()["displacements"]), np.asarray(m2.solve()["displacements"])
    assert np.max(np.abs(U - U2)) <= 1e-10 * np.max(np.abs(U))
    text = interop.to_bdf(_distinct())
    bad = text.replace("GRID*   1                               0.0", "GRID*   1               5               0.0", 1)
    assert bad != text
    with pytest.raises(fj.FileFormatError, match="coordinate system 5 is not in the deck"):
        interop.from_bdf(bad)
    _, notes = interop.from_bdf(text + "CONM2   99      1               1.0\n")
    assert notes == [BULK_ONLY_SPC, f"not imported: CONM2 99 (line {len(text.splitlines()) + 1})"]
    deck = tmp_path / "bad.bdf"
    deck.write_text(bad)
    r = subprocess.run([sys.executable, "-m", "flexjoint.cli", "import", str(deck)], check=False,
                       capture_output=True, text=True)
    assert r.returncode == 2 and "FileFormatError" in r.stderr and "Traceback" not in r.stderr


def test_import_reads_free_field_and_small_field():
    """The same deck re-written in free-field format (commas, continuation lines starting with
    ``+``) and, for its GRID cards, small-field format imports to the same model."""
    m = _distinct()
    text = interop.to_bdf(m)
    cards, comments = read_deck(text)
    lines = [*comments]
    for name, f in cards:
        f = list(f)
        while f and not f[-1]:
            f.pop()
        if name == "GRID" and all(len(x) <= 8 for x in f):
            lines.append(name.ljust(8) + "".join(x.rjust(8) for x in f))
            continue
        first, rest = f[:8], f[8:]
        lines.append(",".join([name, *first]))
        for i in range(0, len(rest), 8):
            lines.append(",".join(["+", *rest[i:i + 8]]))
    m2, notes = interop.from_bdf("\n".join(lines) + "\n")
    assert notes == [BULK_ONLY_SPC]
    assert m2.dof_labels() == m.dof_labels()
    U, U2 = np.asarray(m.solve()["displacements"]), np.asarray(m2.solve()["displacements"])
    assert np.max(np.abs(U - U2)) <= 1e-10 * np.max(np.abs(U))


def test_import_of_damaged_decks_gives_named_errors():
    """Deleted lines and mangled fields of a deck: a model, or a flexjoint error, never another
    exception (300 seeded damages)."""
    text = interop.to_bdf(_distinct())
    lines = text.splitlines()
    rng = np.random.default_rng(11)
    outcomes = {"model": 0, "error": 0}
    for _ in range(300):
        ls = list(lines)
        i = int(rng.integers(len(ls)))
        if rng.random() < 0.5:
            del ls[i]
        else:
            col = int(rng.integers(8, max(9, len(ls[i]))))
            ls[i] = ls[i][:col] + rng.choice(["x", "-1", "", "0", "1e999", "99999"]) + ls[i][col + 1:]
        try:
            interop.from_bdf("\n".join(ls) + "\n")
            outcomes["model"] += 1
        except fj.FlexjointError:
            outcomes["error"] += 1
    assert outcomes["error"] > 0 and outcomes["model"] > 0


def test_hostile_ids_round_trip():
    """Section and joint ids with spaces, quotes and a line break stay in their comments."""
    d = json.loads(_distinct().to_json())
    d["sections"][0]["id"] = 'a b"\nGRID    99'
    for e in d["elements"]:
        e["section"] = d["sections"][0]["id"]
    d["joints"][0]["id"] = "J 7\n$"
    m = fj.Model.from_json(json.dumps(d))
    m2, notes = interop.from_bdf(interop.to_bdf(m))
    assert notes == [BULK_ONLY_SPC]
    assert m2.joint_ids == m.joint_ids
    assert json.loads(m2.to_json())["sections"][0]["id"] == d["sections"][0]["id"]


def test_ids_beyond_nastran_and_opensees_are_refused():
    d = json.loads(_distinct().to_json())
    big = 10**12
    for n in d["nodes"]:
        if n["id"] == 8:
            n["id"] = big
    for e in d["elements"]:
        e["nodes"] = [big if x == 8 else x for x in e["nodes"]]
    for case in d["load_cases"]:
        for ld in case["loads"]:
            if ld["node"] == 8:
                ld["node"] = big
    for sets in d["sensors"].values():
        for lab in sets:
            if lab["node"] == 8:
                lab["node"] = big
    m = fj.Model.from_json(json.dumps(d))
    with pytest.raises(fj.ModelError, match="Nastran"):
        interop.to_bdf(m)
    with pytest.raises(fj.ModelError, match="OpenSees"):
        interop.to_opensees(m)


def test_every_real_written_has_a_decimal_point():
    """issue 25 item 9: Nastran reads a real only with a decimal point: 4e-09 (in every cube deck)
    is written 4.e-09, and a value that needs Nastran's implicit exponent keeps its point too. Every
    real field of every exported deck has one, and each reads back to the same float."""
    from flexjoint.interop.bdf import _f16

    assert _f16(4e-09) == "4.e-09" and _f16(1e300) == "1.e+300" and _f16(-2e-05) == "-2.e-05"
    rng = np.random.default_rng(25)
    values = [4e-09, 1e22, 5e-324, -1e-300, 0.1, 3.0, *(rng.standard_normal(200) * 10.0 ** rng.integers(-300, 300, 200))]
    for x in values:
        t = _f16(x)
        assert len(t) <= 16 and "." in t, (x, t)
        back = float(re.sub(r"(?<=[0-9.])([+-])(?=\d+$)", r"e\1", t))  # Nastran's implicit exponent
        assert back == x or abs(back - x) <= 1e-9 * abs(x), (x, t)  # 16 characters: >= 10 digits
    for name in ("cube", "car"):
        deck = interop.to_bdf(fj.example(name))
        for line in deck.splitlines():
            if line.startswith("$") or not line[:1].strip():
                continue
            for f in (line[8 + 16 * i: 24 + 16 * i].strip() for i in range(4)):
                if re.fullmatch(r"[+-]?\d+[eE+-]\d+|[+-]?\d+e[+-]?\d+", f):
                    raise AssertionError(f"{name}: real without a decimal point {f!r} in {line!r}")


def _genel_lists(fields):
    """The UI, UD, K and S lists of a GENEL's fields (2..) as pyNastran reads them: UI from field
    4, UD from two fields after "UD", K and S from the field after their keyword, each list up to
    the first blank field or keyword (pyNastran's _read_genel_fields_until_char_blank)."""
    up = [f.upper() for f in fields]

    def run(i):
        out = []
        for f in up[i:]:
            if not f or f in ("UD", "K", "Z", "S"):
                break
            out.append(f)
        return out

    return run(2), run(up.index("UD") + 2), run(up.index("K") + 1), run(up.index("S") + 1)


def test_genel_follows_the_reference_layout():
    """issue 25 item 6: the GENEL's UD list started one field early ("UD" then UD1; the layout has
    a blank field after "UD"), which pyNastran cannot read ("cannot reshape array of size 5 into
    shape (2,2)") and the reader accepted too. The writer follows the reference layout, read here
    by pyNastran's rules (tests/python/test_pynastran_peer.py reads it with pyNastran itself); the
    reader follows it as well and refuses the old layout by name."""
    from flexjoint.interop.bdf_cards import read_cards

    m = fj.with_joint_model(fj.example("cube"), "coupled")
    text = interop.to_bdf(m)
    (genel,) = [c for c in read_cards(text, "deck") if c.name == "GENEL"]
    f = genel.fields
    assert f[1] == "" and f[f.index("UD") + 1] == ""
    ui, ud, k, s = _genel_lists(f)
    assert len(ui) == 12 and len(ud) == 6 and len(k) == 6 * 7 // 2 and len(s) == 6 * 3
    assert [int(x) for x in ud[1::2]] == [4, 5, 6]
    m2, _ = interop.from_bdf(text)
    K = np.asarray(m.joint_stiffness(0, m.nominal_parameters()[0]))
    K2 = np.asarray(m2.joint_stiffness(0, m2.nominal_parameters()[0]))
    assert np.max(np.abs(K2 - K)) <= 1e-12 * np.max(np.abs(K))
    # the old layout: UD1 right after "UD" (the blank moved to the end of that logical line)
    i = f.index("UD")
    old = [*f[:i + 1], *f[i + 2:i + 8], "", *f[i + 8:]]
    lines = ["GENEL," + ",".join(old[:8])] + ["+," + ",".join(old[j:j + 8]) for j in range(8, len(old), 8)]
    start = text.index("GENEL*")
    end = text.index("\n", text.index("\n*       S") + 1)
    end = next(k for k in range(end, len(text)) if text[k] == "\n" and not text[k + 1:].startswith("*"))
    bad = text[:start] + "\n".join(lines) + text[end:]
    with pytest.raises(fj.FileFormatError, match=r"GENEL 16: the field after UD must be blank .* export the deck "
                                                  "again"):
        interop.from_bdf(bad)
