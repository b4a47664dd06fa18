//! The 3-D track's statics (`track.model = "3d"`): lateral bending and St-Venant torsion of the
//! rail on lateral and roll fastenings and lateral ballast.
//!
//! Reference (independent): the transfer-matrix solution of a lateral beam `E I_z` and a
//! torsion bar `G K` on discrete supports, coupled at each support through the fastening's
//! lateral spring on the rail foot. Between supports the unloaded rail is exact: `v` cubic,
//! `φ` linear. At a support the foot spring, statically pad and ballast in series
//! (`k = k_pl k_bl / (k_pl + k_bl)`: the sleeper's lateral mass does not enter), carries
//! `F = k (v − h_f φ)`: `v‴` jumps by `−F / E I_z` and `φ′` by `(k_roll φ − h_f F) / G K`; a
//! lateral force `Y` makes `v‴` jump by `+Y / E I_z`, a moment `M` makes `φ′` jump by
//! `−M / G K`; both free ends have `v″ = v‴ = φ′ = 0`. The state is carried as an affine
//! function of the three unknowns `v(0)`, `v′(0)`, `φ(0)` and solved from the three end
//! conditions. Hermite (bending) and linear (torsion) elements with consistent loads are nodally
//! exact for this problem, so the FEM must agree at the sleepers to round-off; the tolerance
//! 1e-9 of the peak allows for the transfer matrix's growth `e^{βL}` ≈ 1e4–1e5 on the 6 m beam.
#![allow(clippy::needless_range_loop)] // index loops mirror the equations

mod common;
#[path = "common/transfer_matrix.rs"]
mod transfer_matrix;

use common::typed;
use railtrack::analysis::{static_analysis_loads, StaticLoad, StaticResult};
use railtrack::scenario::model::TrackModel;
use railtrack::scenario::Scenario;

/// The rail's `(v, φ)` at supports `0, spacing, …` under a lateral force `y` and a moment `m`
/// at `x_p` (see the module text), and at `x_p` itself.
#[allow(clippy::too_many_arguments)]
fn coupled_reference(
    ei: f64,
    gk: f64,
    k_lat: f64,
    k_roll: f64,
    h_f: f64,
    spacing: f64,
    supports: usize,
    x_p: f64,
    y: f64,
    m: f64,
) -> (Vec<(f64, f64)>, (f64, f64)) {
    // Rows v, v′, v″, v‴, φ, φ′; columns: coefficient of v(0), of v′(0), of φ(0), constant.
    type State = [[f64; 4]; 6];
    let field = |s: &mut State, l: f64| {
        for c in 0..4 {
            let (v, t, k, q, p, r) = (s[0][c], s[1][c], s[2][c], s[3][c], s[4][c], s[5][c]);
            s[0][c] = v + t * l + k * l * l / 2.0 + q * l * l * l / 6.0;
            s[1][c] = t + k * l + q * l * l / 2.0;
            s[2][c] = k + q * l;
            s[4][c] = p + r * l;
        }
    };
    let load = |s: &mut State| {
        s[3][3] += y / ei;
        s[5][3] -= m / gk;
    };
    let mut s: State = [[0.0; 4]; 6];
    s[0][0] = 1.0;
    s[1][1] = 1.0;
    s[4][2] = 1.0;
    let mut at = Vec::new();
    let mut at_load = (s[0], s[4]);
    let mut x = 0.0;
    for i in 0..supports {
        let xi = i as f64 * spacing;
        if x_p > x && x_p < xi {
            field(&mut s, x_p - x);
            at_load = (s[0], s[4]);
            load(&mut s);
            x = x_p;
        }
        field(&mut s, xi - x);
        x = xi;
        if (x_p - xi).abs() < 1e-12 {
            at_load = (s[0], s[4]);
            load(&mut s);
        }
        at.push((s[0], s[4]));
        for c in 0..4 {
            let f = k_lat * (s[0][c] - h_f * s[4][c]);
            s[3][c] -= f / ei;
            s[5][c] += (k_roll * s[4][c] - h_f * f) / gk;
        }
    }
    // End conditions v″ = v‴ = φ′ = 0 at x = L.
    let a = nalgebra::Matrix3::from_fn(|r, c| s[[2, 3, 5][r]][c]);
    let b = nalgebra::Vector3::from_fn(|r, _| -s[[2, 3, 5][r]][3]);
    let u = a.lu().solve(&b).expect("end conditions are independent");
    let value = |row: [f64; 4]| row[0] * u[0] + row[1] * u[1] + row[2] * u[2] + row[3];
    (
        at.iter().map(|&(v, p)| (value(v), value(p))).collect(),
        (value(at_load.0), value(at_load.1)),
    )
}

