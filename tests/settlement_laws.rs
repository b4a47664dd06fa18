//! The settlement laws of `railtrack settle` against their closed forms and an independent,
//! cycle-by-cycle evaluation of Varandas' definition.
//!
//! - `Z(N) = Σ n^{−β}` (Euler–Maclaurin past 32 terms) against direct compensated summation.
//! - Varandas under a constant force: `S = γ (F/F₀)^{α+1} Z(N)/Z(N₀)` in any batching, and two
//!   force levels in either order against the two-class closed form, to 1e-12.
//! - Varandas against the paper's definition cycle by cycle (`uₙ = γ/M ∫₀^F̄ₙ F^α
//!   (h(F)+1)^{−β} dF`, `h` from the earlier cycles, exact on each interval) for 2000 random
//!   amplitudes: the histogram with fine classes agrees to 1e-10; 100 N classes stay within
//!   the bound `(α+1) w / F_min` of counting each class at its largest amplitude.
//! - Li & Selig under a constant force: `ε = a r^m N^b` per layer, in any batching, and a
//!   change of load by equivalent cycles; the deviator ratio is the maximum over the strip's
//!   half-space of Flamant's strip solution (a grid search).
//! - Sato: its closed form.

use railtrack::settle::law::{
    Layer, LiSelig, LiSeligStrain, PowerSum, Sato, SoilClass, Varandas, VarandasHistogram,
};

fn kahan_sum(n: u64, beta: f64) -> f64 {
    let (mut s, mut c) = (0.0_f64, 0.0_f64);
    for i in 1..=n {
        let y = (i as f64).powf(-beta) - c;
        let t = s + y;
        c = (t - s) - y;
        s = t;
    }
    s
}

#[test]
fn the_power_sum_matches_direct_summation() {
    for beta in [0.0, 0.3, 0.82, 1.0] {
        let z = PowerSum::new(beta);
        for n in [1_u64, 5, 31, 32, 33, 100, 1000, 123_457, 1_000_000] {
            let direct = kahan_sum(n, beta);
            let got = z.at(n as f64);
            assert!(
                (got - direct).abs() <= 1e-13 * direct,
                "β = {beta}, N = {n}: {got} vs {direct}"
            );
        }
        // Between the integers: linear.
        let (a, b) = (z.at(1000.0), z.at(1001.0));
        assert!((z.at(1000.25) - (a + 0.25 * (b - a))).abs() <= 1e-13 * b);
    }
}

fn varandas(class_width_n: f64) -> (Varandas, PowerSum) {
    let v = Varandas {
        class_width_n,
        ..Varandas::default()
    };
    (v, PowerSum::new(v.beta))
}

#[test]
fn varandas_under_a_constant_force_is_its_closed_form_in_any_batching() {
    let (v, z) = varandas(100.0);
    let e = v.alpha + 1.0;
    // N₀ cycles of F₀ settle γ.
    let mut h = VarandasHistogram::default();
    v.add(&mut h, v.f0_n, v.n0);
    assert!((v.settlement_m(&h, &z) - v.gamma_m).abs() <= 1e-12 * v.gamma_m);
    let f = 63_400.0;
    let batches = [1.0, 9.0, 990.0, 123_456.0, 2.5e6, 37.0];
    let mut h = VarandasHistogram::default();
    let mut n = 0.0;
    for b in batches {
        v.add(&mut h, f, b);
        n += b;
        let exact = v.gamma_m * (f / v.f0_n).powf(e) * z.at(n) / z.at(v.n0);
        let got = v.settlement_m(&h, &z);
        assert!(
            (got - exact).abs() <= 1e-12 * exact,
            "N = {n}: {got} vs {exact}"
        );
    }
}

#[test]
fn varandas_with_two_forces_is_the_two_class_closed_form_in_either_order() {
    let (v, z) = varandas(100.0);
    let e = v.alpha + 1.0;
    let (f1, n1, f2, n2) = (40e3, 3.0e5, 75e3, 2.0e4);
    let w = |f: f64| (f / v.f0_n).powf(e);
    let exact = v.gamma_m * (w(f1) * z.at(n1 + n2) + (w(f2) - w(f1)) * z.at(n2)) / z.at(v.n0);
    for order in [[(f1, n1), (f2, n2)], [(f2, n2), (f1, n1)]] {
        let mut h = VarandasHistogram::default();
        for (f, n) in order {
            v.add(&mut h, f, n);
        }
        let got = v.settlement_m(&h, &z);
        assert!((got - exact).abs() <= 1e-12 * exact, "{got} vs {exact}");
    }
}

