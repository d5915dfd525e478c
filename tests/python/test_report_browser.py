"""The report page in a real browser: Debian's `chromium`, headless (.ci/run installs it). For
an identified, a partly explained, a cluster and a no-gap report (tests/python/report_cases.py)
the page must run its script without an error, show the verdict box with the report's status,
the joint table with one row per joint parameter and the 3-D view with every member drawn, and
highlight exactly the adopted member (read from the DOM the script leaves, and from the canvas'
pixels). Screenshots are written to the test's temporary directory (the artefacts; the copies
in docs/report/ are described in docs/diagnosis.md, "The report page"); with
FLEXJOINT_REPORT_SCREENSHOTS=DIR they are also copied there."""

import json
import os
import re
import shutil
import subprocess

import flexjoint as fj
import pytest
import report_cases as rc

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (.ci/run installs it)")

# Injected into the test's copy of the page only: record script errors on <html>, and count the
# canvas' drawn pixels and those of the member highlight's exact colour (#ff2da0).
PRELUDE = ("<script>window.addEventListener('error', function (e) { var h = document.documentElement; "
           "h.setAttribute('data-errors', (h.getAttribute('data-errors') || '') + (e.message || 'error') + ';'); });"
           "</script>")
POSTLUDE = ("<script>(function () { var c = document.getElementById('fj-view'); "
            "var d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data, ink = 0, hl = 0; "
            "for (var i = 0; i < d.length; i += 4) { if (d[i + 3] > 0) ink++; "
            "if (d[i] === 255 && d[i + 1] === 45 && d[i + 2] === 160 && d[i + 3] === 255) hl++; } "
            "c.setAttribute('data-inked', ink); c.setAttribute('data-hl-pixels', hl); })();</script>")


def _chromium(*args, timeout=120):
    flags = ["--headless", "--disable-gpu", "--hide-scrollbars", "--enable-logging=stderr", "--v=0",
             "--window-size=1400,2400"]
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        flags.append("--no-sandbox")  # chromium refuses to run as root with its sandbox
    return subprocess.run([CHROMIUM, *flags, *args], check=False, capture_output=True, text=True, timeout=timeout)


def _attr(tag: str, name: str):
    m = re.search(rf'\s{name}="([^"]*)"', tag)
    return None if m is None else m.group(1)


@pytest.mark.parametrize("kind", tuple(rc.CASES))
def test_the_report_in_headless_chromium(kind, tmp_path):
    _, _, rep = rc.case(kind)
    page = fj.report(rc.NOMINAL, rep)
    probe = page.replace("<head>", "<head>" + PRELUDE, 1).replace("</body>", POSTLUDE + "</body>", 1)
    path = tmp_path / f"{kind}.html"
    path.write_text(probe, encoding="utf-8")
    url = path.as_uri()

    r = _chromium("--dump-dom", url)
    assert r.returncode == 0, r.stderr[-2000:]
    dom = r.stdout
    html_tag = re.search(r"<html[^>]*>", dom).group(0)
    assert _attr(html_tag, "data-errors") is None, _attr(html_tag, "data-errors")
    assert "Uncaught" not in r.stderr, [x for x in r.stderr.splitlines() if "Uncaught" in x]
    body = re.search(r"<body[^>]*>", dom).group(0)
    assert _attr(body, "data-view-ready") == "1"  # the view's script ran to its end

    verdict = re.search(r'<p class="verdict" id="fj-verdict" data-status="([a-z_]+)">', dom)
    assert verdict and verdict.group(1) == rep["verdict"]["status"]
    assert re.search(r'<section id="fj-answer"', dom)
    joints = re.search(r'<table class="joints" id="fj-joints">.*?<tbody>(.*?)</tbody>', dom, re.DOTALL)
    assert joints and joints.group(1).count("<tr>") == len(rep["joint_parameters"])

    canvas = re.search(r'<canvas id="fj-view"[^>]*>', dom).group(0)
    n_members = len(rep["view"]["members"])
    assert _attr(canvas, "data-drawn-members") == str(n_members)
    assert int(_attr(canvas, "data-inked")) > 5000  # something was drawn
    # The highlighted member is the adopted one: the verdict's location names it.
    adopted = sorted({e for a in rep["view"]["adopted"] for e in a["elements"]})
    shown = [int(x) for x in _attr(canvas, "data-highlighted").split()]
    assert shown == adopted
    want = {"identified": [2], "partly_explained": [6], "cluster": [], "no_gap": []}[kind]
    assert shown == want
    loc = rep["verdict"]["location"] or ""
    if kind == "identified":
        assert loc == "element 2"
    if kind == "partly_explained":
        assert loc.endswith("branch 6")
    hl_pixels = int(_attr(canvas, "data-hl-pixels"))
    assert (hl_pixels > 50) == bool(want), hl_pixels

    shot = tmp_path / f"report_{kind}.png"
    r = _chromium(f"--screenshot={shot}", url)
    assert r.returncode == 0 and shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and shot.stat().st_size > 20_000
    keep = os.environ.get("FLEXJOINT_REPORT_SCREENSHOTS")
    if keep:
        os.makedirs(keep, exist_ok=True)
        shutil.copy(shot, keep)


def test_the_design_page_in_headless_chromium(tmp_path):
    """The plan page (python/flexjoint/design_page.py) runs the report's view script without an
    error and draws every member."""
    model = fj.example("cube")
    plan = fj.design(model, 12, 3, 3, goal="discriminate", search_budget=False)
    page = fj.design_page(model, plan)
    probe = page.replace("<head>", "<head>" + PRELUDE, 1).replace("</body>", POSTLUDE + "</body>", 1)
    path = tmp_path / "plan.html"
    path.write_text(probe, encoding="utf-8")
    r = _chromium("--dump-dom", path.as_uri())
    assert r.returncode == 0, r.stderr[-2000:]
    html_tag = re.search(r"<html[^>]*>", r.stdout).group(0)
    assert _attr(html_tag, "data-errors") is None, _attr(html_tag, "data-errors")
    canvas = re.search(r"<canvas[^>]*id=\"fj-view\"[^>]*>", r.stdout).group(0)
    drawn = json.loads(model.to_json())["elements"]
    assert _attr(canvas, "data-drawn-members") == str(len(drawn))
    assert int(_attr(canvas, "data-inked")) > 1000
    shot = _chromium("--screenshot=" + str(tmp_path / "plan.png"), path.as_uri())
    assert shot.returncode == 0 and (tmp_path / "plan.png").stat().st_size > 0
