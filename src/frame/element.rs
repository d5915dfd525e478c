//! The 2-node, 12-DOF space-frame element: local stiffness (Euler-Bernoulli or
//! Timoshenko) and the rotation to global axes. DOF order per element:
//! [u1 v1 w1 θx1 θy1 θz1 u2 v2 w2 θx2 θy2 θz2] (Przemieniecki, *Theory of Matrix
//! Structural Analysis*, 1968, eq. 5.116 with shear parameters Φ = 12EI/(G As L²)).
#![allow(non_snake_case)]

use super::model::Section;
use nalgebra::{Matrix3, SMatrix, Vector3};

/// A 12x12 element matrix in the DOF order of the module doc, row-major.
pub type Mat12 = [[f64; 12]; 12];

/// Direction cosines: rows are the element's bending (principal) axes x, y', z' in global
/// coordinates.
pub type Frame3 = [[f64; 3]; 3];

/// Bending properties about the principal axes of the section tensor.
#[derive(Debug, Clone, Copy)]
pub struct Principal {
    /// Angle from local y to principal y' about local x.
    pub alpha: f64,
    /// I1 = ∫y'² dA, the principal moment for bending about z' (m⁴).
    pub I1: f64,
    /// I2 = ∫z'² dA, the principal moment for bending about y' (m⁴).
    pub I2: f64,
}

/// Principal moments of (Iy, Iz, Iyz): I1 = ∫y'² dA (bending about z'),
/// I2 = ∫z'² dA (bending about y'), y' at angle alpha from y.
pub fn principal(sec: &Section) -> Principal {
    // Tensor in (y, z): [[∫y², ∫yz], [∫yz, ∫z²]] = [[Iz, Iyz], [Iyz, Iy]].
    let (a, b, c) = (sec.Iz, sec.Iyz, sec.Iy);
    if b == 0.0 {
        return Principal {
            alpha: 0.0,
            I1: a,
            I2: c,
        };
    }
    let alpha = 0.5 * (2.0 * b).atan2(a - c);
    let (s, co) = alpha.sin_cos();
    let I1 = a * co * co + 2.0 * b * s * co + c * s * s;
    let I2 = a * s * s - 2.0 * b * s * co + c * co * co;
    Principal { alpha, I1, I2 }
}

/// The element stiffness split by the property it is proportional to (EA, GJ, EI about
/// z', EI about y'), each in the principal frame; their sum is [`k_local`]. Member
/// stiffness errors of the diagnosis differentiate against these.
pub fn k_local_parts(sec: &Section, L: f64) -> [Mat12; 4] {
    let p = principal(sec);
    let (E, G, A, J) = (sec.E, sec.G, sec.A, sec.J);
    let (Iz, Iy) = (p.I1, p.I2);
    // Φ_y: shear in y' for bending about z'; Φ_z: shear in z' for bending about y'.
    let phi_y = sec.Asy.map_or(0.0, |As| 12.0 * E * Iz / (G * As * L * L));
    let phi_z = sec.Asz.map_or(0.0, |As| 12.0 * E * Iy / (G * As * L * L));
    let mut parts = [[[0.0; 12]; 12]; 4];
    let set = |k: &mut Mat12, i: usize, j: usize, v: f64| {
        k[i][j] = v;
        k[j][i] = v;
    };
    let ea = E * A / L;
    let k = &mut parts[0];
    set(k, 0, 0, ea);
    set(k, 6, 6, ea);
    set(k, 0, 6, -ea);
    let gj = G * J / L;
    let k = &mut parts[1];
    set(k, 3, 3, gj);
    set(k, 9, 9, gj);
    set(k, 3, 9, -gj);
    bending(&mut parts[2], E * Iz, phi_y, L, [1, 5, 7, 11], 1.0);
    bending(&mut parts[3], E * Iy, phi_z, L, [2, 4, 8, 10], -1.0);
    parts
}

/// One bending plane (DOFs [v1, θ1, v2, θ2]); `sign` = −1 for the x-z' plane, where
/// θy = −dw/dx.
fn bending(k: &mut Mat12, EI: f64, phi: f64, L: f64, d: [usize; 4], sign: f64) {
    plane(k, d, sign, L, EI / (L * L * L * (1.0 + phi)), 4.0 + phi, 2.0 - phi);
}

