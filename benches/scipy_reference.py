"""A plain NumPy/SciPy implementation of flexjoint's algorithms, written independently of the
crate from the model format (docs/model-format.md) and the paper (sections II-IV):

* :class:`Structure` -- DOF numbering (a joint node has 3 translations + 3 rotations per branch,
  rigid uncoupled springs tie two rotations into one DOF), the 12-DOF space-frame element in
  its principal axes with the vecxz orientation, supports, loads, and the sparse stiffness K of
  the structure *without* its joints (``scipy.sparse``);
* :func:`condense` -- static condensation onto the retained DOFs (every free joint rotation,
  then the extra, e.g. measured, DOFs), K_R = K_RR - K_RC K_CC^-1 K_CR and
  F_R = F_R - K_RC K_CC^-1 F_C with *one* sparse LU factorization (``splu``) of K_CC solving all
  retained columns and load cases at once;
* :class:`Problem` / :func:`identify` -- weighted least squares on the condensed system
  (K_R + sum_i k_i G_i) U_R = F_R: fixed-point steps (Eqs. 6-10), then Gauss-Newton (Eq. 11)
  with analytic sensitivities dU/dk_i = -K^-1 G_i U, whitened by the Cholesky factor of V_m;
  the same default schedule as ``flexjoint.identify`` (3 fixed-point steps then Newton,
  relative step tolerance 1e-9), step halving to stay admissible, covariance (Eq. 10).

The only inputs taken from flexjoint are the model JSON (``model.to_json()``) and the joints'
G_i (``model.joint_G(j)``, the linear parametrization K_J = sum_i k_i G_i). It is the reference
side of the side-by-side benchmarks in ``benches/python`` and of the agreement test
``tests/python/test_scipy_reference.py``.
"""

from __future__ import annotations

import json
import math

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

DOFS = ("ux", "uy", "uz", "rx", "ry", "rz")
ROTATIONS = DOFS[3:]

__all__ = [
    "Condensed",
    "Problem",
    "Structure",
    "condense",
    "element_stiffness_global",
    "full_solve",
    "gauss_newton_step",
    "identify",
    "structure_from_model",
]


# --------------------------------------------------------------------------------------------
# The element
# --------------------------------------------------------------------------------------------

def principal(sec: dict) -> tuple[float, float, float]:
    """(alpha, I1, I2): angle from local y to principal y' and the principal moments
    I1 = int y'^2 dA (bending about z'), I2 = int z'^2 dA (bending about y')."""
    a, b, c = sec["Iz"], sec.get("Iyz", 0.0) or 0.0, sec["Iy"]
    if b == 0.0:
        return 0.0, a, c
    alpha = 0.5 * math.atan2(2.0 * b, a - c)
    s, co = math.sin(alpha), math.cos(alpha)
    return alpha, a * co * co + 2 * b * s * co + c * s * s, a * s * s - 2 * b * s * co + c * co * co


def local_stiffness(sec: dict, L: float) -> np.ndarray:
    """12x12 stiffness in the principal frame (x, y', z'), DOFs [u v w tx ty tz] at each end;
    Timoshenko in a plane when its shear area is given (Phi = 12 E I / (G As L^2))."""
    _, I1, I2 = principal(sec)
    E, G, A, J = sec["E"], sec["G"], sec["A"], sec["J"]
    asy, asz = sec.get("Asy"), sec.get("Asz")
    phi_y = 0.0 if asy is None else 12 * E * I1 / (G * asy * L * L)
    phi_z = 0.0 if asz is None else 12 * E * I2 / (G * asz * L * L)
    k = np.zeros((12, 12))
    ea, gj = E * A / L, G * J / L
    k[np.ix_([0, 6], [0, 6])] = ea * np.array([[1, -1], [-1, 1]])
    k[np.ix_([3, 9], [3, 9])] = gj * np.array([[1, -1], [-1, 1]])
    # x-y' plane: v (1, 7), theta_z (5, 11)
    c = E * I1 / (L**3 * (1 + phi_y))
    iy = [1, 5, 7, 11]
    k[np.ix_(iy, iy)] = c * np.array([
        [12, 6 * L, -12, 6 * L],
        [6 * L, (4 + phi_y) * L * L, -6 * L, (2 - phi_y) * L * L],
        [-12, -6 * L, 12, -6 * L],
        [6 * L, (2 - phi_y) * L * L, -6 * L, (4 + phi_y) * L * L],
    ])
    # x-z' plane: w (2, 8), theta_y (4, 10), theta_y = -dw/dx
    c = E * I2 / (L**3 * (1 + phi_z))
    iz = [2, 4, 8, 10]
    k[np.ix_(iz, iz)] = c * np.array([
        [12, -6 * L, -12, -6 * L],
        [-6 * L, (4 + phi_z) * L * L, 6 * L, (2 - phi_z) * L * L],
        [-12, 6 * L, 12, 6 * L],
        [-6 * L, (2 - phi_z) * L * L, 6 * L, (4 + phi_z) * L * L],
    ])
    return k


