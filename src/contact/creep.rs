//! Kalker's linear creep coefficients of a Hertzian wheel–rail contact.
//!
//! The contact ellipse follows from Hertz's theory: with the undeformed gap
//! `h = A x² + B y²` (`x` rolling, `y` lateral; `A = 1/(2 r_x)`, `B = 1/(2 r_y)` from the sum of
//! both bodies' curvatures in each direction), the normal load `N` and the contact modulus `E*`
//! of two equal steels (`1/E* = 2 (1 − ν²)/E`, i.e. `E* = G/(1 − ν)`), the semi-axes `a` (along
//! `x`) and `b` (along `y`) satisfy (K. L. Johnson, *Contact Mechanics*, Cambridge 1985, §3.5)
//!
//! ```text
//! B/A = ((a/b)² E(e) − K(e)) / (K(e) − E(e))    (a ≥ b; swap the roles of x and y if a < b)
//! a³  = 3 N (K(e) − E(e)) / (2π E* e² A),        e² = 1 − (b/a)²
//! ```
//!
//! with the complete elliptic integrals `K`, `E` of modulus `e`. Kalker's linear theory then
//! gives the creep forces `F_x = −G a b C₁₁ ξ`, `F_y = −G a b C₂₂ η` (spin neglected): the
//! creep coefficients `f₁₁ = G a b C₁₁`, `f₂₂ = G a b C₂₂`.
//!
//! `C₁₁`, `C₂₂`, `C₂₃` come from Kalker's Table E.3 (J. J. Kalker, *Three-Dimensional Elastic
//! Bodies in Rolling Contact*, Kluwer 1990), as the open-source program CONTACT transcribes it
//! (E. A. H. Vollebregt, `github.com/eve70a/CONTACT`, `src/m_hertz.f90`, subroutine `linrol`,
//! Apache 2.0): for `g = min(a/b, b/a) = 0.1, 0.2, …, 1` and `ν = 0, ¼, ½`. Between the rows
//! the coefficients are interpolated linearly in `g`; between the Poisson ratios their
//! reciprocals are interpolated by the parabola through `ν = 0, ¼, ½` (the same rule as
//! CONTACT). Outside `0.1 ≤ a/b ≤ 10` the table does not reach and the coefficients are
//! refused.

use thiserror::Error;

/// Rows of Kalker's Table E.3: `g = 0.1, 0.2, …, 1.0`; per row `[C₁₁; C₂₂; C₂₃]`, each at
/// `ν = 0, ¼, ½`. (Kalker's 3.14 are table values, not π.) `SLENDER_ACROSS`: `a/b = g` (the ellipse short in the rolling direction);
/// `SLENDER_ALONG`: `b/a = g` (long in the rolling direction). Both end in the circle (`g = 1`).
#[allow(clippy::approx_constant)]
const SLENDER_ACROSS: [[[f64; 3]; 3]; 10] = [
    [
        [2.51, 3.31, 4.85],
        [2.51, 2.52, 2.53],
        [0.334, 0.473, 0.731],
    ],
    [
        [2.59, 3.37, 4.81],
        [2.59, 2.63, 2.66],
        [0.483, 0.603, 0.809],
    ],
    [
        [2.68, 3.44, 4.80],
        [2.68, 2.75, 2.81],
        [0.607, 0.715, 0.889],
    ],
    [
        [2.78, 3.53, 4.82],
        [2.78, 2.88, 2.98],
        [0.720, 0.823, 0.977],
    ],
    [[2.88, 3.62, 4.83], [2.88, 3.01, 3.14], [0.827, 0.929, 1.07]],
    [[2.98, 3.72, 4.91], [2.98, 3.14, 3.31], [0.930, 1.03, 1.18]],
    [[3.09, 3.81, 4.97], [3.09, 3.28, 3.48], [1.03, 1.14, 1.29]],
    [[3.19, 3.91, 5.05], [3.19, 3.41, 3.65], [1.13, 1.25, 1.40]],
    [[3.29, 4.01, 5.12], [3.29, 3.54, 3.82], [1.23, 1.36, 1.51]],
    [[3.40, 4.12, 5.20], [3.40, 3.67, 3.98], [1.33, 1.47, 1.63]],
];