/// A 6 m, 10-bay 3-D track with `epb` elements per bay and the given heights.
fn short_3d_track(epb: usize, h_f: f64, h: f64) -> Scenario {
    typed(|s| {
        s.track.length_m = 6.0;
        s.run.start_x_m = 0.0;
        s.run.probe_x_m = 0.0;
        s.track.elements_per_bay = epb;
        s.track.model = TrackModel::ThreeD;
        s.track.rail.shear_centre_height_m = h_f;
        s.track.rail.head_height_m = h;
    })
}

/// The reference of `s` for a lateral force `y` and a moment `m` at `x_p`, with the lateral
/// support `k_lat` (pad and ballast in series, or the pad alone when the sleepers are held).
fn reference(s: &Scenario, k_lat: f64, x_p: f64, y: f64, m: f64) -> Vec<(f64, f64)> {
    reference_with_load_point(s, k_lat, x_p, y, m).0
}

/// As [`reference`], with `(v, φ)` under the load.
fn reference_with_load_point(
    s: &Scenario,
    k_lat: f64,
    x_p: f64,
    y: f64,
    m: f64,
) -> (Vec<(f64, f64)>, (f64, f64)) {
    let t = &s.track;
    coupled_reference(
        t.rail.lateral_bending_stiffness_nm2(),
        t.rail.torsional_stiffness_nm2(),
        k_lat,
        t.pad.roll_stiffness_n_m_rad,
        t.rail.shear_centre_height_m,
        t.sleeper_spacing_m,
        t.bays() + 1,
        x_p,
        y,
        m,
    )
}

fn series_lateral(s: &Scenario) -> f64 {
    let (kp, kb) = (
        s.track.pad.lateral_stiffness_n_m,
        s.track.ballast.lateral_stiffness_n_m,
    );
    kp * kb / (kp + kb)
}

/// Asserts that rail `rail`'s `(v, φ)` at every sleeper equals `expected` to 1e-9 of the peaks.
fn assert_matches(r: &StaticResult, epb: usize, rail: u8, expected: &[(f64, f64)], what: &str) {
    let peak_v = expected.iter().fold(0.0_f64, |a, e| a.max(e.0.abs()));
    let peak_p = expected.iter().fold(0.0_f64, |a, e| a.max(e.1.abs()));
    assert_eq!(r.sleepers.len(), expected.len());
    for (i, &(v_ref, p_ref)) in expected.iter().enumerate() {
        let n = &r.rail[i * epb];
        let (v, p) = match rail {
            0 => (n.rail_0_lat_disp_m, n.rail_0_roll_rad),
            _ => (n.rail_1_lat_disp_m, n.rail_1_roll_rad),
        };
        assert!(
            (v - v_ref).abs() <= 1e-9 * peak_v,
            "{what}, rail {rail}, sleeper {i}: v {v:e} vs reference {v_ref:e}"
        );
        assert!(
            (p - p_ref).abs() <= 1e-9 * peak_p.max(1e-300),
            "{what}, rail {rail}, sleeper {i}: φ {p:e} vs reference {p_ref:e}"
        );
    }
}

fn load(x_m: f64, vertical_n: f64, lateral_n: f64, offset_m: f64) -> StaticLoad {
    StaticLoad {
        x_m,
        vertical_n,
        rail: 0,
        lateral_n,
        offset_m,
    }
}

#[test]
fn lateral_bending_matches_the_beam_on_discrete_springs() {
    // No heights: a lateral force bends the rail laterally and does not twist it; the
    // lateral part is then the vertical problem's beam with E I_z and the lateral supports, so
    // the tests' vertical transfer matrix is a second reference.
    for epb in [1, 2, 3] {
        for x_p in [3.0, 3.3, 3.45] {
            let s = short_3d_track(epb, 0.0, 0.0);
            let y = 2.0e4;
            let r = static_analysis_loads(&s, &[load(x_p, 1e5, y, 0.0)]).unwrap();
            let expected = reference(&s, series_lateral(&s), x_p, y, 0.0);
            assert_matches(&r, epb, 0, &expected, &format!("Y at {x_p} m, epb {epb}"));
            let beam = transfer_matrix::deflections(
                s.track.rail.lateral_bending_stiffness_nm2(),
                f64::INFINITY,
                &transfer_matrix::bilateral(&vec![series_lateral(&s); s.track.bays() + 1]),
                s.track.sleeper_spacing_m,
                x_p,
                y,
            );
            for (e, b) in expected.iter().zip(&beam) {
                assert!((e.0 - b).abs() <= 1e-9 * beam[5].abs(), "{} vs {b}", e.0);
                assert_eq!(e.1, 0.0);
            }
            for n in &r.rail {
                assert_eq!(n.rail_0_roll_rad, 0.0, "no moment, no roll");
            }
        }
    }
}

