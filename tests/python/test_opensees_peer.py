"""OpenSeesPy as an independent peer solver for the bundled ``cube`` model.

The cube (12 elastic beams, node 1 clamped, one 3-branch uncoupled flexible joint at node 7)
is rebuilt from its JSON description in OpenSees, solved linear-statically one load case at a
time, and every displacement component is compared with ``flexjoint``'s solution.

The flexible joint is modelled in OpenSees as one node per branch at the joint's coordinates;
each branch element connects to its own node; the translations are tied to the first branch's
node with ``equalDOF``; each spring ``k{c}{a}{b}`` of the uncoupled model is a rotational
``uniaxialMaterial Elastic`` in a ``zeroLength`` element (default orientation, so its local axes
are the global ones) between the nodes of branches a and b, acting on OpenSees dof 4/5/6 for
c = x/y/z.
"""

import json

import flexjoint
import numpy as np

# Imported, never skipped: openseespy is a test dependency (the [test] extra, installed by
# .ci/run), so a missing or broken peer solver fails the run instead of hiding it.
import openseespy.opensees as ops

N_CASES = 10
RTOL = 1e-8
DOFS = ["ux", "uy", "uz", "rx", "ry", "rz"]
ROTATIONS = {"rx", "ry", "rz"}


def uncoupled_pairs(n):
    """Branch pairs (0-based) in flexjoint's parameter order: cyclic pairs 12, 23, ..., n1 first,
    then the remaining pairs lexicographically (same as ``joint::uncoupled::pairs``)."""
    out = [(a, a + 1) for a in range(n - 1)]
    if n > 2:
        out.append((n - 1, 0))
    for a in range(n):
        for b in range(a + 2, n):
            if not (a == 0 and b == n - 1):
                out.append((a, b))
    return out


def opensees_node_map(d):
    """Map (node, branch-or-None) -> OpenSees node tag.

    Ordinary nodes keep their id. At a joint node the first branch keeps the node id (it is the
    equalDOF master and carries the translations); every other branch gets a fresh tag.
    """
    next_tag = max(n["id"] for n in d["nodes"]) + 1
    tags = {(n["id"], None): n["id"] for n in d["nodes"]}
    for jt in d["joints"]:
        node = jt["node"]
        for k, br in enumerate(jt["branches"]):
            if k == 0:
                tags[(node, br)] = node
            else:
                tags[(node, br)] = next_tag
                next_tag += 1
    return tags


def solve_opensees(d, case):
    """Build the model described by the flexjoint JSON ``d`` in OpenSees, apply load case
    ``case`` and return {(opensees node tag): 6-vector of displacements}."""
    tags = opensees_node_map(d)
    xyz = {n["id"]: n["xyz"] for n in d["nodes"]}
    sections = {s["id"]: s for s in d["sections"]}
    joint_at = {jt["node"]: jt for jt in d["joints"]}

    ops.wipe()
    ops.model("basic", "-ndm", 3, "-ndf", 6)
    for n in d["nodes"]:
        ops.node(n["id"], *n["xyz"])
    for jt in d["joints"]:
        for br in jt["branches"][1:]:
            ops.node(tags[(jt["node"], br)], *xyz[jt["node"]])

    for s in d["supports"]:
        assert not s.get("springs"), "support springs are not modelled in this peer test"
        ops.fix(s["node"], *[1 if dof in s["fixed"] else 0 for dof in DOFS])

    for e in d["elements"]:
        sec = sections[e["section"]]
        assert sec["Iyz"] == 0.0, "product of inertia not modelled in this peer test"
        ends = []
        for n in e["nodes"]:
            jt = joint_at.get(n)
            if jt is not None:
                assert e["id"] in jt["branches"]
                ends.append(tags[(n, e["id"])])
            else:
                ends.append(n)
        ops.geomTransf("Linear", e["id"], *e["orientation"])
        ops.element(
            "elasticBeamColumn", e["id"], *ends,
            sec["A"], sec["E"], sec["G"], sec["J"], sec["Iy"], sec["Iz"], e["id"],
        )

    mat_tag = 1
    ele_tag = max(e["id"] for e in d["elements"]) + 1
    for jt in d["joints"]:
        assert jt["model"] == "uncoupled"
        node, branches = jt["node"], jt["branches"]
        master = tags[(node, branches[0])]
        for br in branches[1:]:
            ops.equalDOF(master, tags[(node, br)], 1, 2, 3)
        pairs = uncoupled_pairs(len(branches))
        params = jt["parameters"]
        assert len(params) == 3 * len(pairs)
        for p, (a, b) in enumerate(pairs):
            mats = []
            for c in range(3):
                ops.uniaxialMaterial("Elastic", mat_tag, params[3 * p + c])
                mats.append(mat_tag)
                mat_tag += 1
            ops.element(
                "zeroLength", ele_tag, tags[(node, branches[a])], tags[(node, branches[b])],
                "-mat", *mats, "-dir", 4, 5, 6,
            )
            ele_tag += 1

    loads = {}
    for ld in case["loads"]:
        node, branch, dof = ld["node"], ld.get("branch"), ld["dof"]
        if node in joint_at:
            jt = joint_at[node]
            if dof in ROTATIONS:
                assert branch is not None, "rotational load at a joint needs a branch"
            else:
                branch = jt["branches"][0]
        tag = tags[(node, branch)]
        loads.setdefault(tag, np.zeros(6))[DOFS.index(dof)] += ld["value"]

    ops.timeSeries("Linear", 1)
    ops.pattern("Plain", 1, 1)
    for tag, f in loads.items():
        ops.load(tag, *f)

    ops.system("FullGeneral")
    ops.constraints("Transformation")
    ops.numberer("RCM")
    ops.algorithm("Linear")
    ops.integrator("LoadControl", 1.0)
    ops.analysis("Static")
    assert ops.analyze(1) == 0, f"OpenSees analysis failed for {case['name']}"

    out = {tag: np.array(ops.nodeDisp(tag), dtype=float) for tag in set(tags.values())}
    ops.wipe()
    return out