def element_axes(xi, xj, vecxz, alpha: float) -> tuple[float, np.ndarray]:
    """Length and direction cosines (rows x, y', z'): y = vecxz x ex, z = ex x y (OpenSees'
    vecxz), default vecxz global Z (global X for an element along Z), then rotate y, z about x by
    the principal angle."""
    d = np.asarray(xj, float) - np.asarray(xi, float)
    L = float(np.linalg.norm(d))
    ex = d / L
    if vecxz is None:
        vecxz = [1.0, 0.0, 0.0] if abs(ex[2]) > 1 - 1e-9 else [0.0, 0.0, 1.0]
    y = np.cross(np.asarray(vecxz, float), ex)
    ey = y / np.linalg.norm(y)
    ez = np.cross(ex, ey)
    ey2 = math.cos(alpha) * ey + math.sin(alpha) * ez
    return L, np.vstack([ex, ey2, np.cross(ex, ey2)])


def element_stiffness_global(sec: dict, xi, xj, vecxz) -> np.ndarray:
    """K_e = T^T k T with T = blockdiag(lam, lam, lam, lam)."""
    alpha = principal(sec)[0]
    L, lam = element_axes(xi, xj, vecxz, alpha)
    T = np.kron(np.eye(4), lam)
    return T.T @ local_stiffness(sec, L) @ T


# --------------------------------------------------------------------------------------------
# Numbering and assembly
# --------------------------------------------------------------------------------------------

def _rigid_tie(name: str) -> tuple[int, int, int]:
    """``kx12`` / ``kx1_2`` -> (branch a, branch b, component), 0-based."""
    comp = "xyz".index(name[1])
    rest = name[2:]
    a, b = rest.split("_") if "_" in rest else (rest[0], rest[1])
    return int(a) - 1, int(b) - 1, comp