/// The pattern shared by a bending plane's stiffness and its Φ-derivative: translational
/// entries 12c, coupling ±6Lc, rotational entries `same`·L²c (same end) and `opposite`·L²c.
fn plane(k: &mut Mat12, d: [usize; 4], sign: f64, L: f64, c: f64, same: f64, opposite: f64) {
    let mut set = |i: usize, j: usize, v: f64| {
        k[d[i]][d[j]] = v;
        k[d[j]][d[i]] = v;
    };
    set(0, 0, 12.0 * c);
    set(2, 2, 12.0 * c);
    set(0, 2, -12.0 * c);
    set(0, 1, sign * 6.0 * L * c);
    set(0, 3, sign * 6.0 * L * c);
    set(1, 2, -sign * 6.0 * L * c);
    set(2, 3, -sign * 6.0 * L * c);
    set(1, 1, same * L * L * c);
    set(3, 3, same * L * L * c);
    set(1, 3, opposite * L * L * c);
}

/// Local element stiffness in the principal frame (x, y', z').
/// `I_z` = I1 (bending in the x-y' plane), `I_y` = I2 (bending in the x-z' plane).
pub fn k_local(sec: &Section, L: f64) -> Mat12 {
    let parts = k_local_parts(sec, L);
    let mut k = [[0.0; 12]; 12];
    for part in &parts {
        for i in 0..12 {
            for j in 0..12 {
                k[i][j] += part[i][j];
            }
        }
    }
    k
}

/// dk/dΦ of the two bending planes (x-y', x-z') at the section's current Φ: every entry of
/// the plane scales by −1/(1+Φ)² times the pattern (12, 6L, 3L², 3L²)·EI/L³, so shear
/// deformation enters the diagnosis with analytic sensitivities.
pub fn shear_derivatives(sec: &Section, L: f64) -> [Mat12; 2] {
    let p = principal(sec);
    let (E, G) = (sec.E, sec.G);
    let phis = [
        sec.Asy.map_or(0.0, |As| 12.0 * E * p.I1 / (G * As * L * L)),
        sec.Asz.map_or(0.0, |As| 12.0 * E * p.I2 / (G * As * L * L)),
    ];
    let planes = [([1usize, 5, 7, 11], 1.0, E * p.I1), ([2, 4, 8, 10], -1.0, E * p.I2)];
    let mut out = [[[0.0; 12]; 12]; 2];
    for (q, (d, sign, EI)) in planes.iter().enumerate() {
        let g = -EI / (L * L * L) / (1.0 + phis[q]).powi(2);
        plane(&mut out[q], *d, *sign, L, g, 3.0, 3.0);
    }
    out
}

/// dk/dL of [`k_local`] (principal frame), analytic: EA/L and GJ/L give −EA/L², −GJ/L²; a
/// bending plane's entries 12c, 6Lc, (4+Φ)L²c, (2−Φ)L²c with c = EI/(L³(1+Φ)) and
/// Φ = 12EI/(G As L²) (so dΦ/dL = −2Φ/L) are differentiated term by term. The rigid-zone
/// joint model needs it: a zone of length ℓ shortens the flexible part to L − ℓ.
pub fn k_local_dL(sec: &Section, L: f64) -> Mat12 {
    let p = principal(sec);
    let (E, G, A, J) = (sec.E, sec.G, sec.A, sec.J);
    let mut k = [[0.0; 12]; 12];
    let set = |k: &mut Mat12, i: usize, j: usize, v: f64| {
        k[i][j] = v;
        k[j][i] = v;
    };
    let ea = -E * A / (L * L);
    set(&mut k, 0, 0, ea);
    set(&mut k, 6, 6, ea);
    set(&mut k, 0, 6, -ea);
    let gj = -G * J / (L * L);
    set(&mut k, 3, 3, gj);
    set(&mut k, 9, 9, gj);
    set(&mut k, 3, 9, -gj);
    let planes = [
        ([1usize, 5, 7, 11], 1.0, E * p.I1, sec.Asy),
        ([2, 4, 8, 10], -1.0, E * p.I2, sec.Asz),
    ];
    for (d, sign, EI, As) in planes {
        let phi = As.map_or(0.0, |As| 12.0 * EI / (G * As * L * L));
        let dphi = -2.0 * phi / L;
        let c = EI / (L * L * L * (1.0 + phi));
        let dc = c * (-3.0 / L - dphi / (1.0 + phi));
        let t = 12.0 * dc;
        let cp = 6.0 * (c + L * dc);
        let q = 2.0 * L * c + L * L * dc;
        let same = dphi * L * L * c + (4.0 + phi) * q;
        let opposite = -dphi * L * L * c + (2.0 - phi) * q;
        let mut put = |i: usize, j: usize, v: f64| set(&mut k, d[i], d[j], v);
        put(0, 0, t);
        put(2, 2, t);
        put(0, 2, -t);
        put(0, 1, sign * cp);
        put(0, 3, sign * cp);
        put(1, 2, -sign * cp);
        put(2, 3, -sign * cp);
        put(1, 1, same);
        put(3, 3, same);
        put(1, 3, opposite);
    }
    k
}

