"""``flexjoint import`` / ``interop.from_bdf`` on decks it did not write.

pyNastran (1.4.1, the newest release) requires numpy<2, so the decks here are written by a small
independent writer in this file (free-field reals at full precision, small-field integer cards,
CORD2R systems chained through RID, GRIDs in CP/CD systems, forces in a CID system, LOAD
combinations selected by case control), not by the package's exporter. The numbers they are
checked against come from the model the deck was written from (its stiffness K_R, loads and
joint parameters), from NumPy (the Schur complement of a spring star) and from closed forms
(section properties by polygon integration, Saint-Venant and Bredt torsion constants)."""

import json
import math
import subprocess
import sys

import flexjoint as fj
import numpy as np
import pytest
from flexjoint import interop
from flexjoint.interop import bdf_sections

DOFS = ("ux", "uy", "uz", "rx", "ry", "rz")


def _rot(a, b, c):
    ca, sa, cb, sb, cc, sc = math.cos(a), math.sin(a), math.cos(b), math.sin(b), math.cos(c), math.sin(c)
    rz = np.array([[ca, -sa, 0], [sa, ca, 0], [0, 0, 1]])
    ry = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    rx = np.array([[1, 0, 0], [0, cc, -sc], [0, sc, cc]])
    return rz @ ry @ rx


def _free(name, *fields):
    return ",".join([name, *("" if f is None else repr(float(f)) if isinstance(f, float) else str(f)
                             for f in fields)])


def _small(name, *fields):
    cells = ["" if f is None else str(f) for f in fields]
    assert all(len(c) <= 8 for c in cells)
    lines = []
    for i in range(0, max(len(cells), 1), 8):
        lines.append(((name if i == 0 else "+").ljust(8) + "".join(c.rjust(8) for c in cells[i:i + 8])).rstrip())
    return lines


