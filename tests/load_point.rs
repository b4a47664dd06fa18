//! The rail under a load between two nodes is exact for any mesh (`static_loads.csv`): the
//! nodal solution plus the load's element clamped at its nodes under the loads it carries. A
//! load at each of 20 positions inside an element of a one-element-per-bay mesh against the nodes
//! of a mesh with 21 elements per bay, which has a node at every one of those positions (the
//! same track: the supports act at the sleepers only, and a Hermite or Timoshenko element is
//! exact at its nodes under nodal loads). Euler–Bernoulli and Timoshenko rails, one and two
//! rails, two loads in the same element.

use railtrack::analysis::{static_analysis_loads, StaticLoad};
use railtrack::scenario::model::RailElement;
use railtrack::scenario::Scenario;

const FINE: usize = 21;

fn track(element: RailElement, rails: u8, elements_per_bay: usize) -> Scenario {
    let mut s = Scenario::paper2016();
    s.track.rail.element = element;
    s.track.rails = rails;
    s.track.elements_per_bay = elements_per_bay;
    if rails == 2 {
        s.track.sleeper.mass_kg *= 2.0;
    }
    s.validate().unwrap();
    s
}

/// The rail displacement at each load of `loads` on the coarse mesh (the load points) and on
/// the fine one (its nodes there).
fn coarse_and_fine(element: RailElement, rails: u8, loads: &[StaticLoad]) -> Vec<(f64, f64)> {
    let coarse = static_analysis_loads(&track(element, rails, 1), loads).unwrap();
    let fine = static_analysis_loads(&track(element, rails, FINE), loads).unwrap();
    loads
        .iter()
        .zip(&coarse.load_points)
        .map(|(l, p)| {
            let node = fine
                .rail
                .iter()
                .find(|n| (n.x_m - l.x_m).abs() < 1e-9)
                .expect("a node of the fine mesh at the load");
            let w = if l.rail == 0 {
                node.rail_0_disp_m
            } else {
                node.rail_1_disp_m
            };
            (p.rail_disp_m, w)
        })
        .collect()
}

fn load(x_m: f64, vertical_n: f64, rail: u8) -> StaticLoad {
    StaticLoad {
        x_m,
        vertical_n,
        rail,
        lateral_n: 0.0,
        offset_m: 0.0,
    }
}

#[test]
fn a_vertical_load_anywhere_in_an_element_gives_the_nodal_solution_of_a_mesh_with_a_node_there() {
    let sp = Scenario::paper2016().track.sleeper_spacing_m;
    let x0 = 75.0 * sp;
    for element in [RailElement::EulerBernoulli, RailElement::Timoshenko] {
        for rails in [1_u8, 2] {
            let mut worst = 0.0_f64;
            let mut interpolation = 0.0_f64;
            for k in 1..=20 {
                let x = x0 + k as f64 * sp / FINE as f64;
                let r = coarse_and_fine(element, rails, &[load(x, 1.0e5, rails - 1)]);
                let (exact, nodes) = r[0];
                worst = worst.max((exact - nodes).abs() / nodes.abs());
                // What the Hermite interpolation of the nodes alone misses, for the record.
                let t = track(element, rails, 1);
                let sys = railtrack::track::TrackSystem::new(&t.track);
                if rails == 1 {
                    let u = sys.static_displacement(&[(x, 1.0e5)]).unwrap();
                    let hermite = sys.locate(x).unwrap().interpolate(&u);
                    interpolation = interpolation.max((hermite - nodes).abs() / nodes.abs());
                }
            }
            let note = if rails == 1 {
                format!(
                    " (the nodes' Hermite interpolation alone misses up to {interpolation:.1e})"
                )
            } else {
                String::new()
            };
            println!("{element:?}, {rails} rail(s): largest relative difference {worst:.1e}{note}");
            assert!(worst <= 1e-9, "{element:?} {rails} rails: {worst:e}");
        }
    }
}

#[test]
fn two_loads_in_one_element_and_one_at_a_node_are_exact_together() {
    let sp = Scenario::paper2016().track.sleeper_spacing_m;
    let x0 = 60.0 * sp;
    let loads = [
        load(x0 + 3.0 * sp / FINE as f64, 8.0e4, 0),
        load(x0 + 17.0 * sp / FINE as f64, 6.0e4, 0),
        load(x0 + sp, 5.0e4, 0),
    ];
    for element in [RailElement::EulerBernoulli, RailElement::Timoshenko] {
        for (exact, nodes) in coarse_and_fine(element, 1, &loads) {
            assert!(
                (exact - nodes).abs() <= 1e-9 * nodes.abs(),
                "{element:?}: {exact:e} vs {nodes:e}"
            );
        }
    }
}