/// See [`SLENDER_ACROSS`].
const SLENDER_ALONG: [[[f64; 3]; 3]; 10] = [
    [[10.7, 11.7, 12.9], [10.7, 12.8, 16.0], [12.2, 14.6, 18.0]],
    [[6.96, 7.78, 8.82], [6.96, 8.14, 9.79], [5.72, 6.63, 7.89]],
    [[5.57, 6.34, 7.34], [5.57, 6.40, 7.51], [3.79, 4.32, 5.01]],
    [[4.84, 5.57, 6.57], [4.84, 5.48, 6.31], [2.88, 3.24, 3.70]],
    [[4.37, 5.10, 6.11], [4.37, 4.90, 5.56], [2.35, 2.62, 2.96]],
    [[4.06, 4.78, 5.80], [4.06, 4.50, 5.04], [2.01, 2.23, 2.50]],
    [[3.82, 4.54, 5.58], [3.82, 4.21, 4.67], [1.76, 1.95, 2.18]],
    [[3.65, 4.36, 5.42], [3.65, 3.99, 4.39], [1.58, 1.75, 1.94]],
    [[3.51, 4.22, 5.30], [3.51, 3.81, 4.16], [1.44, 1.59, 1.77]],
    [[3.40, 4.12, 5.20], [3.40, 3.67, 3.98], [1.33, 1.47, 1.63]],
];

/// Smallest `min(a/b, b/a)` of Kalker's table.
pub const MIN_TABLE_RATIO: f64 = 0.1;

/// Why a contact has no creep coefficients.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CreepError {
    /// An input out of its range.
    #[error("{field} = {value}: {allowed}")]
    Range {
        /// What the value is.
        field: &'static str,
        /// The value.
        value: f64,
        /// The allowed range.
        allowed: String,
    },
    /// The ellipse is more slender than Kalker's table reaches.
    #[error(
        "the contact ellipse has a/b = {a_over_b:.4} (a along the rail): Kalker's table covers \
         0.1 ≤ a/b ≤ 10; give the creep coefficients instead"
    )]
    OutsideTable {
        /// The ellipse's `a/b`.
        a_over_b: f64,
    },
}

/// The complete elliptic integrals `(K(k), E(k))` of modulus `0 ≤ k < 1`, by the
/// arithmetic–geometric mean (to the last bits in a few iterations).
#[must_use]
pub fn elliptic_k_e(k: f64) -> (f64, f64) {
    let (mut a, mut b) = (1.0_f64, (1.0 - k * k).sqrt());
    let mut sum = 0.5 * k * k;
    let mut pow = 0.5;
    for _ in 0..40 {
        // c_{n+1} = (a_n − b_n)/2; E = K (1 − Σ 2^{n−1} c_n²) with c₀ = k.
        let c = 0.5 * (a - b);
        if c.abs() <= 1e-17 * a {
            break;
        }
        pow *= 2.0;
        sum += pow * c * c;
        let (an, bn) = (0.5 * (a + b), (a * b).sqrt());
        a = an;
        b = bn;
    }
    let kk = std::f64::consts::FRAC_PI_2 / a;
    (kk, kk * (1.0 - sum))
}

/// `(K(e) − E(e))/e²` of modulus `e`, without the cancellation of small `e` (the series
/// `π/4 (1 + 3e²/8 + 45e⁴/256 + …)` below `e = 1e-3`).
fn k_minus_e_over_e2(e: f64) -> f64 {
    if e < 1e-3 {
        let e2 = e * e;
        std::f64::consts::FRAC_PI_4 * (1.0 + 3.0 / 8.0 * e2 + 45.0 / 256.0 * e2 * e2)
    } else {
        let (k, ee) = elliptic_k_e(e);
        (k - ee) / (e * e)
    }
}

/// The curvature ratio `(large)/(small)` of an ellipse of eccentricity `e` (Johnson's
/// `B/A = ((a/b)² E − K)/(K − E)`), increasing from 1 at `e = 0`.
fn curvature_ratio(e: f64) -> f64 {
    let (k, ee) = elliptic_k_e(e);
    let g2 = 1.0 - e * e;
    (ee / g2 - k) / (k_minus_e_over_e2(e) * e * e)
}

/// A Hertzian contact ellipse.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HertzEllipse {
    /// Semi-axis in the rolling direction, m.
    pub a_m: f64,
    /// Semi-axis across, m.
    pub b_m: f64,
    /// Peak pressure, Pa.
    pub p0_pa: f64,
}