/// d(Tᵀ K T)/dℓ for a rigid link e = ℓ u at end `end` (T = I + ℓ D, D the constant block
/// −\[u\]× in rows u, columns θ of that end) and dK/dℓ = `dK` of the flexible part:
/// Dᵀ K T + Tᵀ K D + Tᵀ dK T, everything global.
pub fn rigid_link_dl(K: &Mat12, dK: &Mat12, offsets: &[[f64; 3]; 2], end: usize, u: [f64; 3]) -> Mat12 {
    let (K, dK) = (m12(K), m12(dK));
    let T = link_matrix(offsets);
    let mut unit = [[0.0; 3]; 2];
    unit[end] = u;
    let D = link_matrix(&unit) - M12::identity();
    let Tt = T.transpose();
    let out = D.transpose() * (K * T) + Tt * (K * D) + Tt * (dK * T);
    array12(&out)
}

/// The 12x12 element matrix type of the algebra (stack-allocated), and conversions from and
/// to the [`Mat12`] arrays the rest of the crate stores.
type M12 = SMatrix<f64, 12, 12>;

fn m12(k: &Mat12) -> M12 {
    M12::from_fn(|i, j| k[i][j])
}

fn array12(k: &M12) -> Mat12 {
    std::array::from_fn(|i| std::array::from_fn(|j| k[(i, j)]))
}

fn frame3(lam: &Frame3) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| lam[i][j])
}

/// Why local axes could not be built.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum AxesError {
    /// The two end nodes coincide.
    ZeroLength,
    /// The orientation vector is parallel to the element axis.
    OrientationParallel,
}

/// The element's length and principal frame. `vecxz` lies in the local x-z plane;
/// local y = vecxz × x, z = x × y, then y', z' are rotated by the principal angle.
///
/// # Errors
///
/// [`AxesError::ZeroLength`] when the two ends coincide (relative to their distance from the
/// origin), [`AxesError::OrientationParallel`] when `vecxz` (or the default orientation) is
/// parallel to the element axis.
pub fn axes(xi: [f64; 3], xj: [f64; 3], vecxz: Option<[f64; 3]>, alpha: f64) -> Result<(f64, Frame3), AxesError> {
    let (xi, xj) = (Vector3::from(xi), Vector3::from(xj));
    let d = xj - xi;
    let L = d.norm();
    let scale = xi.norm().max(xj.norm()).max(1.0);
    if L <= 1e-12 * scale {
        return Err(AxesError::ZeroLength);
    }
    let ex = d / L;
    let v = Vector3::from(vecxz.unwrap_or(if ex[2].abs() > 1.0 - 1e-9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 0.0, 1.0]
    }));
    let y = v.cross(&ex);
    let ny = y.norm();
    if ny <= 1e-9 * v.norm().max(f64::MIN_POSITIVE) {
        return Err(AxesError::OrientationParallel);
    }
    let ey = y / ny;
    let ez = ex.cross(&ey);
    let (s, c) = alpha.sin_cos();
    let ey2 = ey * c + ez * s;
    let ez2 = ex.cross(&ey2);
    Ok((L, [ex.into(), ey2.into(), ez2.into()]))
}