/// Varandas' definition, one cycle at a time: `uₙ = γ/M ∫₀^F̄ₙ F^α (h(F) + 1)^{−β} dF` with
/// `h(F)` the number of earlier cycles of amplitude ≥ F, integrated exactly between the
/// earlier amplitudes.
fn varandas_cycle_by_cycle(v: &Varandas, amplitudes: &[f64]) -> f64 {
    let e = v.alpha + 1.0;
    let m = v.f0_n.powf(e) / e * kahan_sum(v.n0 as u64, v.beta);
    let mut earlier: Vec<f64> = Vec::new();
    let mut total = 0.0;
    for &f in amplitudes {
        // Earlier amplitudes below f, ascending: on (a_{j-1}, a_j] h = (count ≥ a_j).
        let mut below: Vec<f64> = earlier.iter().copied().filter(|&a| a < f).collect();
        below.sort_by(f64::total_cmp);
        let at_or_above = earlier.len() - below.len();
        let mut lo = 0.0_f64;
        let mut u = 0.0;
        for (j, &a) in below.iter().enumerate() {
            let h = (below.len() - j + at_or_above) as f64;
            u += (a.powf(e) - lo.powf(e)) / e * (h + 1.0).powf(-v.beta);
            lo = a;
        }
        u += (f.powf(e) - lo.powf(e)) / e * (at_or_above as f64 + 1.0).powf(-v.beta);
        total += v.gamma_m / m * u;
        earlier.push(f);
    }
    total
}

#[test]
fn varandas_agrees_with_its_definition_cycle_by_cycle() {
    // Random amplitudes 20–80 kN (a fixed linear congruential sequence).
    let mut x: u64 = 12345;
    let amplitudes: Vec<f64> = (0..2000)
        .map(|_| {
            x = x
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            20e3 + 60e3 * ((x >> 11) as f64 / (1u64 << 53) as f64)
        })
        .collect();
    let (fine, zf) = varandas(1e-3);
    let reference = varandas_cycle_by_cycle(&fine, &amplitudes);
    let mut h = VarandasHistogram::default();
    for &f in &amplitudes {
        fine.add(&mut h, f, 1.0);
    }
    let got = fine.settlement_m(&h, &zf);
    assert!(
        (got - reference).abs() <= 1e-10 * reference,
        "{got} vs {reference}"
    );
    // 100 N classes count each class at its largest amplitude: above, by less than the bound.
    let (coarse, zc) = varandas(100.0);
    let mut h = VarandasHistogram::default();
    for &f in &amplitudes {
        coarse.add(&mut h, f, 1.0);
    }
    let c = coarse.settlement_m(&h, &zc);
    let bound = (coarse.alpha + 1.0) * coarse.class_width_n / 20e3;
    assert!(
        c >= reference && c - reference <= bound * reference,
        "{c} vs {reference}"
    );
}

fn two_layers() -> LiSelig {
    LiSelig {
        width_m: 0.3,
        length_m: 1.2,
        layers: vec![
            Layer {
                soil: SoilClass::Other,
                thickness_m: 0.3,
                unit_weight_n_m3: 18e3,
                friction_angle_deg: 45.0,
                cohesion_pa: 0.0,
            },
            Layer {
                soil: SoilClass::ClayLow,
                thickness_m: 2.0,
                unit_weight_n_m3: 19e3,
                friction_angle_deg: 20.0,
                cohesion_pa: 15e3,
            },
            Layer {
                soil: SoilClass::SiltPlastic,
                thickness_m: 3.0,
                unit_weight_n_m3: 20e3,
                friction_angle_deg: 25.0,
                cohesion_pa: 8e3,
            },
        ],
    }
}

