"""Output of the studies: Markdown and CSV per table, PNG figures, one STUDY.md per study."""

from __future__ import annotations

import csv
import io
import math
import os

import numpy as np

from .. import _core
from .._files import atomic_write


def _fmt(v, spec: str) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "—"
    if isinstance(v, str):
        return v
    return format(v, spec) if spec else str(v)


def _csv_cell(v):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    if isinstance(v, (float, np.floating)):
        return f"{float(v):.8g}"
    return str(v)


class Writer:
    """Collects the tables of one study: TABLE.md / TABLE.csv per table and STUDY.md with all."""

    def __init__(self, out: str, study: str, meta: str):
        os.makedirs(out, exist_ok=True)
        self.out, self.study, self.meta = out, study, meta
        self.sections: list[str] = []
        self.files: list[str] = []
        self.skipped: list[str] = []  # figures not drawn: matplotlib is not installed

    def table(self, name, title, header, rows, fmt=None, note: str | None = None) -> None:
        if name == self.study:  # NAME.md would be written again by finish(), the study's own page
            raise ValueError(f"table {name!r}: a table may not be named as its study (its .md is the study's page)")
        fmt = fmt or [""] * len(header)
        md = [f"### {title}", "", self.meta, ""]
        if note:
            md += [note, ""]
        md += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        for r in rows:
            md.append("| " + " | ".join(_fmt(v, f) for v, f in zip(r, fmt)) + " |")
        text = "\n".join(md) + "\n"
        path = os.path.join(self.out, f"{name}.md")
        atomic_write(path, text)
        cpath = os.path.join(self.out, f"{name}.csv")
        buf = io.StringIO(newline="")
        buf.write(f"# {title}\n# {self.meta}\n")
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(header)
        for r in rows:
            w.writerow([_csv_cell(v) for v in r])
        atomic_write(cpath, buf.getvalue())
        self.sections.append(text)
        self.files += [path, cpath]

    def text(self, text: str) -> None:
        self.sections.append(text.rstrip() + "\n")

    def plotter(self, name: str):
        """matplotlib.pyplot for figure ``name``, or None when matplotlib is not installed (the
        figure is listed in ``skipped`` and STUDY.md says how to get it; the tables are written)."""
        plt = plt_()
        if plt is None:
            self.skipped.append(name)
            self.sections.append(f"Figure `{name}.png` not drawn: {NO_MATPLOTLIB}\n")
        return plt

    def figure(self, fig, name: str) -> str:
        path = os.path.join(self.out, f"{name}.png")
        png = io.BytesIO()
        fig.savefig(png, format="png", dpi=130, bbox_inches="tight")
        atomic_write(path, png.getvalue())
        import matplotlib.pyplot as plt

        plt.close(fig)
        self.files.append(path)
        self.sections.append(f"![{name}]({name}.png)\n")
        return path

    def finish(self) -> str:
        path = os.path.join(self.out, f"{self.study}.md")
        atomic_write(path, f"# flexjoint reproduce {self.study}\n\n" + "\n".join(self.sections))
        self.files.append(path)
        return path


NO_MATPLOTLIB = 'matplotlib is not installed: pip install "flexjoint[plot]" (from a clone: pip install ".[plot]")'


def plt_():
    """matplotlib.pyplot (Agg backend), or None when matplotlib is not installed."""
    try:
        import matplotlib
    except ImportError:
        return None

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


SHOWN: dict[str, str] = {}  # a run's staging directory -> the --out it is for (what the commands say)


def command(study: str, out: str, seed: int, fast: bool) -> str:
    return f"flexjoint reproduce {study} --out {SHOWN.get(out, out)} --seed {seed}" + (" --fast" if fast else "")


def meta(study, out, seed, fast, extra="") -> str:
    return (f"Seed {seed}; command: `{command(study, out, seed, fast)}`; flexjoint {_core.__version__}"
            + (f"; {extra}" if extra else "") + ".")


def start(model, factor):
    return [factor * k for k in model.nominal_parameters()]


def std_of(result):
    """An estimator result's ``std`` as a float array for the tables: a withheld std (None, a
    parameter in ``at_bound`` or ``not_determined``) as NaN, which the tables print as such."""
    import numpy as np

    return np.array([np.nan if s is None else float(s) for s in result["std"]])


def pct(std, value):
    return 100.0 * float(std) / abs(float(value))