class Writer:
    """Two chained CORD2R (20 on 10 on basic); every odd GRID in CP 20, GRIDs without supports
    and joints in CD 10; the joint a star of coincident GRIDs (RBE2 CM 123 + CELAS2 pairs)."""

    def __init__(self):
        self.R10, self.o10 = _rot(0.3, -0.2, 0.5), np.array([0.4, -1.1, 0.25])
        self.R20l, self.o20l = _rot(-0.7, 0.4, 0.1), np.array([-0.3, 0.2, 0.9])  # in system 10
        self.R20, self.o20 = self.R10 @ self.R20l, self.o10 + self.R10 @ self.o20l

    def cords(self):
        out = []
        for cid, rid, o, R in ((20, 10, self.o20l, self.R20l), (10, 0, self.o10, self.R10)):
            a, b, c = o, o + R[:, 2], o + R[:, 0]
            out.append(_free("CORD2R", cid, rid, *map(float, a), *map(float, b)))
            out.append(_free("+", *map(float, c)))
        return out

    def deck(self, m, case_control=True):
        d = json.loads(m.to_json())
        xyz = {n["id"]: np.array(n["xyz"], dtype=float) for n in d["nodes"]}
        jt = d["joints"][0]
        held = {s["node"] for s in d["supports"]} | {jt["node"]}
        lines = ["SOL 101", "CEND", "SPC = 1"]  # the supports' set, selected as Nastran needs it
        lines += [f"SUBCASE {k}\n  LOAD = {k}" for k in range(1, len(d["load_cases"]) + 1)]
        lines = lines if case_control else []
        lines += ["BEGIN BULK", *self.cords()]
        next_id = max(xyz) + 1000
        grid_of = {}
        cd = {}
        for n in d["nodes"]:
            g = n["id"]
            cp = 20 if g % 2 else 0
            p = self.R20.T @ (xyz[g] - self.o20) if cp else xyz[g]
            cd[g] = 0 if g in held else 10
            lines.append(_free("GRID", g, cp, *map(float, p), cd[g]))
        for k, b in enumerate(jt["branches"]):
            if k == 0:
                grid_of[b] = jt["node"]
            else:
                grid_of[b] = next_id
                lines.append(_free("GRID", next_id, 0, *map(float, xyz[jt["node"]])))
                cd[next_id] = 0
                next_id += 1
        for i, s in enumerate(d["sections"], start=1):
            nu = s["E"] / (2 * s["G"]) - 1.0
            lines.append(_free("MAT1", i, float(s["E"]), None, nu))
            lines.append(_free("PBAR", i, i, float(s["A"]), float(s["Iz"]), float(s["Iy"]), float(s["J"])))
        pid = {s["id"]: i for i, s in enumerate(d["sections"], start=1)}
        for e in d["elements"]:
            ends = [grid_of[e["id"]] if n == jt["node"] else n for n in e["nodes"]]
            a, b = xyz[e["nodes"][0]], xyz[e["nodes"][1]]
            x = (b - a) / np.linalg.norm(b - a)
            y = np.cross(np.array(e["orientation"], dtype=float), x)  # Nastran's v: local y
            v = (self.R10.T @ y) if cd[ends[0]] == 10 else y
            lines.append(_free("CBAR", e["id"], pid[e["section"]], *ends, *map(float, v)))
        g = [grid_of[b] for b in jt["branches"]]
        lines += _small("RBE2", next_id, g[0], 123, *g[1:])
        next_id += 1
        G = [np.asarray(Gi) for Gi in m.joint_G(0)]
        for Gi, k in zip(G, jt["parameters"]):
            i, j = [q for q in range(len(Gi)) if Gi[q, q] != 0]
            lines.append(_free("CELAS2", next_id, float(k), g[i // 3], 4 + i % 3, g[j // 3], 4 + j % 3))
            next_id += 1
        for s in d["supports"]:
            comps = "".join(str(DOFS.index(x) + 1) for x in s["fixed"])
            if comps:
                lines += _small("SPC", 1, s["node"], comps, "0.0")
        for k, case in enumerate(d["load_cases"], start=1):
            lines += _small("LOAD", k, "2.0", "0.5", 100 + k)
            for ld in case["loads"]:
                c = DOFS.index(ld["dof"])
                vec = np.zeros(3)
                vec[c % 3] = ld["value"]
                node = grid_of[ld["branch"]] if "branch" in ld else ld["node"]
                card = "FORCE" if c < 3 else "MOMENT"
                lines.append(_free(card, 100 + k, node, 10, 1.0, *map(float, self.R10.T @ vec)))
        lines.append("ENDDATA")
        return "\n".join(lines) + "\n"


def _distinct(example):
    d = json.loads(fj.example(example).to_json())
    d["joints"][0]["parameters"] = [1e4 * (0.5 + 0.3 * i) for i in range(9)]
    return fj.Model.from_json(json.dumps(d))


def _K(m):
    return np.asarray(m.condense([i for i, f in enumerate(m.fixed) if not f]).K_R)


@pytest.mark.parametrize("example", ["cube", "car"])
def test_round_trip_through_an_independent_deck(example, tmp_path):
    """cube and car -> a deck by the writer above -> import -> the same model: node and element
    counts, DOF labels, K (every free DOF) to 1e-12, loads to 1e-12, joint parameters."""
    m = _distinct(example)
    deck = tmp_path / "m.bdf"
    deck.write_text(Writer().deck(m))
    out = tmp_path / "m.json"
    r = subprocess.run([sys.executable, "-m", "flexjoint.cli", "import", str(deck), "--out", str(out)],
                       check=False, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    m2 = fj.load(str(out))
    a, b = json.loads(m.to_json()), json.loads(m2.to_json())
    assert len(a["nodes"]) == len(b["nodes"]) and len(a["elements"]) == len(b["elements"])
    assert m.dof_labels() == m2.dof_labels()
    K, K2 = _K(m), _K(m2)
    assert np.max(np.abs(K - K2)) <= 1e-12 * np.max(np.abs(K))
    F, F2 = np.asarray(m.loads()), np.asarray(m2.loads())  # LOAD k = 2.0 x 0.5 x set 100+k
    assert F.shape == F2.shape
    assert np.max(np.abs(F - F2)) <= 1e-12 * np.max(np.abs(F))
    p, p2 = m.nominal_parameters()[0], m2.nominal_parameters()[0]
    assert np.max(np.abs(np.asarray(p) - np.asarray(p2))) <= 1e-12 * np.max(np.abs(p))
    assert m2.case_names == [f"sid{k}" for k in range(1, len(m.case_names) + 1)]


def _polygon(rects):
    """A, I1 = ∫y², I2 = ∫z², I12 = ∫yz (centroidal) of a union of rectangles, each integrated
    as a polygon by Green's theorem (independent of the package's parallel-axis sums)."""
    A = Sy = Sz = Iyy = Izz = Iyz = 0.0
    for z0, z1, y0, y1 in rects:
        pts = [(z0, y0), (z1, y0), (z1, y1), (z0, y1)]
        for (za, ya), (zb, yb) in zip(pts, pts[1:] + pts[:1]):
            cr = za * yb - zb * ya
            A += cr / 2
            Sz += (za + zb) * cr / 6
            Sy += (ya + yb) * cr / 6
            Izz += (ya * ya + ya * yb + yb * yb) * cr / 12
            Iyy += (za * za + za * zb + zb * zb) * cr / 12
            Iyz += (za * yb + 2 * za * ya + 2 * zb * yb + zb * ya) * cr / 24
    zc, yc = Sz / A, Sy / A
    return A, Izz - A * yc**2, Iyy - A * zc**2, Iyz - A * yc * zc


@pytest.mark.parametrize("kind,dims,rects,J", [
    ("BAR", [0.03, 0.05], [(0, 0.03, 0, 0.05)], None),
    ("BOX", [0.06, 0.1, 0.004, 0.003],
     [(0, 0.06, 0, 0.004), (0, 0.06, 0.096, 0.1), (0, 0.003, 0.004, 0.096), (0.057, 0.06, 0.004, 0.096)],
     # Bredt: 4 Am^2 / (2 (b - t2) / t1 + 2 (h - t1) / t2), midline box 0.057 x 0.096
     4 * (0.057 * 0.096) ** 2 / (2 * 0.057 / 0.004 + 2 * 0.096 / 0.003)),
    ("I", [0.2, 0.1, 0.08, 0.006, 0.01, 0.008],
     [(-0.05, 0.05, 0, 0.01), (-0.003, 0.003, 0.01, 0.192), (-0.04, 0.04, 0.192, 0.2)],
     (0.1 * 0.01**3 + 0.08 * 0.008**3 + 0.182 * 0.006**3) / 3),
    ("CHAN", [0.05, 0.12, 0.005, 0.007],
     [(0, 0.005, 0, 0.12), (0.005, 0.05, 0, 0.007), (0.005, 0.05, 0.113, 0.12)],
     (0.12 * 0.005**3 + 2 * 0.045 * 0.007**3) / 3),
    ("L", [0.08, 0.05, 0.006, 0.005], [(0, 0.08, 0, 0.006), (0, 0.005, 0.006, 0.05)],
     (0.08 * 0.006**3 + 0.044 * 0.005**3) / 3),
])
def test_pbarl_sections_against_closed_forms(kind, dims, rects, J):
    """PBARL BAR, BOX, I, CHAN, L: A, I1, I2, I12 equal the polygon integrals of the QRG's
    outline to 1e-12; J equals the thin-walled closed form (open: Σ l t³/3; BOX: Bredt)."""
    p = bdf_sections.pbarl_properties(kind, dims, "test")
    A, I1, I2, I12 = _polygon(rects)
    for got, want in ((p["A"], A), (p["I1"], I1), (p["I2"], I2)):
        assert got == pytest.approx(want, rel=1e-12)
    assert abs(p["I12"] - I12) <= 1e-12 * math.sqrt(I1 * I2)
    if kind == "L":
        assert p["I12"] < 0  # legs along +z and +y from the corner: ∫yz < 0
    if J is not None:
        assert p["J"] == pytest.approx(J, rel=1e-12)


def test_rod_tube_and_rectangle_torsion():
    """ROD and TUBE: πr², πr⁴/4, J = 2I; BAR's J: Saint-Venant β a c³ with Timoshenko & Goodier's
    table (a/c = 1: 0.141, 2: 0.229, 10: 0.312; 3 digits)."""
    r = bdf_sections.pbarl_properties("ROD", [0.02], "t")
    assert r["A"] == pytest.approx(math.pi * 4e-4, rel=1e-14) and r["J"] == pytest.approx(math.pi * 0.02**4 / 2)
    t = bdf_sections.pbarl_properties("TUBE", [0.03, 0.025], "t")
    assert t["I1"] == pytest.approx(math.pi * (0.03**4 - 0.025**4) / 4, rel=1e-14) and t["J"] == 2 * t["I1"]
    for ratio, beta in ((1, 0.141), (2, 0.229), (10, 0.312)):
        J = bdf_sections.pbarl_properties("BAR", [0.01 * ratio, 0.01], "t")["J"]
        assert round(J / (0.01 * ratio * 0.01**3), 3) == beta
    with pytest.raises(fj.FileFormatError, match="inner radius"):
        bdf_sections.pbarl_properties("TUBE", [0.02, 0.03], "t")


FRAME = """\
$ two bars meeting at GRID 2 (branch GRIDs 2, 12, centre 22), a CBUSH star, CBEAM + PBEAM
BEGIN BULK
GRID           1              0.      0.      0.
GRID           2              1.      0.      0.
GRID          12              1.      0.      0.
GRID          22              1.      0.      0.
GRID           3              1.      1.      0.
GRID           9              5.      5.      5.
MAT1           1  2.1+11              .3
PBARL          1       1            TUBE
+           .025    .020
PBEAM          2       1   4.0-4   2.0-8   3.0-8      0.   5.0-8
CBAR           1       1       1       2      0.      0.      1.
CBEAM          2       2      12       3       9
PBUSH          7       K      0.      0.      0.   4.0+4   5.0+4   6.0+4
PBUSH          8       K      0.      0.      0.   1.0+5   2.0+5   3.0+5
CBUSH         31       7       2      22                               0
CBUSH         32       8      12      22                               0
RBE2          40       2     123      12
SPC1           1  123456       1
FORCE         10       3       0     1.0    100.     50.    -20.
MOMENT        10      12       0     1.0     10.      0.      5.
ENDDATA
"""


def test_cbush_star_is_the_star_mesh_transform():
    """A CBUSH star (k_a per branch and axis, centre condensed) is the uncoupled joint with
    k = k_1 k_2 / (k_1 + k_2) (two branches): the Schur complement, by NumPy, equals K_J."""
    m, notes = interop.from_bdf(FRAME)
    assert m.joint_ids == ["J2"]
    ka, kb = np.array([4e4, 5e4, 6e4]), np.array([1e5, 2e5, 3e5])
    # Independent: assemble the star on [θ_2, θ_12, θ_22] and condense θ_22.
    K = np.zeros((9, 9))
    for b, k in ((0, ka), (1, kb)):
        blk = np.diag(k)
        for i, j, s in ((b, b, 1), (2, 2, 1), (b, 2, -1), (2, b, -1)):
            K[3 * i:3 * i + 3, 3 * j:3 * j + 3] += s * blk
    KJ = K[:6, :6] - K[:6, 6:] @ np.linalg.solve(K[6:, 6:], K[6:, :6])
    got = np.asarray(m.joint_stiffness(0, m.nominal_parameters()[0]))
    assert np.max(np.abs(got - KJ)) <= 1e-12 * np.max(np.abs(KJ))
    d = json.loads(m.to_json())
    tube = d["sections"][0]
    assert tube["A"] == pytest.approx(math.pi * (0.025**2 - 0.02**2), rel=1e-14)
    beam = d["sections"][1]  # PBEAM: K1 = K2 = 1.0 by default -> Asy = Asz = A
    assert beam["Asy"] == beam["Asz"] == beam["A"] == 4e-4 and beam["Iz"] == 2e-8 and beam["Iy"] == 3e-8
    assert d["elements"][1]["nodes"] == [2, 3]  # the branch GRID 12 is the joint node 2
    # G0 = GRID 9: v = X9 - X12 = (4, 5, 5); orientation = x × v with x = (0, 1, 0)
    assert np.allclose(d["elements"][1]["orientation"], np.cross([0, 1, 0], [4, 5, 5]))
    assert d["load_cases"][0]["loads"][-1] == {"node": 2, "dof": "rz", "value": 5.0, "branch": 2}
    assert any("PBARL 1 (TUBE)" in n for n in notes) and any("GRID(s) on no imported element" in n for n in notes)


def test_rotated_cbush_star_is_coupled_and_a_tapered_beam_refused():
    text = FRAME.replace("CBUSH         32       8      12      22                               0",
                         "CBUSH         32       8      12      22                               5")
    text = text.replace("ENDDATA", "CORD2R,5,,0.,0.,0.,1.,1.,1.\n,1.,0.,0.\nENDDATA")
    m, notes = interop.from_bdf(text)
    assert json.loads(m.to_json())["joints"][0]["model"] == "coupled"
    assert any("coupled model" in n for n in notes)
    tapered = FRAME.replace("PBEAM          2       1   4.0-4   2.0-8   3.0-8      0.   5.0-8",
                            "PBEAM          2       1   4.0-4   2.0-8   3.0-8      0.   5.0-8\n"
                            ",\n,YES,1.0,3.0-4")
    with pytest.raises(fj.FileFormatError, match="PBEAM 2 is tapered"):
        interop.from_bdf(tapered)


def test_stiffness_cards_refused_unless_ignored(tmp_path):
    text = FRAME.replace("ENDDATA", "CQUAD4       100       5       1       2       3       9\n"
                                    "CONM2        200       3             1.0\nENDDATA")
    with pytest.raises(fj.FileFormatError, match=r"CQUAD4 100 \(line \d+\).*--ignore CQUAD4"):
        interop.from_bdf(text)
    m, notes = interop.from_bdf(text, ignore=["CQUAD4"])
    assert any(n.startswith("ignored (as asked): CQUAD4 100") for n in notes)
    assert np.array_equal(_K(m), _K(interop.from_bdf(FRAME)[0]))  # left out: the frame without it
    assert any(n.startswith("not imported: CONM2 200") for n in notes)
    deck = tmp_path / "d.bdf"
    deck.write_text(text)
    cmd = [sys.executable, "-m", "flexjoint.cli", "import", str(deck)]
    r = subprocess.run(cmd, check=False, capture_output=True, text=True)
    assert r.returncode == 2 and "CQUAD4 100" in r.stderr and "Traceback" not in r.stderr
    r = subprocess.run([*cmd, "--ignore", "CQUAD4"], check=False, capture_output=True, text=True)
    assert r.returncode == 0 and "note: ignored (as asked): CQUAD4 100" in r.stderr, r.stderr


def test_named_joint_and_refusals():
    """--joint GRID: the bars on one GRID become a joint; offsets away from a joint, pins and
    element-system offsets are refused by name."""
    text = """BEGIN BULK
GRID,1,,0.,0.,0.
GRID,2,,1.,0.,0.
GRID,3,,1.,1.,0.
GRID,4,,2.,0.,0.
MAT1,1,2.0+11,8.0+10
PBAR,1,1,1.0-4,1.0-8,2.0-8,3.0-8
CBAR,1,1,1,2,0.,0.,1.
CBAR,2,1,2,3,0.,0.,1.
CBAR,3,1,2,4,0.,0.,1.
SPC1,1,123456,1,3,4
MOMENT,1,2,,1.0,0.,0.,1.
ENDDATA
"""
    m, notes = interop.from_bdf(text.replace("MOMENT,1,2,,1.0,0.,0.,1.", "FORCE,1,2,,1.0,0.,0.,1."),
                                joints={2: 5e4})
    d = json.loads(m.to_json())
    assert d["joints"][0]["branches"] == [1, 2, 3] and d["joints"][0]["parameters"] == [5e4] * 9
    assert notes == ["joint at GRID 2 (named): 3 branches, every spring at the start value 50000.0",
                     "no case control: every SPC/SPC1 set of the deck is applied (1)"]
    with pytest.raises(fj.FileFormatError, match="a moment at a joint acts on one branch"):
        interop.from_bdf(text, joints={2: 5e4})
    with pytest.raises(fj.FileFormatError, match="line 8 .*CBAR 1.*offset at GRID 1"):
        interop.from_bdf(text.replace("CBAR,1,1,1,2,0.,0.,1.", "CBAR,1,1,1,2,0.,0.,1.\n,,,.1"))
    with pytest.raises(fj.FileFormatError, match="CBAR 2: pin flags"):
        interop.from_bdf(text.replace("CBAR,2,1,2,3,0.,0.,1.", "CBAR,2,1,2,3,0.,0.,1.\n,6"))
    with pytest.raises(fj.FileFormatError, match="coordinate system 7 is not in the deck"):
        interop.from_bdf(text.replace("GRID,4,,", "GRID,4,7,"))


def _cli(*args, cwd):
    r = subprocess.run([sys.executable, "-m", "flexjoint.cli", *map(str, args)], check=False,
                       capture_output=True, text=True, cwd=cwd)
    assert r.returncode == 0, r.stderr
    return r


def test_worked_example_of_docs(tmp_path):
    """docs/interop.md's worked example, command by command, on docs/examples/frame.bdf: the
    CBUSH star imports as the star-mesh springs k_a k_b / Σk of its PBUSH values (computed
    here); identify from simulated readings (1 % noise) recovers them within 4 std for three
    seeds; export --format bdf re-imports to the identified values (12 digits); the OpenSees
    script solves to flexjoint's displacements (1e-8)."""
    import pathlib
    import shutil

    docs = pathlib.Path(__file__).resolve().parents[2] / "docs" / "examples"
    for f in ("frame.bdf", "frame_sensors.csv"):
        shutil.copy(docs / f, tmp_path / f)
    r = _cli("import", "frame.bdf", "--out", "frame.json", cwd=tmp_path)
    assert "note: not imported: CONM2 90 (line 53)" in r.stderr  # as docs/interop.md quotes it
    m = fj.load(str(tmp_path / "frame.json"))
    k = {1: np.array([3e4, 4e4, 5e4]), 2: np.array([6e4, 2.5e4, 4.5e4]), 3: np.array([5e4, 3.5e4, 2e4])}
    total = k[1] + k[2] + k[3]
    true = np.concatenate([k[a] * k[b] / total for a, b in ((1, 2), (2, 3), (3, 1))])  # kx12 ky12 kz12 kx23 ...
    assert m.joint_parameter_names(0)[:4] == ["kx12", "ky12", "kz12", "kx23"]
    assert np.max(np.abs(np.asarray(m.nominal_parameters()[0]) - true)) <= 1e-12 * np.max(true)
    for seed in (1, 2, 3):
        _cli("simulate", "frame.json", "--sensors", "frame_sensors.csv", "--noise", "0.01", "--floor", "1e-7,1e-7",
             "--seed", seed, "--out", "meas.csv", cwd=tmp_path)
        _cli("identify", "frame.json", "meas.csv", "--initial", "0.5", "--out", "result.json", cwd=tmp_path)
        res = json.loads((tmp_path / "result.json").read_text())["joints"]["J2"]["parameters"]
        z = [(res[n]["value"] - t) / res[n]["std"] for n, t in zip(m.joint_parameter_names(0), true)]
        assert max(abs(x) for x in z) < 4.0, (seed, z)
    _cli("export", "frame.json", "--result", "result.json", "--format", "bdf", "--out", "frame_identified.bdf",
         cwd=tmp_path)
    _cli("import", "frame_identified.bdf", "--out", "back.json", cwd=tmp_path)
    back = json.loads((tmp_path / "back.json").read_text())["joints"][0]["parameters"]
    ident = [res[n]["value"] for n in m.joint_parameter_names(0)]
    assert np.max(np.abs(np.array(back) - ident)) <= 1e-11 * max(ident)
    _cli("export", "frame.json", "--result", "result.json", "--format", "opensees", "--out", "frame_os.py",
         cwd=tmp_path)
    pytest.importorskip("openseespy")
    subprocess.run([sys.executable, "frame_os.py", "frame_os.csv"], check=True, cwd=tmp_path)
    mi = interop.with_result(m, str(tmp_path / "result.json"))
    U = np.asarray(mi.solve()["displacements"])  # DOFs x cases
    rows = (tmp_path / "frame_os.csv").read_text().splitlines()[1:]
    assert len(rows) == U.size
    V = np.array([float(r.split(",")[4]) for r in rows]).reshape(U.shape[1], U.shape[0]).T
    assert np.all(np.max(np.abs(U - V), axis=0) <= 1e-8 * np.max(np.abs(U), axis=0))


def test_materials_properties_and_systems():
    """MAT1 from G and NU; PBAR K1 = 0 (no shear flexibility) and PBEAM K1/K2 from its last
    line; RBE2 with ALPHA; large-field cards with continuations; a CORD2C, a loop of CORD2R and
    an enforced displacement are refused by name."""
    base = FRAME.replace("MAT1           1  2.1+11              .3", "MAT1           1          8.0+10     .25")
    base = base.replace("PBEAM          2       1   4.0-4   2.0-8   3.0-8      0.   5.0-8",
                        "PBEAM*  2               1               4.0-4           2.0-8\n"
                        "*       3.0-8           0.              5.0-8\n*\n*\n"
                        "*       0.5             0.0")
    base = base.replace("RBE2          40       2     123      12", "RBE2          40       2     123      12  1.0-5")
    m, _ = interop.from_bdf(base)
    d = json.loads(m.to_json())
    assert d["sections"][0]["E"] == pytest.approx(2.0e11, rel=1e-15) and d["sections"][0]["G"] == 8.0e10
    beam = d["sections"][1]
    assert beam["Asy"] == pytest.approx(0.5 * 4e-4) and "Asz" not in beam and beam["J"] == 5e-8
    with pytest.raises(fj.FileFormatError, match="CORD2C; only CORD2R"):
        interop.from_bdf(base.replace("GRID           9              5.", "GRID           9       6      5.")
                         .replace("ENDDATA", "CORD2C,6,,0.,0.,0.,0.,0.,1.\n,1.,0.,0.\nENDDATA"))
    with pytest.raises(fj.FileFormatError, match="in a loop"):
        interop.from_bdf(base.replace("GRID           9              5.", "GRID           9       6      5.")
                         .replace("ENDDATA", "CORD2R,6,7,0.,0.,0.,0.,0.,1.\n,1.,0.,0.\n"
                                             "CORD2R,7,6,0.,0.,0.,0.,0.,1.\n,1.,0.,0.\nENDDATA"))
    with pytest.raises(fj.FileFormatError, match="enforced displacement"):
        interop.from_bdf(base.replace("ENDDATA", "SPC,1,3,3,0.01\nENDDATA"))


def test_celas_star_equals_cbush_star_and_ps_supports(tmp_path):
    """The same star as CELAS2 (branch GRID to centre, per rotation) and as CELAS1 + PELAS gives
    the CBUSH star's K_J (to 1e-12); GRID PS and SPC1 THRU are supports; --joint on the CLI."""
    ref, _ = interop.from_bdf(FRAME)
    KJ = np.asarray(ref.joint_stiffness(0, ref.nominal_parameters()[0]))
    k = {2: (4e4, 5e4, 6e4), 12: (1e5, 2e5, 3e5)}
    celas2 = "\n".join(f"CELAS2,{100 + 10 * i + c},{k[g][c]!r},{g},{4 + c},22,{4 + c}"
                       for i, g in enumerate(k) for c in range(3))
    celas1 = "\n".join(f"CELAS1,{100 + 10 * i + c},{200 + 10 * i + c},{g},{4 + c},22,{4 + c}\n"
                       f"PELAS,{200 + 10 * i + c},{k[g][c]!r}" for i, g in enumerate(k) for c in range(3))
    for cards in (celas2, celas1):
        text = "\n".join(ln for ln in FRAME.splitlines() if not ln.startswith(("CBUSH", "PBUSH")))
        m, _ = interop.from_bdf(text.replace("ENDDATA", cards + "\nENDDATA"))
        got = np.asarray(m.joint_stiffness(0, m.nominal_parameters()[0]))
        assert np.max(np.abs(got - KJ)) <= 1e-12 * np.max(np.abs(KJ))
    ps = FRAME.replace("GRID           3              1.      1.      0.",
                       "GRID           3              1.      1.      0.       0      12")
    ps = ps.replace("SPC1           1  123456       1", "SPC1,1,123456,1,THRU,1")
    d = json.loads(interop.from_bdf(ps)[0].to_json())
    assert [(s["node"], s["fixed"]) for s in d["supports"]] == [(1, list(DOFS)), (3, ["ux", "uy"])]
    text = """BEGIN BULK
GRID,1,,0.,0.,0.
GRID,2,,1.,0.,0.
GRID,3,,1.,1.,0.
MAT1,1,2.0+11,8.0+10
PBAR,1,1,1.0-4,1.0-8,2.0-8,3.0-8
CBAR,1,1,1,2,0.,0.,1.
CBAR,2,1,2,3,0.,0.,1.
SPC1,1,123456,1,3
ENDDATA
"""
    deck = tmp_path / "d.bdf"
    deck.write_text(text)
    r = subprocess.run([sys.executable, "-m", "flexjoint.cli", "import", str(deck), "--joint", "2:3e4",
                        "--out", str(tmp_path / "d.json")], check=False, capture_output=True, text=True)
    assert r.returncode == 0 and "note: joint at GRID 2 (named)" in r.stderr, r.stderr
    assert json.loads((tmp_path / "d.json").read_text())["joints"][0]["parameters"] == [3e4] * 3
    r = subprocess.run([sys.executable, "-m", "flexjoint.cli", "import", str(deck), "--joint", "2"],
                       check=False, capture_output=True, text=True)
    assert r.returncode == 2 and "--joint-k" in r.stderr and "Traceback" not in r.stderr


def test_damaged_foreign_decks_give_named_errors():
    """Deleted, repeated and mangled lines of the decks above: a model or a flexjoint error,
    never another exception (300 seeded damages)."""
    decks = [FRAME, Writer().deck(_distinct("cube"))]
    rng = np.random.default_rng(5)
    outcomes = {"model": 0, "error": 0}
    for trial in range(300):
        ls = decks[trial % 2].splitlines()
        i = int(rng.integers(len(ls)))
        r = rng.random()
        if r < 0.3:
            del ls[i]
        elif r < 0.5:
            ls.insert(i, ls[int(rng.integers(len(ls)))])
        else:
            col = int(rng.integers(0, max(1, len(ls[i]))))
            ls[i] = ls[i][:col] + str(rng.choice(["x", "-1", "", "0", "1e999", "99999", ",", "*", "+", "5."])) + \
                ls[i][col + 1:]
        try:
            interop.from_bdf("\n".join(ls) + "\n")
            outcomes["model"] += 1
        except fj.FlexjointError:
            outcomes["error"] += 1
    assert outcomes["error"] > 0 and outcomes["model"] > 0


def test_mat1_nu_out_of_range_and_spc1_thru_ranges():
    """issue 25 item 11: MAT1 with NU = -1 (G = E / (2 (1 + NU)) divides by zero) is a
    FileFormatError naming the card, not a ZeroDivisionError; SPC1 G1 THRU G2 expands to the
    deck's GRIDs in the range, so 1 THRU 99999999 is as quick as 1 THRU 1 (it built 1e8 ids), and
    a range that holds no GRID, or runs backwards, is named."""
    for nu in ("-1.", "-2.", ".6"):
        with pytest.raises(fj.FileFormatError, match=rf"\(MAT1 1\): NU = {nu} is outside \(-1, 0.5\]"):
            interop.from_bdf(FRAME.replace("MAT1           1  2.1+11              .3", f"MAT1,1,2.1+11,,{nu}"))
    card = "SPC1           1  123456       1"
    want = json.loads(interop.from_bdf(FRAME)[0].to_json())["supports"]
    one = json.loads(interop.from_bdf(FRAME.replace(card, "SPC1,1,123456,1,THRU,1"))[0].to_json())["supports"]
    assert one == want
    m, _ = interop.from_bdf(FRAME.replace(card, "SPC1,1,123,1,THRU,99999999"))  # every GRID's translations
    assert [(s["node"], s["fixed"]) for s in json.loads(m.to_json())["supports"]] == [
        (1, ["ux", "uy", "uz"]), (2, ["ux", "uy", "uz"]), (3, ["ux", "uy", "uz"])]  # 12, 22 are joint 2's
    with pytest.raises(fj.FileFormatError, match="23 THRU 99999999 holds no GRID of the deck"):
        interop.from_bdf(FRAME.replace(card, "SPC1,1,123456,23,THRU,99999999"))
    with pytest.raises(fj.FileFormatError, match="5 THRU 2 is an empty range"):
        interop.from_bdf(FRAME.replace(card, "SPC1,1,123456,5,THRU,2"))


def test_duplicate_ids_are_named_with_both_lines():
    """issue 25 item 10: a second PBARL, MAT1 or PBUSH of an id (the last one won, with only a
    "not imported" note), an element id used twice, or a repeated CBUSH line (counted twice) is a
    FileFormatError naming both lines, as a GRID defined twice already was."""
    import pathlib

    deck = (pathlib.Path(__file__).resolve().parents[2] / "docs" / "examples" / "frame.bdf").read_text()
    lines = deck.splitlines()
    interop.from_bdf(deck)  # the deck itself imports

    def at(prefix):
        return next(i for i, ln in enumerate(lines) if ln.startswith(prefix)) + 1  # 1-based line

    for card, text in (("MAT1", "MAT1,1,1.e+11,,.3"), ("PBUSH", "PBUSH,50,K,0.,0.,0.,1.,1.,1."),
                       ("PBARL", "PBARL,10,1,,BAR\n,.1,.1"), ("CBAR", "CBAR,41,10,1,2,1.,0.,0."),
                       ("CBUSH", next(ln for ln in lines if ln.startswith("CBUSH")))):
        first = at(card if card != "CBAR" else "CBUSH")
        bad = deck.replace("ENDDATA", text + "\nENDDATA")
        with pytest.raises(fj.FileFormatError, match=rf"line \d+: {card} \d+ has the id of the \w+ \d+ at line "
                                                       rf"{first}: an? [A-Za-z ]*id is defined twice"):
            interop.from_bdf(bad)


def test_pbar_blank_fields_are_nastrans_default_alike():
    """issue 25 item 11: a blank PBAR I2 was "'' is not a real number" while a blank J was taken
    as 0.0 and then refused by the model: now A, I1, I2 and J alike are Nastran's default 0.0 when
    blank, and 0 (given or blank) or a negative value is refused naming the PBAR field."""
    good = "PBAR,1,1,1.e-3,2.e-8,3.e-8,5.e-8"
    base = FRAME.replace("PBARL          1       1            TUBE\n+           .025    .020\n", good + "\n")
    interop.from_bdf(base)
    for name, card in (("A", "PBAR,1,1,,2.e-8,3.e-8,5.e-8"), ("I1", "PBAR,1,1,1.e-3,,3.e-8,5.e-8"),
                       ("I2", "PBAR,1,1,1.e-3,2.e-8,,5.e-8"), ("J", "PBAR,1,1,1.e-3,2.e-8,3.e-8,")):
        with pytest.raises(fj.FileFormatError, match=rf"\(PBAR 1\): {name} is blank \(Nastran's default 0.0\)"):
            interop.from_bdf(base.replace(good, card))
    with pytest.raises(fj.FileFormatError, match=r"\(PBAR 1\): J = -1.: flexjoint's beams need"):
        interop.from_bdf(base.replace(good, "PBAR,1,1,1.e-3,2.e-8,3.e-8,-1."))


def test_spoint_and_refused_cards_are_named_for_what_they_are():
    """issue 25 item 11: an SPOINT where a GRID is needed was "GRID 100 is not in the deck"; a FORCE
    at a GRID that only a refused RBAR holds was blamed ("on no imported element") instead of the
    RBAR. Now the SPOINT is named as one (listed or in a THRU range), and the RBAR is refused first;
    with --ignore RBAR the load's own error stands."""
    for spoint in ("SPOINT,100", "SPOINT,99,THRU,101"):
        for card in ("CELAS2,77,1.e5,3,4,100", "SPC1,1,1,100", "FORCE,10,100,0,1.,1.,0.,0."):
            with pytest.raises(fj.FileFormatError, match=r"100 is a scalar point \(SPOINT, line \d+\), which is not "
                                                          "imported: flexjoint needs a GRID here"):
                interop.from_bdf(FRAME.replace("ENDDATA", f"{spoint}\n{card}\nENDDATA"))
    deck = FRAME.replace("ENDDATA", "GRID,50,,2.,2.,2.\nRBAR,90,3,50,123456\nFORCE,10,50,0,1.,1.,0.,0.\nENDDATA")
    with pytest.raises(fj.FileFormatError, match=r"are not imported: RBAR 90 \(line \d+\)") as e:
        interop.from_bdf(deck)
    assert "FORCE" not in str(e.value)
    with pytest.raises(fj.FileFormatError, match=r"\(FORCE 10\): FORCE at GRID 50, which is on no imported element"):
        interop.from_bdf(deck, ignore=["RBAR"])


def test_spc_sets_follow_the_case_control():
    """issue 25 item 8: a deck with case control and no `SPC =` had every SPC set applied, clamping
    GRIDs Nastran leaves free, without a note. As Nastran now: the selected set only, none when
    none is selected (each set noted as not applied); a bulk-data-only deck (no case control)
    has every set applied, and a note names them."""
    two = FRAME.replace("ENDDATA", "SPC1,2,123,3\nENDDATA")
    cc = "SOL 101\nCEND\nSUBCASE 1\n  LOAD = 10\n"

    def imported(text):
        m, notes = interop.from_bdf(text)
        return {s["node"]: s["fixed"] for s in json.loads(m.to_json())["supports"]}, notes

    sup, notes = imported(two)
    assert sup == {1: list(DOFS), 3: ["ux", "uy", "uz"]}
    assert "no case control: every SPC/SPC1 set of the deck is applied (1, 2)" in notes
    sup, notes = imported(cc + two)
    assert sup == {}
    assert [n for n in notes if "SPC" in n] == [
        f"SPC1 {k} (line {ln}): not applied: the case control selects no SPC set (SPC = n), as Nastran"
        for k, ln in ((1, 24), (2, 27))]
    sup, notes = imported(cc.replace("CEND", "CEND\nSPC = 2") + two)
    assert sup == {3: ["ux", "uy", "uz"]} and "SPC1 1 (line 25): not in the selected SPC set 2" in notes


def test_pbar_i12_with_k1_k2_as_nastran():
    """issue 25 item 7: Nastran ignores a PBAR's K1 and K2 when I12 is not 0 (the bar is then
    shear-rigid); the import applied them anyway. Read as Nastran does (noted); and the exporter
    refuses by name a section it would write so (Iyz with shear areas), since the deck would not
    solve the model."""
    good = "PBAR,1,1,1.e-3,2.e-8,3.e-8,5.e-8"
    base = FRAME.replace("PBARL          1       1            TUBE\n+           .025    .020\n", good + "\n")
    card = "PBAR,1,1,1.e-3,2.e-8,3.e-8,5.e-8\n,,,,,,,,\n,.8,.7,1.e-9"  # K1 K2 I12 in fields 17-19
    m, notes = interop.from_bdf(base.replace(good, card))
    s = next(x for x in json.loads(m.to_json())["sections"] if x["Iyz"] == 1e-9)
    assert "Asy" not in s and "Asz" not in s
    assert any(n.startswith("PBAR 1 (line") and "ignored, as Nastran ignores them when I12 is not 0" in n for n in notes)
    m, notes = interop.from_bdf(base.replace(good, card.replace("1.e-9", "")))  # I12 = 0: K1, K2 apply
    s = json.loads(m.to_json())["sections"][0]
    assert s["Asy"] == pytest.approx(0.8e-3) and s["Asz"] == pytest.approx(0.7e-3)
    d = json.loads(fj.example("cube").to_json())
    d["sections"][0].update({"Iyz": 1e-9, "Asy": 0.5 * d["sections"][0]["A"]})
    with pytest.raises(fj.InputError, match=rf"section '{d['sections'][0]['id']}': Iyz = 1e-09 with shear areas"):
        interop.to_bdf(fj.Model.from_json(json.dumps(d)))
    del d["sections"][0]["Asy"]
    assert "1.e-09" in interop.to_bdf(fj.Model.from_json(json.dumps(d)))  # Iyz alone is written as I12


def test_pbeaml_constant_sections():
    """issue 25 item 12: PBEAML (7 of the 56 public decks) was refused. A constant PBEAML of the
    PBARL types is imported as the PBARL of the same dimensions (shear-rigid, noted); its end-B
    station may repeat end A's dimensions or leave them blank; a tapered one is refused by name."""
    beam = "PBEAM          2       1   4.0-4   2.0-8   3.0-8      0.   5.0-8"
    tube = FRAME.replace(beam, "PBARL,2,1,,TUBE\n,.03,.02")
    want = json.loads(interop.from_bdf(tube)[0].to_json())["sections"]
    for card in ("PBEAML,2,1,,TUBE\n,.03,.02", "PBEAML,2,1,,TUBE\n,.03,.02,0.,NO,1.,.03,.02,0.",
                 "PBEAML,2,1,,TUBE\n,.03,.02,0.,NO,1.,,"):
        m, notes = interop.from_bdf(FRAME.replace(beam, card))
        got = json.loads(m.to_json())["sections"]
        assert [{k: v for k, v in s.items() if k != "id"} for s in got] == [
            {k: v for k, v in s.items() if k != "id"} for s in want], card
        assert any(n.startswith("PBEAML 2 (TUBE): imported shear-rigid") for n in notes)
    with pytest.raises(fj.FileFormatError, match=r"PBEAML 2 is tapered \(station X/XB = 1.: DIMs \[0.04, 0.02\]"):
        interop.from_bdf(FRAME.replace(beam, "PBEAML,2,1,,TUBE\n,.03,.02,0.,NO,1.,.04,.02,0."))
    with pytest.raises(fj.FileFormatError, match="PBEAML type 'HEXA' is not imported"):
        interop.from_bdf(FRAME.replace(beam, "PBEAML,2,1,,HEXA\n,.03,.02,.01"))


def test_rbe2_cm_123456_is_a_rigid_joint():
    """issue 25 item 12: an RBE2 with CM 123456 over coincident GRIDs (a rigid joint, 2 of the
    public decks) was refused. It is one node now (noted): the model equals the deck with the bars
    on one GRID, displacement for displacement; mixed with springs, or named as a joint, refused."""
    rbe2 = "RBE2          40       2     123      12"
    stars = ("CBUSH         31       7       2      22                               0\n"
             "CBUSH         32       8      12      22                               0\n")
    rigid = FRAME.replace(rbe2, "RBE2          40       2  123456      12").replace(stars, "")
    m, notes = interop.from_bdf(rigid)
    assert "rigid joint: GRIDs 2, 12 tied by RBE2 40 (CM 123456) are one node, 2" in notes
    one = FRAME.replace(rbe2 + "\n", "").replace(stars, "").replace(
        "CBEAM          2       2      12       3       9", "CBEAM          2       2       2       3       9").replace(
        "MOMENT        10      12", "MOMENT        10       2")
    ref, _ = interop.from_bdf(one)
    assert json.loads(m.to_json())["joints"] == [] and m.dof_labels() == ref.dof_labels()
    U, Ur = np.asarray(fj.solve(m)["displacements"]), np.asarray(fj.solve(ref)["displacements"])
    assert np.max(np.abs(U - Ur)) <= 1e-12 * np.max(np.abs(Ur))
    with pytest.raises(fj.FileFormatError, match=r"tied rigidly by RBE2 40 \(CM 123456\) and joined by CBUSH 31"):
        interop.from_bdf(FRAME.replace(rbe2, "RBE2          40       2  123456      12"))
    with pytest.raises(fj.FileFormatError, match="GRID 12 is named as a joint but is tied rigidly"):
        interop.from_bdf(rigid, joints={12: 5e4})


# --- issue 25 item 12, the rest: CBUSH with a length, MAT1 rules, OFFT O, GRAV ------------------

E_, I_, A_, J_, G_ = 2.0e11, 2.0e-8, 4.0e-4, 5.0e-8, 8.0e10


def _bush_deck(x_or_cid, s="", k=(1.1e6, 2.2e6, 3.3e6, 4.4e4, 5.5e4, 6.6e4), load="FORCE,1,4,,1.0,0.,1.,0."):
    """A cantilever of two bars (GRID 1 clamped at x = 0 to GRID 2 at x = 1; GRID 3 at x = 1.2 to
    the tip GRID 4 at x = 2.2) joined by a CBUSH from GRID 2 to GRID 3 (a spring with a length)."""
    return f"""SOL 101
CEND
SPC = 1
SUBCASE 1
  LOAD = 1
BEGIN BULK
GRID,1,,0.,0.,0.
GRID,2,,1.,0.,0.
GRID,3,,1.2,0.,0.
GRID,4,,2.2,0.,0.
MAT1,1,{E_!r},{G_!r}
PBAR,1,1,{A_!r},{I_!r},{I_!r},{J_!r}
CBAR,1,1,1,2,0.,0.,1.
CBAR,2,1,3,4,0.,0.,1.
PBUSH,7,K,{','.join(map(repr, k))}
CBUSH,5,7,2,3,{x_or_cid}
,{s}
SPC1,1,123456,1
{load}
ENDDATA
"""


def _tip(P, k_t, k_r, s):
    """Closed form: tip deflection (x = 2.2) of the cantilever of _bush_deck under a tip force P
    normal to it, the spring (translation k_t, rotation k_r about the normal of the bending
    plane) at x_S = 1 + 0.2 s on rigid links to x = 1 and x = 1.2; EI of each bar 1 m long."""
    EI, xs = E_ * I_, 1.0 + 0.2 * s
    M1 = P * 1.2  # the moment at x = 1 (statically determinate: V = P, M = P (2.2 - x))
    v1, t1 = P / (3 * EI) + M1 / (2 * EI), P / (2 * EI) + M1 / EI
    vs, ts = v1 + (xs - 1.0) * t1 + P / k_t, t1 + P * (2.2 - xs) / k_r
    v12 = vs + (1.2 - xs) * ts
    return v12 + ts * 1.0 + P / (3 * EI)


@pytest.mark.parametrize("orient, s, axes", [
    ("0.,1.,0.", "", "basic"),       # v along y: the element axes are the basic ones
    ("0.,0.,1.", "0.25", "swapped"),  # v along z: element y = basic z, element z = -basic y
    (",,,0", "0.8", "basic"),          # CID 0
])
def test_cbush_with_a_length_against_the_closed_form(orient, s, axes):
    """issue 25 item 12: a CBUSH between non-coincident GRIDs (3 of the public decks) was refused.
    It is a two-branch joint at its spring location S (S = 0.5 by default) with the bars on rigid
    links to it, as Nastran's CBUSH; the tip deflections under a force along basic y and z equal the
    closed form with the K of the element axis each acts on (so a wrong S, a wrong axis or a missing
    rigid link would show)."""
    k = (1.1e6, 2.2e6, 3.3e6, 4.4e4, 5.5e4, 6.6e4)
    sv = float(s) if s else 0.5
    deck = _bush_deck(orient, s, k, "FORCE,1,4,,1.0,0.,1.,0.\nFORCE,2,4,,1.0,0.,0.,1.")
    deck = deck.replace("  LOAD = 1", "  LOAD = 1\nSUBCASE 2\n  LOAD = 2")
    m, notes = interop.from_bdf(deck)
    d = json.loads(m.to_json())
    (jt,) = d["joints"]
    xs = 1.0 + 0.2 * sv
    assert jt["node"] == 2 and jt["branches"] == [1, 2]
    assert next(n["xyz"] for n in d["nodes"] if n["id"] == 2) == pytest.approx([xs, 0.0, 0.0], abs=1e-15)
    assert np.allclose(jt["offsets"], [[1.0 - xs, 0, 0], [1.2 - xs, 0, 0]], rtol=0, atol=1e-15)
    assert any(n.startswith("CBUSH 5 (line ") and "a joint at its spring location" in n for n in notes)
    U = np.asarray(m.solve()["displacements"])
    ky, kz, kry, krz = (k[1], k[2], k[4], k[5]) if axes == "basic" else (k[2], k[1], k[5], k[4])
    uy, uz = m.dof_index(4, "uy"), m.dof_index(4, "uz")
    assert U[uy, 0] == pytest.approx(_tip(1.0, ky, krz, sv), rel=1e-10)
    assert U[uz, 1] == pytest.approx(_tip(1.0, kz, kry, sv), rel=1e-10)


def test_cbush_with_a_length_axial_and_torsion():
    """Axial force and torque at the tip: u = P (L1 + L2) / EA + P / K1, θ = T (L1 + L2) / GJ + T / K4."""
    k = (1.1e6, 2.2e6, 3.3e6, 4.4e4, 5.5e4, 6.6e4)
    deck = _bush_deck("0.,1.,0.", "", k, "FORCE,1,4,,1.0,1.,0.,0.\nMOMENT,1,4,,1.0,1.,0.,0.")
    m, _ = interop.from_bdf(deck)
    U = np.asarray(m.solve()["displacements"])
    assert U[m.dof_index(4, "ux"), 0] == pytest.approx(2.0 / (E_ * A_) + 1.0 / k[0], rel=1e-10)
    assert U[m.dof_index(4, "rx"), 0] == pytest.approx(2.0 / (G_ * J_) + 1.0 / k[3], rel=1e-10)


def test_cbush_with_a_length_refusals():
    """What is not imported is named: OCID >= 0, no axes with K2/K3/K5/K6, a load or support at an
    end GRID, an end GRID with two bars, a translational stiffness off the basic axes."""
    with pytest.raises(fj.FileFormatError, match=r"CBUSH 5: OCID 3 .* is not imported"):
        interop.from_bdf(_bush_deck("0.,1.,0.", ".5,3,0.,0.,0."))
    with pytest.raises(fj.FileFormatError, match="neither CID nor GO/X1-X3: only its axis GA-GB"):
        interop.from_bdf(_bush_deck(""))
    # K1 and K4 alone along GA-GB (Nastran allows it): the bar beyond is free across it, a mechanism
    with pytest.raises(fj.FileFormatError, match="CBUSH 5: no translational stiffness along basic axis y"):
        interop.from_bdf(_bush_deck("", k=(1e6, 0.0, 0.0, 1e4, 0.0, 0.0), load="FORCE,1,4,,1.0,1.,0.,0."))
    with pytest.raises(fj.FileFormatError, match=r"FORCE at GRID 3, an end of CBUSH 5 \(line \d+\) with a length"):
        interop.from_bdf(_bush_deck("0.,1.,0.", load="FORCE,1,3,,1.0,0.,1.,0."))
    with pytest.raises(fj.FileFormatError, match="fixed at GRID 2, an end of CBUSH 5"):
        interop.from_bdf(_bush_deck("0.,1.,0.").replace("SPC1,1,123456,1", "SPC1,1,123456,1,2"))
    two = _bush_deck("0.,1.,0.").replace("CBAR,2,1,3,4,0.,0.,1.", "CBAR,2,1,3,4,0.,0.,1.\nCBAR,3,1,3,4,0.,1.,0.")
    with pytest.raises(fj.FileFormatError, match="GRID 3 carries 2 bars"):
        interop.from_bdf(two)
    rotated = _bush_deck(",,,9").replace("ENDDATA", "CORD2R,9,,0.,0.,0.,0.,1.,1.\n,1.,0.,0.\nENDDATA")
    with pytest.raises(fj.FileFormatError, match="K1-K3 on the element axes is not along the basic axes"):
        interop.from_bdf(rotated)
    same = _bush_deck(",,,9", k=(2e6, 2e6, 2e6, 4.4e4, 5.5e4, 6.6e4)).replace(
        "ENDDATA", "CORD2R,9,,0.,0.,0.,0.,1.,1.\n,1.,0.,0.\nENDDATA")
    m, _ = interop.from_bdf(same)  # equal K1-K3: isotropic, any axes; rotations coupled
    assert json.loads(m.to_json())["joints"][0]["model"] == "coupled"


def test_cbush_with_a_length_rotated_axes_against_numpy():
    """A CBUSH with a length on a rotated CID (isotropic K1-K3, distinct K4-K6): the stiffness the
    import gives on the tip DOFs equals an independent NumPy assembly of Nastran's definition (the
    two bars, the spring R diag(K) Rᵀ at S on rigid links T to GRIDs 2 and 3)."""
    k = (2e6, 2e6, 2e6, 4.4e4, 5.5e4, 6.6e4)
    deck = _bush_deck(",,,9", ".3", k, "FORCE,1,4,,1.0,0.3,-1.,0.7\nMOMENT,1,4,,1.0,0.5,0.2,-0.4")
    deck = deck.replace("ENDDATA", "CORD2R,9,,0.,0.,0.,0.,1.,1.\n,1.,0.,0.\nENDDATA")
    m, _ = interop.from_bdf(deck)
    U = np.asarray(m.solve()["displacements"])[:, 0]

    def beam(x0, x1):  # 12 x 12 Euler-Bernoulli stiffness along the basic x axis
        L = x1 - x0
        K = np.zeros((12, 12))
        ea, gj, ei = E_ * A_ / L, G_ * J_ / L, E_ * I_
        for i, j, v in ((0, 6, ea), (3, 9, gj)):
            K[np.ix_([i, j], [i, j])] += v * np.array([[1, -1], [-1, 1]])
        for (u, t, sg) in ((1, 5, 1), (2, 4, -1)):
            idx = [u, t, u + 6, t + 6]
            kb = ei / L**3 * np.array([[12, 6 * L, -12, 6 * L], [6 * L, 4 * L * L, -6 * L, 2 * L * L],
                                       [-12, -6 * L, 12, -6 * L], [6 * L, 2 * L * L, -6 * L, 4 * L * L]])
            sgn = np.diag([1, sg, 1, sg])
            K[np.ix_(idx, idx)] += sgn @ kb @ sgn
        return K

    n = 4 * 6
    K = np.zeros((n, n))
    for a, b, x0, x1 in ((0, 1, 0.0, 1.0), (2, 3, 1.2, 2.2)):
        idx = [*range(6 * a, 6 * a + 6), *range(6 * b, 6 * b + 6)]
        K[np.ix_(idx, idx)] += beam(x0, x1)
    z = np.array([0.0, 1.0, 1.0]) / math.sqrt(2)
    x = np.array([1.0, 0.0, 0.0])
    x = x - (x @ z) * z
    x /= np.linalg.norm(x)
    R = np.column_stack([x, np.cross(z, x), z])
    kb = np.zeros((6, 6))
    kb[:3, :3] = R @ np.diag(k[:3]) @ R.T
    kb[3:, 3:] = R @ np.diag(k[3:]) @ R.T
    S = np.array([1.0 + 0.2 * 0.3, 0.0, 0.0])

    def link(p):  # displacement at S of a rigid link from GRID at p: u_S = u + θ × (S - p)
        r = S - p
        T = np.eye(6)
        T[:3, 3:] = -np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])
        return T

    T = np.hstack([link(np.array([1.0, 0, 0])), -link(np.array([1.2, 0, 0]))])
    idx = [*range(6, 12), *range(12, 18)]
    K[np.ix_(idx, idx)] += T.T @ kb @ T
    F = np.zeros(n)
    F[18:24] = [0.3, -1.0, 0.7, 0.5, 0.2, -0.4]
    free = list(range(6, n))
    u = np.zeros(n)
    u[free] = np.linalg.solve(K[np.ix_(free, free)], F[free])
    got = np.array([U[m.dof_index(4, d)] for d in DOFS])
    assert np.max(np.abs(got - u[18:24])) <= 1e-10 * np.max(np.abs(u[18:24]))


def test_mat1_by_nastrans_rules():
    """issue 25 item 12: MAT1 with two of E, G, NU takes the third by Nastran's rules (E and G as
    given; E, NU: G = E / 2(1 + NU); G, NU: E = 2(1 + NU) G); E alone (Nastran: G = 0) and G alone
    (E = 0), a given E or G of 0, are refused naming the rule, not as a beam with G = 0."""
    base = "MAT1           1  2.1+11              .3"
    for card, (E, G) in (("MAT1,1,2.1+11,8.+10", (2.1e11, 8e10)), ("MAT1,1,2.1+11,,.3", (2.1e11, 2.1e11 / 2.6)),
                         ("MAT1,1,,8.+10,.25", (2e11, 8e10)), ("MAT1,1,2.1+11,8.+10,.4", (2.1e11, 8e10))):
        s = json.loads(interop.from_bdf(FRAME.replace(base, card))[0].to_json())["sections"][0]
        assert (s["E"], s["G"]) == pytest.approx((E, G), rel=1e-15), card
    with pytest.raises(fj.FileFormatError, match=r"MAT1 1 gives E only: Nastran then sets G = 0 and NU = 0"):
        interop.from_bdf(FRAME.replace(base, "MAT1,1,2.1+11"))
    with pytest.raises(fj.FileFormatError, match=r"MAT1 1 gives G only: Nastran then sets E = 0"):
        interop.from_bdf(FRAME.replace(base, "MAT1,1,,8.+10"))
    with pytest.raises(fj.FileFormatError, match=r"MAT1 1: G = 0\.: flexjoint's beams need E and G above 0"):
        interop.from_bdf(FRAME.replace(base, "MAT1,1,2.1+11,0.,.3"))


OFFT = """BEGIN BULK
GRID,1,,0.,0.,0.
GRID,2,,1.,0.,0.
GRID,12,,1.,0.,0.
GRID,3,,1.,2.,0.
MAT1,1,2.0+11,8.0+10
PBAR,1,1,1.0-4,1.0-8,2.0-8,3.0-8
CBAR,1,1,1,2,0.,1.,1.,{offt}
,,,,,,{wb}
CBAR,2,1,12,3,0.,0.,1.
RBE2,40,2,123,12
CELAS2,41,1.e5,2,4,12,4
CELAS2,42,2.e5,2,5,12,5
CELAS2,43,3.e5,2,6,12,6
SPC1,1,123456,1,3
FORCE,1,2,,1.0,0.,1.,1.
ENDDATA
"""


def test_offt_offsets_in_the_offset_system():
    """issue 25 item 12: OFFT ?O? (offsets in the offset system: x from GA to GB through the grid
    points, v in the x-y plane, z = x × v; E the obsolete letter for O) was refused. The offset of
    CBAR 1 (x = basic x, v = (0, 1, 1): y = (0, 1, 1)/√2, z = (0, -1, 1)/√2) is imported as the
    same offset given in the basic system (OFFT GGB) would be."""
    wb = np.array([0.01, 0.02, -0.03])
    y, z = np.array([0.0, 1.0, 1.0]) / math.sqrt(2), np.array([0.0, -1.0, 1.0]) / math.sqrt(2)
    basic = wb[0] * np.array([1.0, 0, 0]) + wb[1] * y + wb[2] * z
    want, _ = interop.from_bdf(OFFT.format(offt="GGB", wb=",".join(map(repr, basic.tolist()))))
    for offt in ("GGO", "BGO", "GGE"):
        got, _ = interop.from_bdf(OFFT.format(offt=offt, wb=",".join(map(repr, wb.tolist()))))
        g, w = json.loads(got.to_json())["joints"][0], json.loads(want.to_json())["joints"][0]
        assert np.allclose(g["offsets"], w["offsets"], rtol=0, atol=1e-15), offt
        assert np.allclose(got.solve()["displacements"], want.solve()["displacements"], rtol=1e-12, atol=0)
    with pytest.raises(fj.FileFormatError, match="OFFT GGX is not an offset code"):
        interop.from_bdf(OFFT.format(offt="GGX", wb="0.,0.,0."))


def test_grav_refused_with_the_reason():
    """issue 25 item 12: a GRAV load set (3 of the public decks load only by gravity) is refused
    naming it and why (the model has no masses); with --ignore GRAV, a case of gravity alone is left
    out and a LOAD's GRAV part dropped, each noted."""
    deck = FRAME.replace("BEGIN BULK", "SOL 101\nCEND\nSPC = 1\nSUBCASE 1\n  LOAD = 10\nSUBCASE 2\n"
                                       "  LOAD = 20\nSUBCASE 3\n  LOAD = 30\nBEGIN BULK").replace(
        "ENDDATA", "GRAV,20,,9.81,0.,0.,-1.\nLOAD,30,1.,1.,10,2.,20\nENDDATA")
    with pytest.raises(fj.FileFormatError, match=r"LOAD = 20, 30 are gravity \(GRAV 20\): a gravity load is not "
                                                 r"imported: it is the deck's masses"):
        interop.from_bdf(deck)
    m, notes = interop.from_bdf(deck, ignore=["GRAV"])
    assert m.case_names == ["sid10", "sid30"]
    assert "case control LOAD = 20: no load case: gravity only (GRAV ignored, as asked)" in notes
    assert any(n.startswith("LOAD 30 (line") and "its GRAV set 20 left out" in n for n in notes)
    L = np.asarray(m.loads())
    assert np.array_equal(L[:, 1], L[:, 0])  # LOAD 30 = 1.0 x set 10 (its GRAV part dropped)
    only = FRAME.replace("ENDDATA", "GRAV,20,,9.81,0.,0.,-1.\nENDDATA")
    with pytest.raises(fj.FileFormatError, match=r"GRAV set\(s\) 20 \(GRAV 20\): a gravity load is not imported"):
        interop.from_bdf(only)


def test_blank_pid_is_the_eid_and_mat1_all_three():
    """A blank PID on CBAR/CBEAM/CBUSH is the element id, as Nastran (public decks use it; it was
    "'' is not an integer"); MAT1 with E, G and an NU that disagrees with them (as a public deck's
    16.76): E and G as given (Nastran's beams use them), noted, not refused."""
    base = FRAME.replace("PBARL          1       1            TUBE", "PBARL,1,1,,TUBE")
    want = json.loads(interop.from_bdf(base)[0].to_json())
    blank = base.replace("PBARL,1,1,,TUBE", "PBARL,5,1,,TUBE").replace(
        "CBAR           1       1       1       2", "CBAR,5,,1,2,0.,0.,1.\n$").replace(
        "PBUSH          8", "PBUSH         32").replace("CBUSH         32       8", "CBUSH         32        ")
    got = json.loads(interop.from_bdf(blank)[0].to_json())
    assert got["joints"][0]["parameters"] == want["joints"][0]["parameters"]
    assert sorted(s["A"] for s in got["sections"]) == sorted(s["A"] for s in want["sections"])
    m, notes = interop.from_bdf(FRAME.replace("MAT1           1  2.1+11              .3", "MAT1,1,2.1+11,8.+10,16.7586"))
    assert json.loads(m.to_json())["sections"][0]["G"] == 8e10
    assert any(n.startswith("MAT1 1 (line") and "E and G used as given" in n for n in notes)


def test_inertia_relief_refused_with_the_reason():
    """PARAM INREL -1/-2 (a public deck, pyNastran's inrel_test) was only noted "not imported":
    Nastran's solution is then the loads balanced by the masses' inertia, not the supported
    structure's. Refused with the reason; --ignore INREL solves it without (noted as asked)."""
    deck = FRAME.replace("BEGIN BULK", "BEGIN BULK\nPARAM,INREL,-2")
    with pytest.raises(fj.FileFormatError, match=r"line 3 \(PARAM INREL\): PARAM INREL -2: inertia relief is not"):
        interop.from_bdf(deck)
    m, notes = interop.from_bdf(deck, ignore=["INREL"])
    assert "ignored (as asked): PARAM INREL (line 3)" in notes
    assert np.array_equal(_K(m), _K(interop.from_bdf(FRAME)[0]))
    interop.from_bdf(FRAME.replace("BEGIN BULK", "BEGIN BULK\nPARAM,INREL,0"))  # 0: no inertia relief


def test_cbush_with_a_length_round_trips_through_the_exporter():
    """The imported joint (kt, offsets, node at S) exported to a deck and imported again: the same
    DOFs and displacements (to 1e-10)."""
    import test_fuzz

    m, _ = interop.from_bdf(test_fuzz.BUSH)
    back, _ = interop.from_bdf(interop.to_bdf(m))
    assert back.dof_labels() == m.dof_labels()
    U, Ub = np.asarray(m.solve()["displacements"]), np.asarray(back.solve()["displacements"])
    assert np.max(np.abs(U - Ub)) <= 1e-10 * np.max(np.abs(U))


def test_grdset_defaults_as_nastran():
    """GRDSET (12 of the public frame decks) was only noted "not imported": its PS, CD and CP are
    every GRID's whose field is blank (pyNastran's euler_column deck holds 345 on every GRID by it,
    and was a mechanism without). A GRID's own value, 0 too, stands; SEID and a second GRDSET are
    refused by name."""
    text = """BEGIN BULK
GRDSET,,7,,,,,6
CORD2R,7,,0.,0.,0.,0.,0.,1.
,0.,1.,0.
GRID,1,0,0.,0.,0.,0,123456
GRID,2,,1.,0.,0.
GRID,3,,2.,0.,0.,0
MAT1,1,2.0+11,8.0+10
PBAR,1,1,1.0-4,1.0-8,2.0-8,3.0-8
CBAR,1,1,1,2,0.,0.,1.
CBAR,2,1,2,3,0.,0.,1.
FORCE,1,3,,1.0,0.,1.,1.
ENDDATA
"""
    m, notes = interop.from_bdf(text)
    d = json.loads(m.to_json())
    # CORD2R 7: z = basic z, x = basic y: GRID 2 at CP 7 (1, 0, 0) is basic (0, 1, 0); GRID 1 has CP 0
    assert {n["id"]: n["xyz"] for n in d["nodes"]} == {1: [0.0, 0.0, 0.0], 2: [0.0, 1.0, 0.0], 3: [0.0, 2.0, 0.0]}
    fixed = {s["node"]: s["fixed"] for s in d["supports"]}
    assert fixed == {1: ["ux", "uy", "uz", "rx", "ry", "rz"], 2: ["rz"], 3: ["rz"]}  # GRDSET's PS 6
    assert not any("GRDSET" in n for n in notes)
    cd = interop.from_bdf(text.replace("GRDSET,,7,,,,,6", "GRDSET,,7,,,,7,456"))[0]
    assert {s["node"]: s["fixed"] for s in json.loads(cd.to_json())["supports"]}[2] == ["rx", "ry", "rz"]
    with pytest.raises(fj.FileFormatError, match=r"fixed on components \[6\] of GRID 2, whose CD system 7"):
        interop.from_bdf(text.replace("GRDSET,,7,,,,,6", "GRDSET,,7,,,,7,6"))  # a rotated CD, one rotation
    with pytest.raises(fj.FileFormatError, match=r"GRDSET: SEID 2: superelements are not imported"):
        interop.from_bdf(text.replace("GRDSET,,7,,,,,6", "GRDSET,,7,,,,,6,2"))
    with pytest.raises(fj.FileFormatError, match=r"a second GRDSET \(the first at line 2\)"):
        interop.from_bdf(text.replace("GRDSET,,7,,,,,6", "GRDSET,,7,,,,,6\nGRDSET,,,,,,,5"))