#[test]
fn timoshenko_lateral_bending_matches_the_shear_beam_on_discrete_springs() {
    // `track.rail.element = "timoshenko"` bends the rail laterally with shear too (the same
    // κ G A); the interdependent-interpolation element is exact in statics.
    for epb in [1, 2] {
        let mut s = short_3d_track(epb, 0.0, 0.0);
        s.track.rail.element = railtrack::scenario::model::RailElement::Timoshenko;
        let (x_p, y) = (3.3, 2.0e4);
        let r = static_analysis_loads(&s, &[load(x_p, 1e5, y, 0.0)]).unwrap();
        let beam = transfer_matrix::deflections(
            s.track.rail.lateral_bending_stiffness_nm2(),
            s.track.rail.shear_stiffness_n(),
            &transfer_matrix::bilateral(&vec![series_lateral(&s); s.track.bays() + 1]),
            s.track.sleeper_spacing_m,
            x_p,
            y,
        );
        let bernoulli = reference(&s, series_lateral(&s), x_p, y, 0.0);
        let peak = beam.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        for (i, b) in beam.iter().enumerate() {
            let v = r.rail[i * epb].rail_0_lat_disp_m;
            assert!(
                (v - b).abs() <= 1e-9 * peak,
                "epb {epb}, sleeper {i}: {v:e} vs {b:e}"
            );
        }
        // Shear makes it softer under the load than Euler–Bernoulli.
        assert!(
            beam[5] > bernoulli[5].0 * (1.0 + 1e-4),
            "{} vs {}",
            beam[5],
            bernoulli[5].0
        );
    }
}

#[test]
fn a_contact_offset_twists_the_rail_as_a_torsion_bar_on_roll_springs() {
    // No heights, no lateral force: the vertical force at offset e is the moment e Q.
    for epb in [1, 2, 3] {
        for x_p in [3.0, 3.3] {
            let s = short_3d_track(epb, 0.0, 0.0);
            let (q, e) = (1e5, 0.02);
            let r = static_analysis_loads(&s, &[load(x_p, q, 0.0, e)]).unwrap();
            let expected = reference(&s, series_lateral(&s), x_p, 0.0, e * q);
            assert!(
                expected[5].1 > 0.0,
                "a moment towards +y rolls the head towards +y"
            );
            assert_matches(&r, epb, 0, &expected, &format!("eQ at {x_p} m, epb {epb}"));
            for n in &r.rail {
                assert_eq!(
                    n.rail_0_lat_disp_m, 0.0,
                    "no foot offset, no lateral motion"
                );
            }
        }
    }
}

#[test]
fn the_response_under_a_load_between_nodes_converges_with_elements_per_bay() {
    // A wheel anywhere in a bay: Y on the running surface and e Q, heights as in service. The
    // nodes are exact for any mesh (the other tests); under the load the elements interpolate
    // (cubic v, linear φ), which cannot follow the kink of φ under a point moment on a torsion
    // bar nor the jump of v‴. The worst error over the bay falls with the element length, φ's
    // as O(h) (observed 43 %, 23 %, 12 %, 6.2 %, 3.1 % at 1, 2, 4, 8, 16 elements per bay),
    // v's as O(h³) (3.1e-2, 3.9e-3, 4.9e-4, 5.4e-5, 6.8e-6).
    use railtrack::track::lateral::{LateralLoad, LateralSystem, SleeperLateral};
    let (q, y, e) = (1e5, 2e4, 0.01);
    let mut worst = Vec::new();
    for epb in [1, 2, 4, 8, 16] {
        let s = typed(|s| {
            s.track.length_m = 6.0;
            s.run.start_x_m = 0.0;
            s.run.probe_x_m = 0.0;
            s.track.elements_per_bay = epb;
            s.track.model = TrackModel::ThreeD;
        });
        let h = s.track.rail.head_height_m;
        let sys = LateralSystem::new(&s.track, SleeperLateral::Free).unwrap();
        let mut w = (0.0_f64, 0.0_f64);
        for k in 1..40 {
            let x_p = 3.0 + 0.6 * f64::from(k) / 40.0;
            let u = sys
                .static_displacement(&[LateralLoad::of_wheel(x_p, q, y, e, h)])
                .unwrap();
            let p = sys.locate(x_p).unwrap();
            let (v, phi) = (p.lateral(&u), p.roll(&u));
            let (_, (v_ref, phi_ref)) =
                reference_with_load_point(&s, series_lateral(&s), x_p, y, h * y + e * q);
            w.0 = w.0.max((v - v_ref).abs() / v_ref.abs());
            w.1 = w.1.max((phi - phi_ref).abs() / phi_ref.abs());
        }
        eprintln!(
            "epb {epb}: worst relative error under the load: v {:.2e}, φ {:.2e}",
            w.0, w.1
        );
        worst.push(w);
    }
    for (k, pair) in worst.windows(2).enumerate() {
        // Halving the element halves φ's error (O(h)) and divides v's by about 8 (O(h³)).
        let (rv, rp) = (pair[1].0 / pair[0].0, pair[1].1 / pair[0].1);
        assert!(rp < 0.6, "φ: {worst:?} (step {k}: ratio {rp})");
        assert!(rv < 0.2, "v: {worst:?} (step {k}: ratio {rv})");
    }
    assert!(worst[4].1 <= 0.035 && worst[1].0 <= 5e-3, "{worst:?}");
}