/// The 3-D track: a wheel with a lateral force on the running surface and a contact offset at
/// each of 20 positions inside an element; the lateral displacement of the shear centre, the
/// roll and the running surface's `v + h φ` at the load against the nodes of the fine mesh.
#[test]
fn a_lateral_load_and_its_torque_anywhere_in_an_element_give_the_nodal_solution() {
    use railtrack::scenario::model::TrackModel;
    let sp = Scenario::paper2016().track.sleeper_spacing_m;
    let x0 = 75.0 * sp;
    let three_d = |element: RailElement, rails: u8, epb: usize| {
        let mut s = track(element, rails, epb);
        s.track.model = TrackModel::ThreeD;
        s.validate().unwrap();
        s
    };
    for element in [RailElement::EulerBernoulli, RailElement::Timoshenko] {
        for rails in [1_u8, 2] {
            let h = three_d(element, rails, 1).track.rail.head_height_m;
            let mut worst = [0.0_f64; 3];
            for k in 1..=20 {
                let x = x0 + k as f64 * sp / FINE as f64;
                let l = StaticLoad {
                    x_m: x,
                    vertical_n: 1.0e5,
                    rail: rails - 1,
                    lateral_n: 3.0e4,
                    offset_m: 0.02,
                };
                let coarse = static_analysis_loads(&three_d(element, rails, 1), &[l]).unwrap();
                let fine = static_analysis_loads(&three_d(element, rails, FINE), &[l]).unwrap();
                let n = fine.rail.iter().find(|n| (n.x_m - x).abs() < 1e-9).unwrap();
                let (v, phi) = if rails == 1 {
                    (n.rail_0_lat_disp_m, n.rail_0_roll_rad)
                } else {
                    (n.rail_1_lat_disp_m, n.rail_1_roll_rad)
                };
                let p = coarse.load_points[0];
                for (w, (a, b)) in worst.iter_mut().zip([
                    (p.rail_lat_disp_m, v),
                    (p.rail_roll_rad, phi),
                    (p.rail_lat_disp_head_m, v + h * phi),
                ]) {
                    *w = w.max((a - b).abs() / b.abs());
                }
                // The vertical displacement too, on the 3-D track.
                let w = if rails == 1 {
                    n.rail_0_disp_m
                } else {
                    n.rail_1_disp_m
                };
                assert!((p.rail_disp_m - w).abs() <= 1e-9 * w.abs());
            }
            println!(
                "{element:?}, {rails} rail(s): lateral {:.1e}, roll {:.1e}, running surface {:.1e}",
                worst[0], worst[1], worst[2]
            );
            assert!(
                worst.iter().all(|&w| w <= 1e-9),
                "{element:?} {rails}: {worst:?}"
            );
        }
    }
}

/// The step's compliance under a wheel tends to the static compliance as `Δt` grows (the mass
/// and damping terms of `K̂ = K + c_M M + c_C C` fall as `1/Δt²` and `1/Δt`): with the element's
/// own response it is the exact static compliance at any point of an element, which the nodes
/// of the fine mesh give. Euler–Bernoulli and Timoshenko, one and two rails (the wheel on rail
/// 1, and two wheels of an axle: no element response between rails). A probe there reads the
/// static state under a load at it exactly as well.
#[test]
fn the_step_compliance_anywhere_in_an_element_is_the_exact_static_one_in_the_long_step_limit() {
    use railtrack::track::LocalTrack;
    for element in [RailElement::EulerBernoulli, RailElement::Timoshenko] {
        for rails in [1_u8, 2] {
            let coarse = track(element, rails, 1);
            let sp = coarse.track.sleeper_spacing_m;
            let x0 = 75.0 * sp;
            let r = rails - 1;
            let mut worst = 0.0_f64;
            for k in 1..=20 {
                let x = x0 + k as f64 * sp / FINE as f64;
                let integrator = coarse.solver.integrator();
                let mut t =
                    LocalTrack::new(&coarse.track, integrator.as_ref(), 1e6, 2, &[x]).unwrap();
                let wheels: Vec<f64> = vec![x; rails as usize];
                if rails == 2 {
                    t.set_rails(&[0, 1]).unwrap();
                }
                t.begin(&wheels).unwrap();
                let m = wheels.len();
                let h = t.compliance().to_vec();
                // Unit loads: the fine mesh's nodes under the wheel on rail `r`, and the other
                // rail's under it.
                let (_, exact) = coarse_and_fine(element, rails, &[load(x, 1.0, r)])[0];
                let got = h[(m - 1) * m + (m - 1)];
                worst = worst.max((got - exact).abs() / exact.abs());
                // A probe at the wheel reads the state's loads too: the static state under a
                // load there.
                t.set_static(&[(x, 1.0e5)]).unwrap();
                let probe = t.probe_values(0, false).rail_disp_m;
                let (_, w0) = coarse_and_fine(element, rails, &[load(x, 1.0e5, 0)])[0];
                worst = worst.max((probe - w0).abs() / w0.abs());
                if rails == 2 {
                    let fine = static_analysis_loads(&track(element, 2, FINE), &[load(x, 1.0, 1)])
                        .unwrap();
                    let node = fine.rail.iter().find(|n| (n.x_m - x).abs() < 1e-9).unwrap();
                    worst = worst.max((h[1] - node.rail_0_disp_m).abs() / exact.abs());
                }
            }
            eprintln!("{element:?}, {rails} rail(s): worst relative difference {worst:.1e}");
            // The terms left of c_M M + c_C C at Δt = 1e6 s: below 1e-9 of K.
            assert!(worst < 1e-8, "{element:?}, {rails} rails: {worst:e}");
        }
    }
}