class Structure:
    """The numbered structure of a model document (a dict of the JSON format).

    ``joint_G[j]`` is joint j's (p, 3n, 3n) array with K_J = sum_i k_i G_i."""

    def __init__(self, model: dict, joint_G: list[np.ndarray]):
        self.model = model
        joints = model.get("joints", [])
        joint_at = {j["node"]: j for j in joints}
        # Labels (node, branch, dof) before ties.
        labels: list[tuple[int, int | None, str]] = []
        for n in model["nodes"]:
            labels += [(n["id"], None, d) for d in DOFS[:3]]
            j = joint_at.get(n["id"])
            if j is None:
                labels += [(n["id"], None, d) for d in ROTATIONS]
            else:
                labels += [(n["id"], b, d) for b in j["branches"] for d in ROTATIONS]
        index = {lab: i for i, lab in enumerate(labels)}
        # Rigid springs tie rotations: union-find (lowest index is the root), then compact.
        parent = list(range(len(labels)))

        def find(i):
            while parent[i] != i:
                i = parent[i]
            return i

        for j in joints:
            for name in j.get("rigid", []) or []:
                a, b, c = _rigid_tie(name)
                ia = find(index[(j["node"], j["branches"][a], ROTATIONS[c])])
                ib = find(index[(j["node"], j["branches"][b], ROTATIONS[c])])
                if ia != ib:
                    parent[max(ia, ib)] = min(ia, ib)
        compact = {}
        number = np.empty(len(labels), dtype=np.int64)
        self.labels = []
        for i in range(len(labels)):
            r = find(i)
            if r not in compact:
                compact[r] = len(self.labels)
                self.labels.append(labels[r])
            number[i] = compact[r]
        self._index = {lab: int(number[i]) for lab, i in index.items()}
        self._joint_nodes = set(joint_at)
        self.n_dofs = len(self.labels)

        xyz = {n["id"]: n["xyz"] for n in model["nodes"]}
        sections = {s["id"]: s for s in model["sections"]}
        # Element matrices and their global DOFs.
        self.element_dofs = np.empty((len(model["elements"]), 12), dtype=np.int64)
        self.element_K = np.empty((len(model["elements"]), 12, 12))
        for e_i, e in enumerate(model["elements"]):
            a, b = e["nodes"]
            self.element_K[e_i] = element_stiffness_global(sections[e["section"]], xyz[a], xyz[b],
                                                           e.get("orientation"))
            self.element_dofs[e_i] = [self.dof(n, e["id"] if n in joint_at else None, d)
                                      for n in (a, b) for d in DOFS]

        # Joints: their 3n rotation DOFs (branch order, x y z) and G_i.
        self.joints = []
        for j, G in zip(joints, joint_G):
            dofs = [self.dof(j["node"], b, d) for b in j["branches"] for d in ROTATIONS]
            self.joints.append({"id": j["id"], "model": j["model"], "n": len(j["branches"]),
                                "dofs": np.array(dofs), "G": np.asarray(G, float),
                                "nominal": np.asarray(j["parameters"], float)})

        # Supports: a rotation support at a joint node acts on every branch's rotation.
        def targets(node, d):
            if node in joint_at and d in ROTATIONS:
                return [self.dof(node, b, d) for b in joint_at[node]["branches"]]
            return [self.dof(node, None, d)]

        self.fixed = np.zeros(self.n_dofs, dtype=bool)
        ground = []
        for s in model.get("supports", []):
            for d in s.get("fixed", []):
                self.fixed[targets(s["node"], d)] = True
            for spring in s.get("springs", []):
                ground += [(g, spring["k"]) for g in targets(s["node"], spring["dof"])]
        self.ground = ground
        self.free = np.flatnonzero(~self.fixed)

        # Loads, one column per case.
        cases = model.get("load_cases", [])
        self.case_names = [c["name"] for c in cases]
        self.F = np.zeros((self.n_dofs, len(cases)))
        for c, lc in enumerate(cases):
            for ld in lc["loads"]:
                self.F[self.dof(ld["node"], ld.get("branch"), ld["dof"]), c] += ld["value"]

    def dof(self, node: int, branch: int | None, dof: str) -> int:
        """Global DOF of a label; a translation at a joint node ignores its branch."""
        if node not in self._joint_nodes or dof not in ROTATIONS:
            branch = None
        return self._index[(node, branch, dof)]

    def sensor_dofs(self, name: str) -> list[int]:
        return [self.dof(lab["node"], lab.get("branch"), lab["dof"]) for lab in self.model["sensors"][name]]

    def stiffness(self) -> sp.csc_matrix:
        """Sparse K (n_dofs x n_dofs) of the structure without its joints: elements and
        ground springs (duplicates summed)."""
        rows = np.repeat(self.element_dofs, 12, axis=1).ravel()
        cols = np.tile(self.element_dofs, (1, 12)).ravel()
        vals = self.element_K.ravel()
        if self.ground:
            g, k = zip(*self.ground)
            rows, cols, vals = np.r_[rows, g], np.r_[cols, g], np.r_[vals, k]
        return sp.coo_matrix((vals, (rows, cols)), shape=(self.n_dofs, self.n_dofs)).tocsc()


def structure_from_model(model) -> Structure:
    """A :class:`Structure` from a ``flexjoint.Model`` via its JSON and its joints' G_i."""
    doc = json.loads(model.to_json())
    return Structure(doc, [model.joint_G(j) for j in range(len(doc.get("joints", [])))])


# --------------------------------------------------------------------------------------------
# Static condensation (section III)
# --------------------------------------------------------------------------------------------

class Condensed:
    """K_R (r x r), F_R (r x n_cases) on ``retained`` (global DOFs)."""

    def __init__(self, retained, K_R, F_R):
        self.retained = retained
        self.K_R = K_R
        self.F_R = F_R