#[test]
fn li_selig_under_a_constant_force_is_its_closed_form_in_any_batching() {
    let l = two_layers();
    let f = 55e3;
    let r = l.ratios(f);
    let mut e = LiSeligStrain::default();
    let mut n = 0.0;
    for b in [1.0, 99.0, 1e4, 3.3e5, 7.0] {
        l.add(&mut e, f, b);
        n += b;
        let exact: f64 = l
            .layers
            .iter()
            .zip(&r)
            .map(|(y, &ri)| {
                let (a, bb, m) = y.soil.parameters();
                0.01 * a * ri.powf(m) * f64::powf(n, bb) * y.thickness_m
            })
            .sum();
        let got = l.settlement_m(&e);
        assert!(
            (got - exact).abs() <= 1e-12 * exact,
            "N = {n}: {got} vs {exact}"
        );
    }
    // A change of load continues from the equivalent cycles: N₁ at r₁ then N₂ at r₂ is
    // a r₂^m (N₁ (r₁/r₂)^{m/b} + N₂)^b in each layer.
    let (f1, n1, f2, n2) = (40e3, 2e5, 70e3, 5e4);
    let mut e = LiSeligStrain::default();
    l.add(&mut e, f1, n1);
    l.add(&mut e, f2, n2);
    let (r1, r2) = (l.ratios(f1), l.ratios(f2));
    let exact: f64 = l
        .layers
        .iter()
        .enumerate()
        .filter(|(_, y)| y.soil != SoilClass::Other)
        .map(|(i, y)| {
            let (a, b, m) = y.soil.parameters();
            let n_eq = n1 * (r1[i] / r2[i]).powf(m / b);
            0.01 * a * r2[i].powf(m) * (n_eq + n2).powf(b) * y.thickness_m
        })
        .sum();
    assert!((l.settlement_m(&e) - exact).abs() <= 1e-12 * exact);
}

#[test]
fn li_selig_takes_the_largest_shear_of_flamants_strip_solution() {
    // The strip 2a wide carrying p: σ_zz, σ_xx, τ_xz at (x, z) from the angles θ₁, θ₂ to its
    // edges; the largest (σ₁ − σ₃)/2 over x at each depth, by a fine grid.
    let l = two_layers();
    let f = 60e3;
    let p = f / (l.width_m * l.length_m);
    let a = 0.5 * l.width_m;
    let pi = std::f64::consts::PI;
    let mut top = 0.0;
    let mut weight = 0.0;
    for (y, r) in l.layers.iter().zip(l.ratios(f)) {
        let z = top + 0.5 * y.thickness_m;
        let sv = weight + 0.5 * y.thickness_m * y.unit_weight_n_m3;
        top += y.thickness_m;
        weight += y.thickness_m * y.unit_weight_n_m3;
        let tau_max = (0..=20_000)
            .map(|k| {
                let x = -10.0 * a + 20.0 * a * k as f64 / 20_000.0;
                let (t1, t2) = (((x + a) / z).atan(), ((x - a) / z).atan());
                let s = |sgn: f64| {
                    p / pi * ((t1 - t2) + sgn * (t1.sin() * t1.cos() - t2.sin() * t2.cos()))
                };
                let (szz, sxx) = (s(1.0), s(-1.0));
                let txz = p / pi * (t2.cos().powi(2) - t1.cos().powi(2));
                (((sxx - szz) / 2.0).powi(2) + txz * txz).sqrt()
            })
            .fold(0.0_f64, f64::max);
        let strength = sv * y.friction_angle_deg.to_radians().tan() + y.cohesion_pa;
        let expect = tau_max / strength;
        assert!(
            (r - expect).abs() <= 1e-9 * expect,
            "z = {z} m: {r} vs {expect}"
        );
    }
}

#[test]
fn sato_is_its_closed_form() {
    let s = Sato {
        alpha: 2e-5,
        beta_m: 1e-9,
        gamma_m: 2e-3,
    };
    for n in [0.0_f64, 1.0, 1e4, 1e6, 1e7] {
        let exact = 2e-3 * (1.0 - (-2e-5 * n).exp()) + 1e-9 * n;
        assert!((s.settlement_m(n) - exact).abs() <= 1e-15);
    }
}