impl HertzEllipse {
    /// The ellipse of the gap `A x² + B y²` (`a_curv = A`, `b_curv = B`, 1/m, both > 0) under
    /// the normal load `normal_n` (N, > 0) for the contact modulus `e_star_pa` (Pa).
    #[must_use]
    pub fn solve(a_curv: f64, b_curv: f64, normal_n: f64, e_star_pa: f64) -> Self {
        let (small, large) = (a_curv.min(b_curv), a_curv.max(b_curv));
        let target = large / small;
        // Bisection on e in [0, 1): the ratio increases monotonically from 1 to ∞.
        let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
        if target > 1.0 {
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if mid == lo || mid == hi {
                    break;
                }
                if curvature_ratio(mid) < target {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
        } else {
            hi = 0.0;
        }
        let e = 0.5 * (lo + hi);
        // The major semi-axis lies along the smaller curvature.
        let major = (3.0 * normal_n * k_minus_e_over_e2(e)
            / (2.0 * std::f64::consts::PI * e_star_pa * small))
            .cbrt();
        let minor = major * (1.0 - e * e).sqrt();
        let (a_m, b_m) = if a_curv <= b_curv {
            (major, minor)
        } else {
            (minor, major)
        };
        let p0_pa = 3.0 * normal_n / (2.0 * std::f64::consts::PI * a_m * b_m);
        Self { a_m, b_m, p0_pa }
    }
}

/// Kalker's coefficients `[C₁₁, C₂₂, C₂₃]` of an ellipse of `a/b = a_over_b` at Poisson's ratio
/// `nu`.
///
/// # Errors
/// `nu` outside `[0, 0.5]`, or `a/b` outside `[0.1, 10]`.
pub fn kalker_coefficients(nu: f64, a_over_b: f64) -> Result<[f64; 3], CreepError> {
    if !(nu.is_finite() && (0.0..=0.5).contains(&nu)) {
        return Err(CreepError::Range {
            field: "Poisson's ratio",
            value: nu,
            allowed: "must be in [0, 0.5] (Kalker's table)".into(),
        });
    }
    let (table, g) = if a_over_b <= 1.0 {
        (&SLENDER_ACROSS, a_over_b)
    } else {
        (&SLENDER_ALONG, 1.0 / a_over_b)
    };
    // A tolerance of a few ulps keeps g = 0.1 itself inside.
    if !(g.is_finite() && g >= MIN_TABLE_RATIO * (1.0 - 1e-12)) {
        return Err(CreepError::OutsideTable { a_over_b });
    }
    let s = (g * 10.0 - 1.0).clamp(0.0, 9.0);
    let row = (s.floor() as usize).min(8);
    let w = s - row as f64;
    // Weights of the parabola through ν = 0, ¼, ½.
    let l = [
        8.0 * (nu - 0.25) * (nu - 0.5),
        -16.0 * nu * (nu - 0.5),
        8.0 * nu * (nu - 0.25),
    ];
    let mut out = [0.0; 3];
    for (c, o) in out.iter_mut().enumerate() {
        let mut inv = 0.0;
        for (n, ln) in l.iter().enumerate() {
            let v = (1.0 - w) * table[row][c][n] + w * table[row + 1][c][n];
            inv += ln / v;
        }
        *o = 1.0 / inv;
    }
    Ok(out)
}

/// The linear creep of one wheel–rail contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearCreep {
    /// The contact ellipse.
    pub ellipse: HertzEllipse,
    /// Kalker's `[C₁₁, C₂₂, C₂₃]`.
    pub c: [f64; 3],
    /// Longitudinal creep coefficient `f₁₁ = G a b C₁₁`, N.
    pub f11_n: f64,
    /// Lateral creep coefficient `f₂₂ = G a b C₂₂`, N.
    pub f22_n: f64,
}