/// Global element stiffness K_e = Tᵀ k T with T = diag(λ, λ, λ, λ): block by block,
/// K_ab = λᵀ k_ab λ (the zero blocks of T are never multiplied).
pub fn k_global(k: &Mat12, lam: &Frame3) -> Mat12 {
    let (k, l) = (m12(k), frame3(lam));
    let lt = l.transpose();
    let mut K = M12::zeros();
    for a in 0..4 {
        for b in 0..4 {
            let blk = k.fixed_view::<3, 3>(3 * a, 3 * b);
            K.fixed_view_mut::<3, 3>(3 * a, 3 * b).copy_from(&(lt * (blk * l)));
        }
    }
    array12(&K)
}

/// T = diag(T_1, T_2), T_i = \[\[I, −\[e_i\]×\], \[0, I\]\]: the rigid links of [`rigid_link`].
fn link_matrix(offsets: &[[f64; 3]; 2]) -> M12 {
    let mut T = M12::identity();
    for (end, e) in offsets.iter().enumerate() {
        // −[e]× in rows u, columns θ.
        let o = 6 * end;
        T.fixed_view_mut::<3, 3>(o, o + 3)
            .copy_from(&(-Vector3::from(*e).cross_matrix()));
    }
    T
}

/// Rigid links at the element ends: with e_i the offset (global) from end node i to the
/// flexible end, the flexible end moves as u + θ × e_i = u − \[e_i\]× θ, so
/// K_node = Tᵀ K T with T = diag(T_1, T_2), T_i = `[[I, −[e_i]×], [0, I]]`
/// (Nastran's WA/WB offsets; OpenSees' rigidLink beam).
pub fn rigid_link(K: &Mat12, offsets: &[[f64; 3]; 2]) -> Mat12 {
    if offsets.iter().all(|e| e.iter().all(|&x| x == 0.0)) {
        return *K;
    }
    let T = link_matrix(offsets);
    array12(&(T.transpose() * (m12(K) * T)))
}

/// A member whose end nodes sit at `x` and whose flexible part starts at rigid-link offsets
/// `offsets` from them: the flexible part's length and principal frame (they follow the
/// offset end points, as OpenSees' `-jntOffset` and Nastran's WA/WB do), its local stiffness
/// and the global 12x12 matrix on the node DOFs, Tᵀ (λᵀ k λ) T.
pub struct OffsetElement {
    /// Length of the flexible part, between the offset end points (m).
    pub L: f64,
    /// Its principal frame (rows x, y', z' in global coordinates).
    pub lam: Frame3,
    /// Its local 12x12 stiffness in that frame.
    pub k_local: Mat12,
    /// The global 12x12 matrix on the node DOFs, Tᵀ (λᵀ k_local λ) T.
    pub K: Mat12,
}

/// Build an [`OffsetElement`] (the assembly's element matrix).
///
/// # Errors
///
/// The errors of [`axes`] between the offset ends.
pub fn offset_element(
    sec: &Section,
    x: [[f64; 3]; 2],
    vecxz: Option<[f64; 3]>,
    offsets: &[[f64; 3]; 2],
) -> Result<OffsetElement, AxesError> {
    let end = |i: usize| {
        [
            x[i][0] + offsets[i][0],
            x[i][1] + offsets[i][1],
            x[i][2] + offsets[i][2],
        ]
    };
    let (L, lam) = axes(end(0), end(1), vecxz, principal(sec).alpha)?;
    let k_local = k_local(sec, L);
    let K = rigid_link(&k_global(&k_local, &lam), offsets);
    Ok(OffsetElement { L, lam, k_local, K })
}

/// One end of an element: its first node (i) or its second (j).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum End {
    /// The first node.
    I,
    /// The second node.
    J,
}

impl End {
    /// The end of index 0 (i) or 1 (j); None for any other index.
    pub fn from_index(end: usize) -> Option<End> {
        match end {
            0 => Some(End::I),
            1 => Some(End::J),
            _ => None,
        }
    }

    fn index(self) -> usize {
        match self {
            End::I => 0,
            End::J => 1,
        }
    }
}

