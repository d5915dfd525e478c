"""The command line's progress on a terminal (issue 26, item 3): with stderr a pseudo-terminal,
`flexjoint identify` draws its bars in place (tqdm when it is installed, else one line
rewritten with a carriage return), and stdout, a file, carries the result and no progress."""

import fcntl
import importlib.util
import json
import os
import struct
import subprocess
import sys
import termios

import flexjoint as fj
import pytest

CUBE = fj.example("cube").with_load_layout("away", cases=8, seed=1)


def _files(tmp_path):
    """A cube model file and readings whose first spring is 1e4 x nominal (the driver restarts)."""
    params = [k.copy() for k in CUBE.nominal_parameters()]
    params[0][0] *= 1e4
    model = tmp_path / "cube.json"
    model.write_text(CUBE.to_json(), encoding="utf-8")
    fj.write_csv(fj.simulate(CUBE, "away", parameters=params, noise=0.3, seed=1), tmp_path / "meas.csv")
    return [str(model), str(tmp_path / "meas.csv")]


def _on_a_terminal(argv, tmp_path, env=None, columns=100):
    """Run the CLI with stderr on a pseudo-terminal `columns` wide (None: its size never set) with
    output post-processing off (the bytes are what the program wrote), and stdout to a file:
    (what the terminal received, stdout)."""
    master, slave = os.openpty()
    if columns is not None:
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 30, columns, 0, 0))
    attrs = termios.tcgetattr(slave)
    attrs[1] &= ~termios.OPOST  # no "\n" -> "\r\n": every carriage return is the program's
    termios.tcsetattr(slave, termios.TCSANOW, attrs)
    out_path = tmp_path / "stdout.txt"
    with open(out_path, "wb") as out:
        p = subprocess.Popen([sys.executable, "-m", "flexjoint.cli", *argv], stdin=subprocess.DEVNULL, stdout=out,
                             stderr=slave, env={**os.environ, **(env or {})})
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 65536)
        except OSError:  # EIO: the child closed the terminal's last other end
            break
        if not data:
            break
        chunks.append(data)
    os.close(master)
    assert p.wait(timeout=120) == 0, b"".join(chunks).decode(errors="replace")
    return b"".join(chunks).decode("utf-8", errors="replace"), out_path.read_text(encoding="utf-8")


def _stdout_is_the_result(stdout):
    doc = json.loads(stdout)
    assert "restarts" in doc and "identify: " not in stdout and "\r" not in stdout


@pytest.mark.skipif(importlib.util.find_spec("tqdm") is None, reason="tqdm is not installed")
@pytest.mark.parametrize("columns", [100, None])
def test_a_tqdm_bar_on_a_terminal(tmp_path, columns):
    """On a terminal of 100 columns, and on one whose size was never set (0 x 0: tqdm would hide
    every bar; the reporter gives it 80 x 24)."""
    term, stdout = _on_a_terminal(["identify", *_files(tmp_path)], tmp_path, columns=columns)
    _stdout_is_the_result(stdout)
    # tqdm's bar: "\r" then "identify: restarts: 100%|██████████| 2/2 [00:00<00:00, ...]", redrawn in place
    redraws = [seg for seg in term.split("\r") if seg.startswith("identify: restarts: ")]
    assert len(redraws) >= 2, repr(term)
    assert any("|" in seg and "2/2 [" in seg and "100%" in seg for seg in redraws), repr(term)
    assert any("0/2 [" in seg for seg in redraws), repr(term)
    assert any(seg.startswith("identify: trust-region driver: ") and "1/1 [" in seg for seg in term.split("\r"))
    # never the plain lines of a pipe
    assert "identify: restarts: 2/2\n" not in term


def test_the_line_rewritten_in_place_without_tqdm(tmp_path):
    hide = tmp_path / "no_tqdm"
    hide.mkdir()
    (hide / "tqdm.py").write_text("raise ImportError('tqdm hidden by the test')\n", encoding="utf-8")
    path = os.pathsep.join(p for p in (str(hide), os.environ.get("PYTHONPATH")) if p)
    term, stdout = _on_a_terminal(["identify", *_files(tmp_path)], tmp_path, env={"PYTHONPATH": path})
    _stdout_is_the_result(stdout)
    # each stage one line, rewritten with "\r" as it counts up, ended by a newline
    assert "\ridentify: trust-region driver: 0/1\ridentify: trust-region driver: 1/1\n" in term, repr(term)
    assert "\ridentify: restarts: 0/2\ridentify: restarts: 1/2\ridentify: restarts: 2/2\n" in term, repr(term)
    assert "%|" not in term