#[test]
fn heights_couple_bending_and_torsion_as_the_reference_does() {
    // Default heights (h_f = 38 mm, h = 134 mm): Y on the running surface twists the rail by
    // h Y, the foot spring couples v and φ.
    for epb in [1, 2, 3] {
        for (x_p, y, e) in [
            (3.0, 2.0e4, 0.0),
            (3.3, 2.0e4, 0.01),
            (3.45, -3.0e4, -0.015),
        ] {
            let s = short_3d_track(epb, 0.038, 0.134);
            let q = 1e5;
            let r = static_analysis_loads(&s, &[load(x_p, q, y, e)]).unwrap();
            let expected = reference(&s, series_lateral(&s), x_p, y, 0.134 * y + e * q);
            assert_matches(&r, epb, 0, &expected, &format!("Y {y} e {e} at {x_p} m"));
            // Statically the pad and ballast carry the same lateral force.
            let (kb, ks) = (s.track.ballast.lateral_stiffness_n_m, series_lateral(&s));
            for (i, (v, p)) in expected.iter().enumerate() {
                let us = ks * (v - 0.038 * p) / kb;
                let got = r.sleepers[i].sleeper_lat_disp_m;
                assert!(
                    (got - us).abs() <= 1e-9 * expected[5].0.abs(),
                    "sleeper {i}: {got:e} vs {us:e}"
                );
            }
        }
    }
}

#[test]
fn the_lateral_ballast_carries_the_lateral_load() {
    // On a long track every lateral force reaches the ground: Σ k_bl u_s = Σ Y.
    let s = typed(|s| s.track.model = TrackModel::ThreeD);
    let loads = [load(90.0, 1e5, 3e4, 0.01), load(92.5, 1e5, -1e4, 0.0)];
    let r = static_analysis_loads(&s, &loads).unwrap();
    let kb = s.track.ballast.lateral_stiffness_n_m;
    let ground: f64 = r.sleepers.iter().map(|n| kb * n.sleeper_lat_disp_m).sum();
    assert!((ground - 2e4).abs() < 1e-9 * 3e4, "Σ ballast {ground} N");
}

#[test]
fn two_rails_split_into_the_moving_and_the_held_sleepers() {
    // Rigid sleepers: a lateral force on rail 0 alone is half a symmetric pair (both rails and
    // the sleepers move together: pad and ballast in series) and half an antisymmetric pair
    // (the sleepers stay: the pad alone holds each rail).
    let epb = 2;
    let s = typed(|s| {
        s.track.length_m = 6.0;
        s.run.start_x_m = 0.0;
        s.run.probe_x_m = 0.0;
        s.track.elements_per_bay = epb;
        s.track.model = TrackModel::ThreeD;
        s.track.rails = 2;
    });
    let (x_p, y, e, q) = (3.3, 2.0e4, 0.01, 1e5);
    let m = s.track.rail.head_height_m * y + e * q;
    let r = static_analysis_loads(&s, &[load(x_p, q, y, e)]).unwrap();
    let moving = reference(&s, series_lateral(&s), x_p, 0.5 * y, 0.5 * m);
    let held = reference(&s, s.track.pad.lateral_stiffness_n_m, x_p, 0.5 * y, 0.5 * m);
    let on = |sign: f64| -> Vec<(f64, f64)> {
        moving
            .iter()
            .zip(&held)
            .map(|(a, b)| (a.0 + sign * b.0, a.1 + sign * b.1))
            .collect()
    };
    assert_matches(&r, epb, 0, &on(1.0), "loaded rail");
    // The unloaded rail's values are the difference of two close numbers: compare to the peak
    // of the loaded rail's.
    let other = on(-1.0);
    let peak = on(1.0).iter().fold(0.0_f64, |a, e| a.max(e.0.abs()));
    for (i, &(v, _)) in other.iter().enumerate() {
        let got = r.rail[i * epb].rail_1_lat_disp_m;
        assert!(
            (got - v).abs() <= 1e-9 * peak,
            "rail 1, sleeper {i}: {got:e} vs {v:e}"
        );
    }
    let loaded = r.rail[5 * epb].rail_0_lat_disp_m;
    let unloaded = r.rail[5 * epb].rail_1_lat_disp_m;
    assert!(
        unloaded > 0.0 && unloaded < 0.5 * loaded,
        "the sleepers carry part of the load to rail 1: {unloaded:e} vs {loaded:e}"
    );
}