def condense(s: Structure, extra=(), K: sp.spmatrix | None = None) -> Condensed:
    """Condense onto every free joint rotation, then ``extra`` (in order, duplicates once)."""
    retained: list[int] = []
    seen = set()
    for g in [int(g) for j in s.joints for g in j["dofs"] if not s.fixed[g]] + [int(g) for g in extra]:
        if s.fixed[g]:
            raise ValueError(f"retained DOF {g} is fixed")
        if g not in seen:
            seen.add(g)
            retained.append(g)
    R = np.array(retained, dtype=np.int64)
    C = np.array([g for g in s.free if g not in seen], dtype=np.int64)
    K = s.stiffness() if K is None else K
    K_RR = K[R][:, R].toarray()
    F_R = s.F[R]
    if len(C):
        K_CC = K[C][:, C].tocsc()
        K_CR = K[C][:, R]
        lu = spla.splu(K_CC)
        # One factorization, every retained column and every load case in one solve.
        XY = lu.solve(np.hstack([K_CR.toarray(), s.F[C]]))
        K_RC = K_CR.T.tocsr()
        K_R = K_RR - K_RC @ XY[:, : len(R)]
        F_R = F_R - K_RC @ XY[:, len(R):]
    else:
        K_R = K_RR
    return Condensed(retained, 0.5 * (K_R + K_R.T), F_R)


def full_solve(s: Structure, params=None) -> np.ndarray:
    """Displacements (n_dofs x n_cases) of the structure with its joints, K(k_J) U = F (Eq. 1),
    by one sparse LU of the free-DOF block (fixed DOFs stay zero)."""
    params = [j["nominal"] for j in s.joints] if params is None else params
    rows, cols, vals = [], [], []
    for j, k in zip(s.joints, params):
        KJ = np.tensordot(np.asarray(k, float), j["G"], axes=1)
        rows.append(np.repeat(j["dofs"], len(j["dofs"])))
        cols.append(np.tile(j["dofs"], len(j["dofs"])))
        vals.append(KJ.ravel())
    K = s.stiffness()
    if rows:
        K = K + sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                              shape=K.shape).tocsc()
    f = s.free
    U = np.zeros_like(s.F)
    U[f] = spla.splu(K[f][:, f].tocsc()).solve(s.F[f])
    return U


# --------------------------------------------------------------------------------------------
# Identification (section IV)
# --------------------------------------------------------------------------------------------

def _coupled_matrix(n: int, k: np.ndarray) -> np.ndarray:
    m = 3 * (n - 1)
    Kc = np.zeros((m, m))
    Kc[np.triu_indices(m)] = k
    return Kc + np.triu(Kc, 1).T