def test_cube_displacements_match_opensees():
    """flexjoint's cube displacements agree with OpenSees for the first 10 load cases.

    For each case, every global DOF of flexjoint (translations at every node; rotations at
    ordinary nodes; at the joint node each branch's rotations against that branch's OpenSees
    node) is compared with OpenSees, and ``max |u_fj - u_os| <= 1e-8 * max |u_os|`` must hold,
    i.e. the tolerance is relative to the largest displacement component (translation or
    rotation, mixed units m / rad) of that load case. The springs are made distinct so that
    the test also checks the branch and spring-pair numbering.
    """
    d = json.loads(flexjoint.example("cube").to_json())
    # Nine distinct springs (1e4 x 0.5 .. 2.9), so that a mix-up of branch or pair order fails.
    d["joints"][0]["parameters"] = [1e4 * (0.5 + 0.3 * i) for i in range(9)]
    m = flexjoint.Model.from_json(json.dumps(d))
    sol = m.solve()
    U = np.asarray(sol["displacements"])
    labels = m.dof_labels()
    assert U.shape == (len(labels), len(d["load_cases"]))
    assert len(d["load_cases"]) >= N_CASES

    tags = opensees_node_map(d)
    joint_at = {jt["node"]: jt for jt in d["joints"]}

    worst = 0.0
    for k, case in enumerate(d["load_cases"][:N_CASES]):
        disp = solve_opensees(d, case)
        u_os = np.empty(len(labels))
        for i, (node, branch, dof) in enumerate(labels):
            if node in joint_at:
                if dof in ROTATIONS:
                    assert branch is not None
                    tag = tags[(node, branch)]
                else:
                    assert branch is None
                    tag = tags[(node, joint_at[node]["branches"][0])]
            else:
                assert branch is None
                tag = tags[(node, None)]
            u_os[i] = disp[tag][DOFS.index(dof)]

        scale = np.max(np.abs(u_os))
        assert scale > 0.0, f"{case['name']}: OpenSees peer did not move"
        err = np.max(np.abs(U[:, k] - u_os))
        rel = err / scale
        worst = max(worst, rel)
        assert err <= RTOL * scale, (
            f"{case['name']}: max |u_fj - u_os| = {err:.3e}, max |u_os| = {scale:.3e}, "
            f"relative {rel:.3e} > {RTOL:g} (worst DOF {labels[int(np.argmax(np.abs(U[:, k] - u_os)))]})"
        )
    print(f"max relative difference flexjoint vs OpenSees over {N_CASES} cases: {worst:.3e}")