#[test]
fn the_3d_track_leaves_the_vertical_deflection_as_it_was() {
    // The two systems meet only at the wheels: the vertical columns of the 3-D statics equal
    // the vertical track's to the bit, whatever the lateral loads.
    let vertical = typed(|s| s.track.rails = 2);
    let three_d = typed(|s| {
        s.track.rails = 2;
        s.track.model = TrackModel::ThreeD;
    });
    let v_loads = [
        StaticLoad::from((90.0, 1e5, 0)),
        StaticLoad::from((92.5, 8e4, 1)),
    ];
    let mut d_loads = v_loads;
    d_loads[0].lateral_n = 3e4;
    d_loads[0].offset_m = 0.01;
    d_loads[1].offset_m = -0.02;
    let a = static_analysis_loads(&vertical, &v_loads).unwrap();
    let b = static_analysis_loads(&three_d, &d_loads).unwrap();
    assert!(!a.three_d && b.three_d);
    let cols = |r: &StaticResult| -> Vec<(&'static str, Vec<u64>)> {
        r.rail_columns()
            .into_iter()
            .chain(r.sleeper_columns())
            .filter(|(n, _)| {
                !n.contains("lat_disp") && !n.contains("rail_0_roll") && !n.contains("rail_1_roll")
            })
            .map(|(n, v)| (n, common::bits(&v)))
            .collect()
    };
    assert_eq!(cols(&a), cols(&b));
}

#[test]
fn lateral_loads_need_the_3d_track() {
    let s = Scenario::paper2016();
    let err = static_analysis_loads(&s, &[load(90.0, 1e5, 2e4, 0.0)]).unwrap_err();
    assert!(err.to_string().contains("track.model = \"3d\""), "{err}");
}

/// Lowest eigenfrequency (Hz) of `K x = ω² M x` on the DOFs `keep` of banded `k`, `m`.
fn lowest_frequency_hz(
    k: &railtrack::linalg::matrix::BandMatrix,
    m: &railtrack::linalg::matrix::BandMatrix,
    keep: &[usize],
) -> f64 {
    let n = keep.len();
    let kd = nalgebra::DMatrix::from_fn(n, n, |r, c| k.get(keep[r], keep[c]));
    let md = nalgebra::DMatrix::from_fn(n, n, |r, c| m.get(keep[r], keep[c]));
    let l = md.cholesky().expect("M is SPD").unpack();
    let linv = l.try_inverse().unwrap();
    let a = &linv * kd * linv.transpose();
    let a = (&a + a.transpose()) * 0.5;
    let lam = nalgebra::SymmetricEigen::new(a)
        .eigenvalues
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    lam.sqrt() / (2.0 * std::f64::consts::PI)
}

/// Two bays of the 3-D track without heights, `epb` elements per bay, Euler–Bernoulli.
fn two_bays(epb: usize) -> railtrack::track::lateral::LateralMatrices {
    let s = typed(|s| {
        s.track.length_m = 1.2;
        s.run.start_x_m = 0.0;
        s.run.probe_x_m = 0.0;
        s.track.elements_per_bay = epb;
        s.track.model = TrackModel::ThreeD;
        s.track.rail.shear_centre_height_m = 0.0;
        s.track.rail.head_height_m = 0.0;
    });
    assert_eq!(s.track.bays(), 2);
    railtrack::track::lateral::assemble_lateral(
        &s.track,
        railtrack::track::lateral::SleeperLateral::Free,
    )
}

#[test]
fn lateral_pinned_pinned_frequency_of_the_assembled_rail() {
    // Pinned at the sleepers (v = 0 there), the rail's lateral bending in one bay has
    // f = (π/L)² √(E I_z / m) / 2π; without heights its v, θ_z do not couple to φ or to the
    // sleepers, so the assembled lateral mass and stiffness restricted to them must give it.
    // Hermite elements converge as h⁴: 8 per bay are well inside 0.5 %.
    let s = Scenario::paper2016();
    let r = &s.track.rail;
    let pi = std::f64::consts::PI;
    let exact = (pi / s.track.sleeper_spacing_m).powi(2)
        * (r.lateral_bending_stiffness_nm2() / r.mass_per_length_kg_m).sqrt()
        / (2.0 * pi);
    let epb = 8;
    let lm = two_bays(epb);
    let d = &lm.dofs;
    let keep: Vec<usize> = d
        .rail_v
        .iter()
        .enumerate()
        .flat_map(|(k, &v)| {
            let pinned = k % epb == 0;
            [(!pinned).then_some(v), Some(v + 1)]
        })
        .flatten()
        .collect();
    let f = lowest_frequency_hz(&lm.stiffness, &lm.mass, &keep);
    assert!(
        (f - exact).abs() < 5e-3 * exact,
        "lateral pinned–pinned {f:.2} Hz vs {exact:.2} Hz"
    );
    // It is a lateral frequency: with I_z ≈ I_y / 5.8 it lies well below the vertical one.
    let vertical = exact * (r.second_moment_m4 / r.lateral_second_moment_m4).sqrt();
    assert!(f < 0.5 * vertical, "{f} vs vertical {vertical}");
}