class Problem:
    """Readings ``rows`` = (case, node, branch, dof, value, sigma) mapped onto the condensed
    system, with the Cholesky factor of their covariance ``V_m`` (diagonal from sigma if None)."""

    def __init__(self, s: Structure, rows, V_m=None):
        self.s = s
        dofs, cols, cases = [], [], []
        for case, node, branch, dof, _, _ in rows:
            g = s.dof(node, branch, dof)
            ci = s.case_names.index(case)
            if ci not in cases:
                cases.append(ci)
            dofs.append(g)
            cols.append(cases.index(ci))
        self.cases = cases
        self.y = np.array([r[4] for r in rows], float)
        V = np.diag([r[5] ** 2 for r in rows]) if V_m is None else np.asarray(V_m, float)
        self.L = np.linalg.cholesky(V)
        c = condense(s, dofs)
        self.c = c
        self.K_R = c.K_R
        self.F_R = c.F_R[:, cases]
        pos = {g: a for a, g in enumerate(c.retained)}
        self.row = np.array([pos[g] for g in dofs])     # retained index of each reading
        self.col = np.array(cols)                         # case column of each reading
        r = len(c.retained)
        # Every G_i scattered onto the retained DOFs (fixed joint rotations dropped).
        self.layout = []
        self.G = []
        for ji, j in enumerate(s.joints):
            idx = np.array([pos.get(int(g), -1) for g in j["dofs"]])
            keep = idx >= 0
            for pi, Gi in enumerate(j["G"]):
                Gr = np.zeros((r, r))
                np.add.at(Gr, (idx[keep][:, None], idx[keep][None, :]), Gi[np.ix_(keep, keep)])
                self.G.append(Gr)
                self.layout.append((ji, pi))
        self.G = np.array(self.G)                         # (p, r, r)
        self.joint_of = np.array([ji for ji, _ in self.layout])

    # -- helpers ---------------------------------------------------------------------------
    @property
    def n_params(self) -> int:
        return len(self.layout)

    def flatten(self, params) -> np.ndarray:
        return np.concatenate([np.asarray(p, float) for p in params])

    def split(self, k):
        out, i = [], 0
        for j in self.s.joints:
            p = len(j["G"])
            out.append(np.asarray(k[i:i + p]))
            i += p
        return out

    def scales(self, k) -> np.ndarray:
        """|k_p| floored at 1e-2 x the largest |k| of the same joint (and 1e-300)."""
        a = np.abs(k)
        big = np.array([a[self.joint_of == ji].max() for ji in range(len(self.s.joints))])
        return np.maximum(np.maximum(a, 1e-2 * big[self.joint_of]), 1e-300)

    def relative_step(self, k_from, k_to) -> float:
        return float(np.max(np.abs((k_to - k_from) / self.scales(k_from))))

    def admissible(self, k) -> bool:
        """Positive finite springs; a symmetric positive definite coupled matrix."""
        for j, kj in zip(self.s.joints, self.split(k)):
            if not np.all(np.isfinite(kj)):
                return False
            if j["model"] == "uncoupled":
                if not np.all(kj > 0):
                    return False
            else:
                try:
                    np.linalg.cholesky(_coupled_matrix(j["n"], kj))
                except np.linalg.LinAlgError:
                    return False
        return True

    def whiten(self, M):
        return sla.solve_triangular(self.L, M, lower=True)

    def gather(self, U) -> np.ndarray:
        """Retained x cases -> reading order (works on stacked (..., r, cases) too)."""
        return U[..., self.row, self.col]

    def K_overall(self, k) -> np.ndarray:
        return self.K_R + np.tensordot(k, self.G, axes=1)

    def response(self, k, jacobian: bool = True):
        """h(k) and, if asked, J = dh/dk with dU/dk_p = -K^-1 G_p U (Eq. 11)."""
        cf = sla.cho_factor(self.K_overall(k), lower=True)
        U = sla.cho_solve(cf, self.F_R)
        h = self.gather(U)
        if not jacobian:
            return h, None
        p, r, nc = self.n_params, U.shape[0], U.shape[1]
        GU = self.G @ U                                           # (p, r, nc)
        dU = sla.cho_solve(cf, GU.transpose(1, 0, 2).reshape(r, p * nc))
        dU = dU.reshape(r, p, nc).transpose(1, 0, 2)
        return h, -self.gather(dU).T                              # (n, p)

    def objective(self, k) -> float:
        h, _ = self.response(k, jacobian=False)
        rw = self.whiten(self.y - h)
        return float(rw @ rw)

    def fixed_point_applicable(self) -> bool:
        """Every retained DOF measured in every case."""
        have = np.zeros((len(self.c.retained), len(self.cases)), bool)
        have[self.row, self.col] = True
        return bool(have.all())

    def information(self, k):
        """Scaled information matrix D J^T V^-1 J D (D = scales), and h(k)."""
        h, J = self.response(k)
        Js = self.whiten(J) * self.scales(k)
        return Js.T @ Js, h


def _scaled_lstsq(Jw, r, scale):
    z = np.linalg.lstsq(Jw * scale, r, rcond=None)[0]
    return z * scale


def _record(iteration, method, objective, step, damping, values):
    return {"iteration": iteration, "method": method, "objective": objective,
            "max_relative_step": step, "damping": damping, "values": values}


def _damped_update(pr: Problem, k, target, f0, method, iteration):
    """Halve the step towards ``target`` until admissible and not worse than f0."""
    t = 1.0
    for _ in range(40):
        cand = k + t * (target - k)
        if pr.admissible(cand):
            f = pr.objective(cand)
            if np.isfinite(f) and f <= f0 * (1 + 1e-12) + 1e-300:
                return _record(iteration, method, f, pr.relative_step(k, cand), t, cand)
        t *= 0.5
    return _record(iteration, method, f0, 0.0, 0.0, k.copy())


