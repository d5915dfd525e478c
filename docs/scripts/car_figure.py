#!/usr/bin/env python3
"""Draw a flexjoint frame model (JSON, format flexjoint.model/1) in 3-D: elements, node
ids, supports, the flexible joint(s) and the far ends of their branches.

Used for docs/car.png:

    CAR_JSON=/tmp/car.json cargo test --lib examples::car::tests::dump_json
    python3 docs/scripts/car_figure.py /tmp/car.json docs/car.png

Needs matplotlib and numpy.
"""
import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np


def main(path, out):
    with open(path) as f:
        m = json.load(f)
    xyz = {n["id"]: np.array(n["xyz"], float) for n in m["nodes"]}
    elems = {e["id"]: e for e in m["elements"]}
    far = {}  # far-end node -> (joint id, branch number, element id)
    for j in m.get("joints", []):
        for k, b in enumerate(j["branches"], 1):
            a, c = elems[b]["nodes"]
            far[c if a == j["node"] else a] = (j["id"], k, b)
    supports = {s["node"]: s.get("fixed", []) for s in m.get("supports", [])}

    fig = plt.figure(figsize=(14, 7.5))
    ax = fig.add_subplot(111, projection="3d")
    branch_elems = {b for j in m.get("joints", []) for b in j["branches"]}
    for e in m["elements"]:
        p, q = (xyz[n] for n in e["nodes"])
        is_branch = e["id"] in branch_elems
        ax.plot(*zip(p, q), color="tab:red" if is_branch else "0.35", lw=2.6 if is_branch else 1.1)
        if is_branch:
            mid = (p + q) / 2
            ax.text(*(mid + [0, 0.04, 0.03]), f"e{e['id']}", color="tab:red", fontsize=7)

    for nid, p in xyz.items():
        ax.text(*(p + [0.015, 0.0, 0.02]), str(nid), fontsize=5.5, color="0.15")
    pts = np.array(list(xyz.values()))
    ax.scatter(*pts.T, s=6, color="0.2", depthshade=False)

    if supports:
        sp = np.array([xyz[n] for n in supports])
        ax.scatter(*sp.T, s=90, marker="^", color="tab:blue", depthshade=False, label="support")
        for n, fixed in supports.items():
            ax.text(*(xyz[n] + [0.0, 0.0, -0.12]), ",".join(fixed), fontsize=6.5, color="tab:blue", ha="center")
    if far:
        fp = np.array([xyz[n] for n in far])
        ax.scatter(*fp.T, s=55, marker="s", color="tab:orange", depthshade=False,
                   label="branch far end (loaded)")
    notes = []
    for j in m.get("joints", []):
        p = xyz[j["node"]]
        ax.scatter(*p, s=160, marker="o", color="tab:red", depthshade=False,
                   label=f"joint {j['id']} (node {j['node']})")
        ax.text(*(p + [0.05, 0.1, -0.16]), f"{j['id']} (node {j['node']})",
                fontsize=9, color="tab:red", weight="bold")
        order = ", ".join(f"{k} = e{b} (far end {n})"
                          for n, (jid, k, b) in sorted(far.items(), key=lambda t: t[1][1]) if jid == j["id"])
        notes.append(f"joint {j['id']} at node {j['node']}, branches {order}")

    lo, hi = pts.min(0), pts.max(0)
    ax.set_box_aspect(hi - lo, zoom=1.2)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.view_init(elev=20, azim=115)
    supp = "; ".join(f"{n}: {','.join(f)}" for n, f in supports.items())
    notes.append(f"supports (node: fixed) {supp}")
    fig.text(0.02, 0.03, "\n".join(notes), fontsize=9, family="monospace")
    ax.set_title(f"{m.get('name', '')}: {len(xyz)} nodes, {len(elems)} elements")
    ax.legend(loc="upper left", bbox_to_anchor=(0.03, 0.9), fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=170, bbox_inches="tight")
    print(f"wrote {out}")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit("usage: car_figure.py MODEL.json [OUT.png]")
    main(sys.argv[1], sys.argv[2] if len(sys.argv) > 2 else "car.png")