/// ∂K/∂e of [`offset_element`] for the offset of end `end` along the unit vector `dir`
/// (global axes), by central differences with step `h` (m). The offset moves three things at once — the rigid
/// link, the flexible length and the member's axes — so the derivative is taken of the
/// element's own matrix rather than written term by term; the truncation error is
/// O(h²/L²) of K, the rounding error O(ε L/h).
///
/// # Errors
///
/// The errors of [`offset_element`] at either shifted offset.
pub fn offset_element_derivative(
    sec: &Section,
    x: [[f64; 3]; 2],
    vecxz: Option<[f64; 3]>,
    offsets: &[[f64; 3]; 2],
    end: End,
    dir: [f64; 3],
    h: f64,
) -> Result<Mat12, AxesError> {
    let shifted = |s: f64| {
        let mut o = *offsets;
        for (o, u) in o[end.index()].iter_mut().zip(dir) {
            *o += s * u;
        }
        offset_element(sec, x, vecxz, &o).map(|e| e.K)
    };
    let (kp, km) = (shifted(h)?, shifted(-h)?);
    let mut d = [[0.0; 12]; 12];
    for i in 0..12 {
        for j in 0..12 {
            d[i][j] = (kp[i][j] - km[i][j]) / (2.0 * h);
        }
    }
    Ok(d)
}

/// Rotate a 12-vector of global end displacements to the element's principal frame
/// (λ applied to each of the four 3-vectors).
pub fn to_local(u: &[f64; 12], lam: &Frame3) -> [f64; 12] {
    let l = frame3(lam);
    let mut out = [0.0; 12];
    for b in 0..4 {
        let v = l * Vector3::from_column_slice(&u[3 * b..3 * b + 3]);
        out[3 * b..3 * b + 3].copy_from_slice(v.as_slice());
    }
    out
}

#[cfg(test)]
#[path = "element_reference.rs"]
mod reference;

#[cfg(test)]
mod tests {
    use super::*;

