"""pyNastran (1.4.1, an independent reader) on every deck flexjoint exports (issue 25 item 6):
read with cross-referencing, and each joint's K_J rebuilt from pyNastran's parse equal to
``Model.joint_stiffness`` to 1e-12 (tests/pynastran/check_decks.py). pyNastran pins numpy < 2,
so it runs in its own environment, named by ``FLEXJOINT_PYNASTRAN_PYTHON`` (``.ci/run`` makes it:
``python3 -m venv V && V/bin/pip install "pyNastran==1.4.1" "numpy<2"``); without it the test
is skipped."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

PYN = os.environ.get("FLEXJOINT_PYNASTRAN_PYTHON")
SCRIPT = os.path.join(os.path.dirname(__file__), "..", "pynastran", "check_decks.py")


@pytest.mark.skipif(not PYN, reason="FLEXJOINT_PYNASTRAN_PYTHON is not set (pyNastran's own environment)")
def test_every_exported_deck_reads_in_pynastran_with_its_joint_matrices(tmp_path):
    r = subprocess.run([sys.executable, SCRIPT, "export", str(tmp_path)], capture_output=True, text=True,
                       timeout=600, check=False)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([PYN, SCRIPT, "check", str(tmp_path)], capture_output=True, text=True, timeout=600,
                       check=False)
    assert r.returncode == 0, r.stdout + r.stderr
    ok = [ln for ln in r.stdout.splitlines() if ln.endswith(" ok")]
    assert {ln.split(":")[0] for ln in ok} == {"cube", "car", "coupled", "identified", "offsets", "kt"}, r.stdout
    assert "coupled: joint J7 (coupled)" in r.stdout


CHECKER = os.path.join(os.path.dirname(__file__), "..", "pynastran", "public_decks.py")


@pytest.mark.skipif(not PYN, reason="FLEXJOINT_PYNASTRAN_PYTHON is not set (pyNastran's own environment)")
def test_new_cards_against_opensees_from_pynastrans_parse(tmp_path):
    """issue 25 item 12: the decks of the new cards — a CBUSH with a length (GO/X axes at S = 0.25,
    a rotated CID at S = 0.3, the fuzz's base deck with OFFT GOG), OFFT GGO and BGO — read by
    pyNastran, built in OpenSeesPy from that parse alone (the CBUSH a zeroLength at S on rigid
    links, offsets in the offset system computed by the checker), solved, equal flexjoint's import
    + solve to 1e-8 at every GRID DOF, the deck's cases and a probe case of loads at every free
    plain node (tests/pynastran/public_decks.py)."""
    pytest.importorskip("openseespy.opensees")
    import test_fuzz
    import test_interop_import as t

    cid = "CORD2R,9,,0.,0.,0.,0.,1.,1.\n,1.,0.,0.\nENDDATA"
    decks = {
        "bush_gox.bdf": t._bush_deck("0.,0.,1.", "0.25", load="FORCE,1,4,,1.0,0.3,1.,-.2\nMOMENT,1,4,,1.0,.1,.2,.3"),
        "bush_cid.bdf": t._bush_deck(",,,9", ".3", (2e6, 2e6, 2e6, 4.4e4, 5.5e4, 6.6e4),
                                     "FORCE,1,4,,1.0,0.3,-1.,0.7\nMOMENT,1,4,,1.0,0.5,0.2,-0.4").replace("ENDDATA", cid),
        "bush_offt_gog.bdf": test_fuzz.BUSH,
        "offt_ggo.bdf": t.OFFT.format(offt="GGO", wb="0.01,0.02,-0.03"),
        "offt_bgo.bdf": t.OFFT.format(offt="BGO", wb="0.01,0.02,-0.03"),
    }
    for name, text in decks.items():
        (tmp_path / name).write_text(text)
    (tmp_path / "list.txt").write_text("\n".join(decks) + "\n")
    out = tmp_path / "out"
    r = subprocess.run([PYN, CHECKER, "parse", str(tmp_path / "list.txt"), str(tmp_path), str(out)],
                       capture_output=True, text=True, timeout=600, check=False)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    r = subprocess.run([sys.executable, CHECKER, "compare", str(tmp_path), str(out), str(tmp_path / "table.md")],
                       capture_output=True, text=True, timeout=600, check=False)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    import json

    rows = {row["deck"]: row for row in json.loads((out / "results.json").read_text())}
    assert set(rows) == set(decks)
    for name, row in rows.items():
        assert row["flexjoint"] == "imported" and row["os"] == "compared", row
        assert row["max_rel"] <= 1e-8 and row["probe_rel"] <= 1e-8, row