def gauss_newton_step(pr: Problem, k, iteration: int = 1) -> dict:
    """One Gauss-Newton iteration (Eq. 11) from k."""
    h, J = pr.response(k)
    r = pr.whiten(pr.y - h)
    dk = _scaled_lstsq(pr.whiten(J), r, pr.scales(k))
    return _damped_update(pr, k, k + dk, float(r @ r), "newton", iteration)


def fixed_point_step(pr: Problem, k, iteration: int = 1) -> dict:
    """One fixed-point iteration (Eqs. 6-10): X_m k = F_R - K_R U_m solved by weighted least
    squares with V_e = K V_m K^T, i.e. on L^-1 K^-1 X_m and L^-1 K^-1 (F_R - K_R U_m)."""
    Um = np.zeros((len(pr.c.retained), len(pr.cases)))
    Um[pr.row, pr.col] = pr.y
    cf = sla.cho_factor(pr.K_overall(k), lower=True)
    p, r, nc = pr.n_params, Um.shape[0], Um.shape[1]
    GU = (pr.G @ Um).transpose(1, 0, 2).reshape(r, p * nc)
    AX = sla.cho_solve(cf, GU).reshape(r, p, nc).transpose(1, 0, 2)
    X = pr.gather(AX).T
    y = pr.gather(sla.cho_solve(cf, pr.F_R - pr.K_R @ Um))
    b = _scaled_lstsq(pr.whiten(X), pr.whiten(y), pr.scales(k))
    f0 = pr.objective(k)
    t = 1.0
    for _ in range(40):        # not a descent method: damped only to stay admissible
        cand = k + t * (b - k)
        if pr.admissible(cand):
            return _record(iteration, "fixed-point", pr.objective(cand), pr.relative_step(k, cand), t, cand)
        t *= 0.5
    return _damped_update(pr, k, k, f0, "fixed-point", iteration)


def _condition(pr: Problem, k) -> float:
    """Identifiability check: eigenvalue ratio of the scaled information matrix."""
    F, _ = pr.information(k)
    w = np.linalg.eigvalsh(F)
    ratio = w[0] / w[-1] if w[-1] > 0 else 0.0
    if not ratio > 1e-13:
        raise ValueError(f"not identifiable (eigenvalue ratio {ratio:.2e})")
    return 1.0 / ratio


def identify(pr: Problem, initial=None, *, schedule: str = "combined", fixed_point_steps: int = 3,
             max_iterations: int = 100, step_tol: float = 1e-9, objective_tol: float = 1e-14) -> dict:
    """The estimator of flexjoint.identify: fixed point then Gauss-Newton, covariance (Eq. 10)."""
    k = pr.flatten([j["nominal"] for j in pr.s.joints] if initial is None else initial)
    if len(pr.y) <= pr.n_params:
        raise ValueError("need more readings than parameters")
    _condition(pr, k)
    fp_steps = {"combined": fixed_point_steps, "newton": 0, "fixed-point": max_iterations}[schedule]
    if fp_steps and not pr.fixed_point_applicable():
        fp_steps = 0
    history, converged, it = [], False, 0
    while it < max_iterations:
        it += 1
        rec = fixed_point_step(pr, k, it) if it <= fp_steps else gauss_newton_step(pr, k, it)
        prev = history[-1]["objective"] if history else None
        k = rec["values"]
        history.append(rec)
        flat = prev is not None and abs(prev - rec["objective"]) <= objective_tol * max(prev, 1e-300)
        if rec["max_relative_step"] < step_tol or flat:
            converged = True
            if it <= fp_steps and schedule == "combined":
                continue               # the fixed point has settled; Newton confirms
            break
    condition = _condition(pr, k)
    F, h = pr.information(k)
    sc = pr.scales(k)
    cov = sla.cho_solve(sla.cho_factor(F, lower=True), np.eye(len(k))) * np.outer(sc, sc)
    std = np.sqrt(np.diag(cov))
    res = pr.whiten(pr.y - h)
    return {"values": k, "std": std, "covariance": cov, "correlation": cov / np.outer(std, std),
            "residuals": res, "chi2": float(res @ res), "dof": len(pr.y) - len(k), "iterations": it,
            "converged": converged, "condition": condition, "history": history}