    /// The nalgebra algebra against the array code it replaced ([`reference`]), on 500 seeded
    /// random elements: random ends, orientation, principal angle, product of inertia, shear
    /// areas and rigid offsets at both ends. Same matrices to round-off (1e-14 of the largest
    /// entry), and the frames and local displacements likewise.
    #[test]
    fn nalgebra_algebra_matches_the_array_code() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(12);
        let mut r = |a: f64, b: f64| rng.random_range(a..b);
        let (mut worst, mut exact) = (0.0f64, 0usize);
        for _ in 0..500 {
            let mut s = sec(r(-0.9e-8, 0.9e-8));
            if r(0.0, 1.0) < 0.5 {
                s.Asy = Some(r(1e-5, 1e-4));
                s.Asz = Some(r(1e-5, 1e-4));
            }
            let p = principal(&s);
            let xi = [r(-2.0, 2.0), r(-2.0, 2.0), r(-2.0, 2.0)];
            let xj = [r(-2.0, 2.0), r(-2.0, 2.0), r(-2.0, 2.0)];
            let v = if r(0.0, 1.0) < 0.3 {
                None
            } else {
                Some([r(-1.0, 1.0), r(-1.0, 1.0), r(-1.0, 1.0)])
            };
            let (Ln, lamn) = axes(xi, xj, v, p.alpha).unwrap();
            let (Lo, lamo) = reference::axes(xi, xj, v, p.alpha).unwrap();
            assert!((Ln - Lo).abs() <= 1e-15 * Lo);
            for i in 0..3 {
                for j in 0..3 {
                    assert!((lamn[i][j] - lamo[i][j]).abs() <= 1e-15, "lambda [{i}][{j}]");
                }
            }
            let k = k_local(&s, Lo);
            let offsets = [
                [r(-0.05, 0.05), r(-0.05, 0.05), r(-0.05, 0.05)],
                [r(-0.05, 0.05), 0.0, r(-0.05, 0.05)],
            ];
            let u = [0.6, 0.0, 0.8];
            let Kg = k_global(&k, &lamo);
            let pairs = [
                (Kg, reference::k_global(&k, &lamo)),
                (rigid_link(&Kg, &offsets), reference::rigid_link(&Kg, &offsets)),
                (
                    rigid_link_dl(&Kg, &k_local_dL(&s, Lo), &offsets, 1, u),
                    reference::rigid_link_dl(&Kg, &k_local_dL(&s, Lo), &offsets, 1, u),
                ),
            ];
            for (new, old) in pairs {
                let scale = old.iter().flatten().fold(0.0f64, |a, x| a.max(x.abs()));
                let d = (0..144)
                    .map(|n| (new[n / 12][n % 12] - old[n / 12][n % 12]).abs())
                    .fold(0.0, f64::max);
                assert!(d <= 1e-14 * scale, "difference {d:e} of {scale:e}");
                worst = worst.max(d / scale);
                exact += usize::from(d == 0.0);
            }
            let ue: [f64; 12] = std::array::from_fn(|i| (i as f64 - 5.5) * 1e-3);
            let (a, b) = (to_local(&ue, &lamo), reference::to_local(&ue, &lamo));
            assert!((0..12).all(|i| (a[i] - b[i]).abs() <= 1e-17));
        }
        eprintln!("nalgebra vs arrays: worst relative difference {worst:e}; {exact} of 1500 matrices bit-identical");
    }

    #[test]
    fn k_local_dl_matches_central_differences_with_and_without_shear() {
        for shear in [None, Some(1.0e-4)] {
            let sec = Section {
                Asy: shear,
                Asz: shear.map(|a| 2.0 * a),
                ..sec(0.0)
            };
            let (L, h) = (0.7, 1e-5);
            let d = k_local_dL(&sec, L);
            let (kp, km) = (k_local(&sec, L + h), k_local(&sec, L - h));
            let scale = k_local(&sec, L).iter().flatten().fold(0.0f64, |a, v| a.max(v.abs())) / L;
            for i in 0..12 {
                for j in 0..12 {
                    let fd = (kp[i][j] - km[i][j]) / (2.0 * h);
                    assert!(
                        (d[i][j] - fd).abs() <= 1e-6 * scale,
                        "{shear:?} [{i}][{j}]: {} vs {fd}",
                        d[i][j]
                    );
                }
            }
        }
    }

    fn sec(Iyz: f64) -> Section {
        Section {
            id: "s".into(),
            E: 200e9,
            G: 80e9,
            A: 4e-4,
            Iy: 2e-8,
            Iz: 1e-8,
            Iyz,
            J: 3e-8,
            Asy: None,
            Asz: None,
        }
    }

    #[test]
    fn principal_moments_preserve_invariants() {
        let p = principal(&sec(0.4e-8));
        let s = sec(0.4e-8);
        assert!((p.I1 + p.I2 - (s.Iy + s.Iz)).abs() < 1e-20);
        // det of the tensor is invariant
        let det = s.Iy * s.Iz - s.Iyz * s.Iyz;
        assert!((p.I1 * p.I2 - det).abs() < 1e-30);
    }

    #[test]
    fn global_stiffness_is_symmetric() {
        let s = sec(0.3e-8);
        let p = principal(&s);
        let (L, lam) = axes([0.1, 0.2, 0.3], [1.0, -0.5, 0.9], Some([0.3, 0.2, 1.0]), p.alpha).unwrap();
        let K = k_global(&k_local(&s, L), &lam);
        for i in 0..12 {
            for j in 0..12 {
                assert!((K[i][j] - K[j][i]).abs() <= 1e-9 * K[i][i].abs().max(K[j][j].abs()));
            }
        }
    }

    #[test]
    fn shear_derivative_matches_finite_difference() {
        let mut s = sec(0.0);
        let L = 0.3;
        let h = 1e-6;
        let As_for = |phi: f64, I: f64| 12.0 * s.E * I / (s.G * phi * L * L);
        let p = principal(&s);
        let d = shear_derivatives(&s, L);
        s.Asy = Some(As_for(h, p.I1));
        s.Asz = Some(As_for(h, p.I2));
        let kp = k_local(&s, L);
        s.Asy = None;
        s.Asz = None;
        let k0 = k_local(&s, L);
        let scale = k0.iter().flatten().fold(0.0f64, |a, v| a.max(v.abs()));
        for i in 0..12 {
            for j in 0..12 {
                let fd = (kp[i][j] - k0[i][j]) / h;
                assert!(
                    (fd - d[0][i][j] - d[1][i][j]).abs() < 1e-4 * scale,
                    "{i},{j}: {fd} vs {}",
                    d[0][i][j] + d[1][i][j]
                );
            }
        }
    }

    #[test]
    fn axes_errors() {
        assert_eq!(axes([0.0; 3], [0.0; 3], None, 0.0).unwrap_err(), AxesError::ZeroLength);
        assert_eq!(
            axes([0.0; 3], [1.0, 0.0, 0.0], Some([2.0, 0.0, 0.0]), 0.0).unwrap_err(),
            AxesError::OrientationParallel
        );
    }
}
