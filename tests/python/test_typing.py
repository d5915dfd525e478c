"""Typing (issue 26): the README's Python examples, put in one file, pass `mypy --strict`
against the package's stubs (`python/flexjoint/_core.pyi`, `py.typed`), and
`python -m mypy.stubtest flexjoint._core` finds the hand-written stub true to the native
module (stub-only aliases allowlisted in .ci/stubtest-allowlist.txt)."""

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

# Names the README's examples use as placeholders for the reader's own.
PRELUDE = "import flexjoint as fj\n\nmodel = fj.example(\"car\")\n"


def readme_examples() -> str:
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(encoding="utf-8"), re.DOTALL)
    assert len(blocks) >= 4
    return PRELUDE + "\n".join(blocks)


def _run(*args, cwd):
    return subprocess.run([sys.executable, "-m", *args], check=False, capture_output=True, text=True, cwd=cwd)


def test_the_readme_examples_pass_mypy_strict(tmp_path):
    (tmp_path / "readme_examples.py").write_text(readme_examples(), encoding="utf-8")
    r = _run("mypy", "--strict", "--no-incremental", "readme_examples.py", cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr


def test_the_stub_matches_the_native_module(tmp_path):
    r = _run("mypy.stubtest", "flexjoint._core", "--allowlist", str(ROOT / ".ci" / "stubtest-allowlist.txt"),
             cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
