//! Small statistical helpers: the chi-square survival function through the regularized
//! incomplete gamma function (Numerical Recipes, 3rd ed., §6.2: series for x < a + 1,
//! continued fraction otherwise; its logarithm from the continued fraction in the far tail)
//! and ln Γ (Lanczos). Graded against SciPy over dof 1..1000 and p down to 1e-300 by
//! tests/python/test_stats_scipy.py.

/// ln Γ(x) for x > 0 (Lanczos, g = 7, n = 9; relative error below 1e-14).
pub fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        return (std::f64::consts::PI / (std::f64::consts::PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = G[0];
    let t = x + 7.5;
    for (i, g) in G.iter().enumerate().skip(1) {
        a += g / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Upper regularized incomplete gamma Q(a, x).
pub fn gamma_q(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    if x == f64::INFINITY {
        return 0.0;
    }
    if x < a + 1.0 {
        (1.0 - gamma_p_series(a, x)).clamp(0.0, 1.0)
    } else {
        (ln_prefactor(a, x).exp() * gamma_q_fraction(a, x)).clamp(0.0, 1.0)
    }
}

/// ln Q(a, x), accurate where Q underflows: for x ≥ a + 1 the logarithm of the continued
/// fraction form, ln Q = (−x + a ln x − ln Γ(a)) + ln(fraction), with nothing exponentiated.
pub fn ln_gamma_q(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x == f64::INFINITY {
        return f64::NEG_INFINITY;
    }
    if x < a + 1.0 {
        // Q is not small here (Q(a, a + 1) > 0.08 for every a ≥ 1/2).
        gamma_q(a, x).ln()
    } else {
        ln_prefactor(a, x) + gamma_q_fraction(a, x).ln()
    }
}

/// ln(xᵃ e⁻ˣ / Γ(a)).
fn ln_prefactor(a: f64, x: f64) -> f64 {
    -x + a * x.ln() - ln_gamma(a)
}

/// Lower regularized P(a, x) by its series (x < a + 1).
fn gamma_p_series(a: f64, x: f64) -> f64 {
    let (mut sum, mut del, mut ap) = (1.0 / a, 1.0 / a, a);
    for _ in 0..10_000 {
        ap += 1.0;
        del *= x / ap;
        sum += del;
        if del.abs() < sum.abs() * 1e-16 {
            break;
        }
    }
    sum * ln_prefactor(a, x).exp()
}

/// Q(a, x) / (xᵃ e⁻ˣ / Γ(a)) by the continued fraction (modified Lentz; x ≥ a + 1).
fn gamma_q_fraction(a: f64, x: f64) -> f64 {
    let tiny = 1e-300;
    let mut b = x + 1.0 - a;
    let mut c = 1.0 / tiny;
    let mut d = 1.0 / b;
    let mut h = d;
    for i in 1..10_000 {
        let an = -(i as f64) * (i as f64 - a);
        b += 2.0;
        d = an * d + b;
        if d.abs() < tiny {
            d = tiny;
        }
        c = b + an / c;
        if c.abs() < tiny {
            c = tiny;
        }
        d = 1.0 / d;
        let del = d * c;
        h *= del;
        if (del - 1.0).abs() < 1e-16 {
            break;
        }
    }
    h
}

/// P(χ²_k > x).
pub fn chi2_sf(x: f64, k: usize) -> f64 {
    if x.is_nan() {
        // No evidence either way is not "p = 1": an undefined statistic stays undefined.
        return f64::NAN;
    }
    if k == 0 {
        return 1.0;
    }
    gamma_q(0.5 * k as f64, 0.5 * x.max(0.0))
}

/// ln P(χ²_k > x), accurate where the survival function underflows (see [`ln_gamma_q`]).
pub fn chi2_log_sf(x: f64, k: usize) -> f64 {
    if x.is_nan() {
        return f64::NAN;
    }
    if k == 0 {
        return 0.0;
    }
    ln_gamma_q(0.5 * k as f64, 0.5 * x.max(0.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chi2_survival_matches_tables() {
        // Closed forms: k = 2 -> exp(-x/2); k = 1 -> erfc(sqrt(x/2)); tabulated quantiles.
        for x in [0.1, 1.0, 5.0, 30.0] {
            assert!((chi2_sf(x, 2) - (-x / 2.0f64).exp()).abs() < 1e-13);
        }
        assert!((chi2_sf(3.841458820694124, 1) - 0.05).abs() < 1e-10);
        assert!((chi2_sf(18.307038053275146, 10) - 0.05).abs() < 1e-10);
        assert!((chi2_sf(124.34211340400407, 100) - 0.05).abs() < 1e-9);
        assert!((ln_gamma(5.0) - 24f64.ln()).abs() < 1e-13);
        // log survival continues smoothly past underflow: k = 2 is exactly −x/2
        assert!((chi2_log_sf(2000.0, 2) + 1000.0).abs() < 1e-6);
        assert!((chi2_log_sf(50.0, 4) - chi2_sf(50.0, 4).ln()).abs() < 1e-9);
        // k = 4: Q(2, y) = e^-y (1 + y), far past underflow (y = 1500)
        assert!((chi2_log_sf(3000.0, 4) - (-1500.0 + 1501f64.ln())).abs() < 1e-9 * 1500.0);
    }
}