#[test]
fn torsional_frequency_of_a_bay_held_at_its_sleepers() {
    // Held against roll at the sleepers (φ = 0 there), a bay twists at its first torsional
    // frequency f = (1 / 2L) √(G K / ρ I_p). Linear elements converge as h²: 32 per bay give
    // (π / 32)² / 24 ≈ 0.04 %.
    let s = Scenario::paper2016();
    let r = &s.track.rail;
    let exact = (r.torsional_stiffness_nm2() / r.torsional_inertia_kg_m()).sqrt()
        / (2.0 * s.track.sleeper_spacing_m);
    let epb = 32;
    let lm = two_bays(epb);
    let keep: Vec<usize> = lm
        .dofs
        .rail_v
        .iter()
        .enumerate()
        .filter(|(k, _)| k % epb != 0)
        .map(|(_, &v)| v + 2)
        .collect();
    let f = lowest_frequency_hz(&lm.stiffness, &lm.mass, &keep);
    assert!(
        (f - exact).abs() < 5e-3 * exact,
        "torsion {f:.2} Hz vs {exact:.2} Hz"
    );
}

/// A 60 m 3-D track with light rail damping, the probe mid-track.
fn light_3d(epb: usize, heights: bool) -> Scenario {
    typed(|s| {
        s.track.length_m = 60.0;
        s.run.probe_x_m = 30.0;
        s.track.elements_per_bay = epb;
        s.track.model = TrackModel::ThreeD;
        s.track.rail.rayleigh_alpha = 0.0;
        s.track.rail.rayleigh_beta = 1e-8;
        if !heights {
            s.track.rail.shear_centre_height_m = 0.0;
            s.track.rail.head_height_m = 0.0;
        }
    })
}

#[test]
fn lateral_and_roll_receptances_tend_to_the_static_compliances() {
    use railtrack::analysis::receptance::{excitation_points, receptance_in, Direction};
    for rails in [1, 2] {
        let s = typed(|s| {
            s.track.model = TrackModel::ThreeD;
            s.track.rails = rails;
        });
        let (xs, xm) = excitation_points(&s.track);
        let epb = s.track.elements_per_bay;
        let node = |x: f64| (x / s.track.sleeper_spacing_m * epb as f64).round() as usize;
        let h = s.track.rail.head_height_m;
        // A unit lateral force on the running surface (Q = 0), and a unit moment (Q = 1 N at
        // e = 1 m: the statics take any offset; the command line limits it to the rail head).
        let lateral = |x: f64| {
            let r = static_analysis_loads(&s, &[load(x, 0.0, 1.0, 0.0)]).unwrap();
            let n = &r.rail[node(x)];
            (n.rail_0_lat_disp_m + h * n.rail_0_roll_rad, r)
        };
        let roll = |x: f64| {
            let r = static_analysis_loads(&s, &[load(x, 1.0, 0.0, 1.0)]).unwrap();
            (r.rail[node(x)].rail_0_roll_rad, r)
        };
        // At 1 mHz inertia and damping change the compliance by (ω/ω₀)² ~ 1e-10.
        let rows = receptance_in(&s.track, Direction::Lateral, &[1e-3]).unwrap();
        let (mid, _) = lateral(xm);
        let (over, r) = lateral(xs);
        let sleeper = r.sleepers[node(xs) / epb].sleeper_lat_disp_m;
        let close = |a: f64, b: f64| (a - b).abs() < 1e-8 * b.abs();
        let row = rows[0];
        assert!(
            close(row.rail_mid_span_m_n, mid),
            "{rails} rails: {row:?} vs {mid}"
        );
        assert!(close(row.rail_over_sleeper_m_n, over), "{row:?} vs {over}");
        assert!(close(row.sleeper_m_n, sleeper), "{row:?} vs {sleeper}");
        assert!(row.rail_over_sleeper_phase_deg.abs() < 1e-3, "{row:?}");
        let rows = receptance_in(&s.track, Direction::Roll, &[1e-3]).unwrap();
        let (mid, _) = roll(xm);
        let (over, r) = roll(xs);
        let sleeper = r.sleepers[node(xs) / epb].sleeper_lat_disp_m;
        let row = rows[0];
        assert!(
            close(row.rail_mid_span_m_n, mid),
            "{rails} rails: {row:?} vs {mid}"
        );
        assert!(close(row.rail_over_sleeper_m_n, over), "{row:?} vs {over}");
        assert!(
            close(row.sleeper_m_n, sleeper.abs()),
            "{row:?} vs {sleeper}"
        );
    }
    let vertical = Scenario::paper2016();
    let err = receptance_in(&vertical.track, Direction::Lateral, &[10.0]).unwrap_err();
    assert!(err.to_string().contains("track.model = \"3d\""), "{err}");
}

