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
