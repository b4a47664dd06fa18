//! The independent reference of the static tests: the transfer-matrix solution of a beam on
//! discrete springs with free ends. Between supports the unloaded beam is exact: shear `Q`
//! constant, rotation `ψ` quadratic (`EI ψ'' = −Q`), `w' = ψ + Q/κGA` (Euler–Bernoulli:
//! `κGA = ∞`), so the state `[w, ψ, ψ', ψ'']` is carried across a span exactly; a support of
//! stiffness `k_i` makes `ψ''` jump by `−k_i (w − g_i)/EI` where it is active (a hanging
//! support with gap `g_i`; an ordinary one has `g_i = 0` and is always active), the point load
//! by `+P/EI`; both free ends have `ψ' = ψ'' = 0`.
#![allow(dead_code, clippy::needless_range_loop)]

/// One support of the reference beam.
#[derive(Debug, Clone, Copy)]
pub struct Spring {
    /// Stiffness, N/m.
    pub k: f64,
    /// Gap, m (0: bilateral).
    pub gap: f64,
    /// Whether it acts.
    pub active: bool,
}

/// Deflections at the supports `i·spacing` of a beam with bending stiffness `ei` and shear
/// stiffness `kga` (`f64::INFINITY`: Euler–Bernoulli), load `p` at `x_p`.
pub fn deflections(
    ei: f64,
    kga: f64,
    springs: &[Spring],
    spacing: f64,
    x_p: f64,
    p: f64,
) -> Vec<f64> {
    type State = [[f64; 3]; 4]; // rows w, ψ, ψ', ψ''; columns: coefficient of w0, of ψ0, constant
    let shear = if kga.is_finite() { ei / kga } else { 0.0 };
    let field = |s: &mut State, l: f64| {
        for c in 0..3 {
            let (w, t, m, v) = (s[0][c], s[1][c], s[2][c], s[3][c]);
            s[0][c] = w + t * l + m * l * l / 2.0 + v * l * l * l / 6.0 - shear * v * l;
            s[1][c] = t + m * l + v * l * l / 2.0;
            s[2][c] = m + v * l;
            s[3][c] = v;
        }
    };
    let mut s: State = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0; 3], [0.0; 3]];
    let mut at = Vec::new();
    let mut x = 0.0;
    for (i, sp) in springs.iter().enumerate() {
        let xi = i as f64 * spacing;
        if x_p > x && x_p < xi {
            field(&mut s, x_p - x);
            s[3][2] += p / ei;
            x = x_p;
        }
        field(&mut s, xi - x);
        x = xi;
        if (x_p - xi).abs() < 1e-12 {
            s[3][2] += p / ei;
        }
        at.push([s[0][0], s[0][1], s[0][2]]);
        if sp.active {
            for c in 0..2 {
                s[3][c] -= sp.k * s[0][c] / ei;
            }
            s[3][2] -= sp.k * (s[0][2] - sp.gap) / ei;
        }
    }
    let (a, b, e) = (s[2][0], s[2][1], -s[2][2]);
    let (c, d, f) = (s[3][0], s[3][1], -s[3][2]);
    let det = a * d - b * c;
    let w0 = (e * d - b * f) / det;
    let t0 = (a * f - e * c) / det;
    at.iter().map(|r| r[0] * w0 + r[1] * t0 + r[2]).collect()
}

/// Ordinary supports of stiffness `k[i]`.
pub fn bilateral(k: &[f64]) -> Vec<Spring> {
    k.iter()
        .map(|&k| Spring {
            k,
            gap: 0.0,
            active: true,
        })
        .collect()
}