#[test]
fn lateral_and_torsional_pinned_pinned_resonances_match_the_held_bay() {
    use railtrack::analysis::receptance::{log_grid, receptance_in, Direction};
    // Without heights the lateral force excites lateral bending alone, the moment torsion
    // alone. Their pinned–pinned modes (wavelength two bays) stand still over the sleepers, so
    // the fastenings do not act: one span pinned in v, f = (π/L)² √(E I_z / m) / 2π, and one
    // span held in φ, f = (1/2L) √(G K / ρ I_p). The grid step is 0.005 %; 8 Hermite elements
    // per bay are within 2e-5 (h⁴), 16 linear ones within (π/16)²/24 = 0.16 % (h²).
    let s = light_3d(16, false);
    let r = &s.track.rail;
    let (len, pi) = (s.track.sleeper_spacing_m, std::f64::consts::PI);
    let lateral = (pi / len).powi(2)
        * (r.lateral_bending_stiffness_nm2() / r.mass_per_length_kg_m).sqrt()
        / (2.0 * pi);
    let torsion = (r.torsional_stiffness_nm2() / r.torsional_inertia_kg_m()).sqrt() / (2.0 * len);
    for (direction, exact, tol) in [
        (Direction::Lateral, lateral, 2e-3),
        (Direction::Roll, torsion, 3e-3),
    ] {
        let rows = receptance_in(
            &s.track,
            direction,
            &log_grid(0.9 * exact, 1.1 * exact, 4001),
        )
        .unwrap();
        let peak = rows
            .iter()
            .max_by(|a, b| a.rail_mid_span_m_n.total_cmp(&b.rail_mid_span_m_n))
            .unwrap();
        let f = peak.frequency_hz;
        assert!(
            (f - exact).abs() < tol * exact,
            "{direction:?}: mid-span peak {f:.2} Hz vs {exact:.2} Hz"
        );
        let ratio = peak.rail_mid_span_m_n / peak.rail_over_sleeper_m_n;
        assert!(
            ratio > 10.0,
            "{direction:?}: a node over the sleepers: {ratio}"
        );
    }
}

mod stepping {
    //! The lateral–torsional step (`LateralStepper`). Reference 1: without heights a lateral
    //! force bends the rail laterally only, on the fastening and ballast in series with the
    //! sleeper between them: the vertical track's problem with `E I_z` and the lateral
    //! supports, whose stepper (`TrackStepper`) is verified against closed forms elsewhere. The
    //! two steppers share no code but the integrators' constants; with the same matrices they
    //! must agree to round-off for every scheme. Reference 2: under a constant load the step
    //! settles on the static solution, which is verified against the transfer matrix above.
    use super::*;
    use railtrack::integrate::{GeneralizedAlpha, Hht, Integrator, Newmark, WilsonTheta};
    use railtrack::track::lateral::{
        assemble_lateral, LateralLoadPoint, LateralState, LateralStepper, SleeperLateral,
    };
    use railtrack::track::{TrackState, TrackStepper, TrackSystem};

    fn schemes() -> Vec<Box<dyn Integrator>> {
        vec![
            Box::new(WilsonTheta { theta: 1.4 }),
            Box::new(Newmark::average_acceleration()),
            Box::new(Hht { alpha: -0.1 }),
            Box::new(GeneralizedAlpha::chung_hulbert(0.8)),
            Box::new(GeneralizedAlpha::arnold_bruls(0.8)),
        ]
    }