/// The contact of a wheel of rolling radius `wheel_radius_m` and transverse tread radius
/// `tread_radius_m` (`None`: a straight cone) on a rail of crown radius `crown_radius_m`
/// (longitudinally straight) under `normal_n`, for steels of shear modulus `shear_modulus_pa`
/// and Poisson's ratio `nu`: its Hertz ellipse and Kalker's linear creep coefficients.
///
/// # Errors
/// A radius, load or modulus that is not positive, `nu` outside `[0, 0.5]`, or an ellipse
/// outside Kalker's table.
pub fn linear_creep(
    wheel_radius_m: f64,
    tread_radius_m: Option<f64>,
    crown_radius_m: f64,
    normal_n: f64,
    shear_modulus_pa: f64,
    nu: f64,
) -> Result<LinearCreep, CreepError> {
    let positive = |field: &'static str, value: f64| {
        if value.is_finite() && value > 0.0 {
            Ok(())
        } else {
            Err(CreepError::Range {
                field,
                value,
                allowed: "must be > 0".into(),
            })
        }
    };
    positive("wheel rolling radius (m)", wheel_radius_m)?;
    positive("rail crown radius (m)", crown_radius_m)?;
    if let Some(r) = tread_radius_m {
        positive("wheel tread radius (m)", r)?;
    }
    positive("wheel load (N)", normal_n)?;
    positive("shear modulus (Pa)", shear_modulus_pa)?;
    let a_curv = 0.5 / wheel_radius_m;
    let b_curv = 0.5 * (1.0 / crown_radius_m + tread_radius_m.map_or(0.0, |r| 1.0 / r));
    let e_star = shear_modulus_pa / (1.0 - nu);
    let ellipse = HertzEllipse::solve(a_curv, b_curv, normal_n, e_star);
    let c = kalker_coefficients(nu, ellipse.a_m / ellipse.b_m)?;
    let gab = shear_modulus_pa * ellipse.a_m * ellipse.b_m;
    Ok(LinearCreep {
        ellipse,
        c,
        f11_n: gab * c[0],
        f22_n: gab * c[1],
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn elliptic_integrals_match_their_closed_forms() {
        // k = 1/√2: K = Γ(1/4)²/(4√π), and Legendre's relation gives E = π/(4K) + K/2.
        let gamma_quarter = 3.625_609_908_221_908_f64;
        let k_exact = gamma_quarter * gamma_quarter / (4.0 * PI.sqrt());
        let e_exact = PI / (4.0 * k_exact) + 0.5 * k_exact;
        let (k, e) = elliptic_k_e(std::f64::consts::FRAC_1_SQRT_2);
        assert!((k - k_exact).abs() <= 4e-16 * k_exact, "{k} vs {k_exact}");
        assert!((e - e_exact).abs() <= 4e-16 * e_exact, "{e} vs {e_exact}");
        let (k0, e0) = elliptic_k_e(0.0);
        assert_eq!((k0, e0), (PI / 2.0, PI / 2.0));
        // Legendre's relation at another modulus: E K' + E' K − K K' = π/2.
        let (kk, ee) = (0.6_f64, 0.8_f64);
        let (k1, e1) = elliptic_k_e(kk);
        let (k2, e2) = elliptic_k_e(ee);
        let legendre = e1 * k2 + e2 * k1 - k1 * k2;
        assert!((legendre - PI / 2.0).abs() < 1e-14, "{legendre}");
    }

    #[test]
    fn a_circle_has_hertz_closed_form_radius() {
        // Equal curvatures: a = b = (3 N R / (4 E*))^(1/3), R = 1/(2A).
        let (r, n, es) = (0.46, 80e3, 1.15e11);
        let h = HertzEllipse::solve(0.5 / r, 0.5 / r, n, es);
        let a = (3.0 * n * r / (4.0 * es)).cbrt();
        assert!((h.a_m - a).abs() <= 1e-14 * a && (h.b_m - a).abs() <= 1e-14 * a);
        // Nearly a circle: the series branch agrees with the closed form.
        let h2 = HertzEllipse::solve(0.5 / r, 0.5 / r * (1.0 + 1e-9), n, es);
        assert!((h2.a_m - a).abs() <= 1e-8 * a, "{} vs {a}", h2.a_m);
    }

    #[test]
    fn an_ellipse_satisfies_johnsons_three_equations() {
        // A wheel of r = 0.46 m on a crown of 0.3 m: the ellipse is long in the rolling
        // direction. Check Johnson's equations for A, B and the load with p₀.
        let (ac, bc, n, es) = (0.5 / 0.46, 0.5 / 0.3, 75e3, 1.154e11);
        let h = HertzEllipse::solve(ac, bc, n, es);
        assert!(h.a_m > h.b_m);
        let e = (1.0 - (h.b_m / h.a_m).powi(2)).sqrt();
        let (k, ee) = elliptic_k_e(e);
        let pre = h.p0_pa / es * h.b_m / (e * e * h.a_m * h.a_m);
        let a_back = pre * (k - ee);
        let b_back = pre * ((h.a_m / h.b_m).powi(2) * ee - k);
        assert!((a_back - ac).abs() <= 1e-10 * ac, "{a_back} vs {ac}");
        assert!((b_back - bc).abs() <= 1e-10 * bc, "{b_back} vs {bc}");
        let load = 2.0 / 3.0 * PI * h.a_m * h.b_m * h.p0_pa;
        assert!((load - n).abs() <= 1e-12 * n);
        // Swapping the curvatures swaps the axes.
        let s = HertzEllipse::solve(bc, ac, n, es);
        assert!((s.a_m - h.b_m).abs() <= 1e-14 && (s.b_m - h.a_m).abs() <= 1e-14);
    }

    #[test]
    fn the_table_reproduces_kalker_at_its_nodes_and_interpolates_between() {
        let c = kalker_coefficients(0.25, 1.0).unwrap();
        assert!((c[0] - 4.12).abs() < 1e-12 && (c[1] - 3.67).abs() < 1e-12);
        assert!((c[2] - 1.47).abs() < 1e-12);
        let c = kalker_coefficients(0.0, 0.5).unwrap();
        assert!((c[0] - 2.88).abs() < 1e-12 && (c[1] - 2.88).abs() < 1e-12);
        let c = kalker_coefficients(0.5, 2.0).unwrap();
        assert!((c[0] - 6.11).abs() < 1e-12 && (c[1] - 5.56).abs() < 1e-12);
        // Halfway between the rows a/b = 0.6 and 0.7 at ν = ¼: the mean.
        let c = kalker_coefficients(0.25, 0.65).unwrap();
        assert!((c[0] - 0.5 * (3.72 + 3.81)).abs() < 1e-12, "{}", c[0]);
        // The end rows: the smallest ratio of each side is the table's first row.
        let c = kalker_coefficients(0.25, 10.0).unwrap();
        assert!((c[0] - 11.7).abs() < 1e-12 && (c[1] - 12.8).abs() < 1e-12);
        assert!(kalker_coefficients(0.25, 0.099).is_err());
        assert!(kalker_coefficients(0.25, 10.2).is_err());
        assert!(kalker_coefficients(0.6, 1.0).is_err());
    }

    #[test]
    fn the_slender_row_approaches_kalkers_asymptotes() {
        // As a/b → 0, C₁₁ → π²/(4(1 − ν)) and C₂₂ → π²/4 (Kalker 1990): the table's first row
        // (a/b = 0.1) is within 3 % of them at every ν, which checks the transcription.
        for (n, nu) in [0.0, 0.25, 0.5].iter().enumerate() {
            let c11 = PI * PI / (4.0 * (1.0 - nu));
            let c22 = PI * PI / 4.0;
            let t = SLENDER_ACROSS[0];
            assert!(
                (t[0][n] - c11).abs() < 0.03 * c11,
                "C11 {} vs {c11}",
                t[0][n]
            );
            assert!(
                (t[1][n] - c22).abs() < 0.03 * c22,
                "C22 {} vs {c22}",
                t[1][n]
            );
        }
        // At ν = 0 Kalker's longitudinal and lateral coefficients coincide for every ellipse:
        // C₁₁ = C₂₂ on every row of both sides.
        for t in SLENDER_ACROSS.iter().chain(SLENDER_ALONG.iter()) {
            assert_eq!(t[0][0], t[1][0]);
        }
        // The two sides meet in the circle.
        assert_eq!(SLENDER_ACROSS[9], SLENDER_ALONG[9]);
    }

    #[test]
    fn creep_coefficients_of_a_new_wheel_on_a_new_rail() {
        let c = linear_creep(0.46, None, 0.3, 80e3, 8.08e10, 0.3).unwrap();
        let h = c.ellipse;
        let g = 8.08e10 * h.a_m * h.b_m;
        assert!((c.f11_n - g * c.c[0]).abs() <= 1e-12 * c.f11_n);
        // A few millimetres of semi-axes, coefficients of the order of 10 MN.
        assert!(h.a_m > 3e-3 && h.a_m < 1e-2 && h.b_m > 2e-3 && h.b_m < h.a_m);
        assert!(c.f11_n > 5e6 && c.f11_n < 2e7, "{}", c.f11_n);
        assert!(matches!(
            linear_creep(0.46, None, 0.3, -1.0, 8.08e10, 0.3),
            Err(CreepError::Range { .. })
        ));
        // A crown far flatter than the wheel's rolling radius makes the ellipse too slender.
        assert!(matches!(
            linear_creep(0.46, None, 500.0, 80e3, 8.08e10, 0.3),
            Err(CreepError::OutsideTable { .. })
        ));
    }
}