    #[test]
    fn a_moving_lateral_force_steps_as_the_equivalent_vertical_beam() {
        let lat = typed(|s| {
            s.track.length_m = 30.0;
            s.run.start_x_m = 0.0;
            s.run.probe_x_m = 0.0;
            s.track.model = TrackModel::ThreeD;
            s.track.rail.shear_centre_height_m = 0.0;
            s.track.rail.head_height_m = 0.0;
        });
        let t = &lat.track;
        let vertical = typed(|s| {
            s.track.length_m = 30.0;
            s.run.start_x_m = 0.0;
            s.run.probe_x_m = 0.0;
            s.track.rail.second_moment_m4 = t.rail.lateral_second_moment_m4;
            s.track.pad.stiffness_n_m = t.pad.lateral_stiffness_n_m;
            s.track.pad.damping_ns_m = t.pad.lateral_damping_ns_m;
            s.track.ballast.stiffness_n_m = t.ballast.lateral_stiffness_n_m;
            s.track.ballast.damping_ns_m = t.ballast.lateral_damping_ns_m;
        });
        let sys = TrackSystem::new(&vertical.track);
        let lm = assemble_lateral(t, SleeperLateral::Free);
        let (dt, speed, p) = (1e-4, 60.0, 2.0e4);
        for scheme in schemes() {
            let mut vs = TrackStepper::new(&sys, scheme.as_ref(), dt, 1).unwrap();
            let mut ls = LateralStepper::new(&lm, scheme.as_ref(), dt, 1).unwrap();
            let (mut a, mut b) = (
                TrackState::zeros(sys.n_dof()),
                TrackState::zeros(sys.n_dof()),
            );
            let (mut la, mut lb) = (
                LateralState::zeros(lm.dofs.n_dof),
                LateralState::zeros(lm.dofs.n_dof),
            );
            let (mut worst, mut peak) = (0.0_f64, 0.0_f64);
            let (mut worst_acc, mut peak_acc) = (0.0_f64, 0.0_f64);
            for k in 0..1500 {
                let x = 10.0 + speed * dt * k as f64;
                vs.begin(&sys, &a, &[x]).unwrap();
                let pt = LateralLoadPoint::lateral_on_surface(&lm.dofs.locate(x).unwrap(), 0.0);
                ls.begin(&la, &[pt]).unwrap();
                let (h_v, h_l) = (vs.compliance()[0], ls.compliance()[0]);
                assert!(
                    (h_v - h_l).abs() < 1e-12 * h_v,
                    "compliance {h_v:e} vs {h_l:e}"
                );
                vs.finish(&a, &[p], &mut b);
                ls.finish(&la, &[p], &mut lb);
                std::mem::swap(&mut a, &mut b);
                std::mem::swap(&mut la, &mut lb);
                let w = sys.locate(x).unwrap().interpolate(&a.u);
                let v = pt.apply(&la.u);
                peak = peak.max(w.abs());
                worst = worst.max((w - v).abs());
                // The accelerations that satisfy the equation of motion (generalized-α keeps
                // them apart from its auxiliary ones).
                let aw = sys.locate(x).unwrap().interpolate(a.acceleration());
                let av = pt.apply(la.acceleration());
                peak_acc = peak_acc.max(aw.abs());
                worst_acc = worst_acc.max((aw - av).abs());
            }
            assert!(
                worst <= 1e-10 * peak,
                "{}: lateral and vertical differ by {worst:e} of a peak {peak:e}",
                scheme.name()
            );
            assert!(
                worst_acc <= 1e-9 * peak_acc,
                "{}: accelerations differ by {worst_acc:e} of a peak {peak_acc:e}",
                scheme.name()
            );
        }
    }

    #[test]
    fn a_constant_wheel_load_settles_on_the_static_solution() {
        // Heights and offset as in service: Y on the running surface and e Q twist the rail.
        let s = typed(|s| {
            s.track.length_m = 12.0;
            s.run.start_x_m = 0.0;
            s.run.probe_x_m = 0.0;
            s.track.model = TrackModel::ThreeD;
        });
        let (x, q, y, e) = (6.3, 1e5, 2e4, 0.01);
        let lm = assemble_lateral(&s.track, SleeperLateral::Free);
        let mut st = LateralStepper::new(&lm, &Newmark::average_acceleration(), 5e-4, 2).unwrap();
        let p = lm.dofs.locate(x).unwrap();
        let points = [
            LateralLoadPoint::lateral_on_surface(&p, s.track.rail.head_height_m),
            LateralLoadPoint::moment(&p),
        ];
        let (mut a, mut b) = (
            LateralState::zeros(lm.dofs.n_dof),
            LateralState::zeros(lm.dofs.n_dof),
        );
        for _ in 0..2000 {
            st.begin(&a, &points).unwrap();
            // Newmark: the collocation time is the step's end, so the compliance predicts the
            // response the step then gives.
            let predicted: Vec<f64> = (0..2)
                .map(|i| {
                    st.free()[i] + st.compliance()[2 * i] * y + st.compliance()[2 * i + 1] * e * q
                })
                .collect();
            st.finish(&a, &[y, e * q], &mut b);
            std::mem::swap(&mut a, &mut b);
            for (i, pt) in points.iter().enumerate() {
                let got = pt.apply(&a.u);
                assert!(
                    (got - predicted[i]).abs() <= 1e-12 * got.abs().max(1e-9),
                    "point {i}: {got:e} vs predicted {:e}",
                    predicted[i]
                );
            }
        }
        let r = static_analysis_loads(&s, &[load(x, q, y, e)]).unwrap();
        let d = &lm.dofs;
        let peak_v = r
            .rail
            .iter()
            .fold(0.0_f64, |m, n| m.max(n.rail_0_lat_disp_m.abs()));
        let peak_p = r
            .rail
            .iter()
            .fold(0.0_f64, |m, n| m.max(n.rail_0_roll_rad.abs()));
        for (k, n) in r.rail.iter().enumerate() {
            let (v, phi) = (a.u[d.rail_v[k]], a.u[d.rail_v[k] + 2]);
            assert!(
                (v - n.rail_0_lat_disp_m).abs() < 1e-6 * peak_v,
                "node {k}: v {v:e} vs {:e}",
                n.rail_0_lat_disp_m
            );
            assert!(
                (phi - n.rail_0_roll_rad).abs() < 1e-6 * peak_p,
                "node {k}: φ {phi:e} vs {:e}",
                n.rail_0_roll_rad
            );
        }
    }
}
