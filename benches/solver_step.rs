//! Cost of one time step (track + built-in vehicle + implicit contact, one wheel).
//!
//! `cargo bench --bench solver_step`. The seed track is 100 m at 1 element per bay (504 DOF).

use divan::Bencher;
use railtrack::scenario::Scenario;
use railtrack::simulation::InProcess;

fn main() {
    divan::main();
}

fn setup(length_m: f64, epb: usize) -> InProcess {
    let sets = [
        format!("track.length_m={length_m}"),
        format!("track.elements_per_bay={epb}"),
        format!("run.start_x_m={}", length_m / 2.0),
        format!("run.probe_x_m={}", length_m / 2.0),
        "solver.duration_s=1".to_string(),
    ];
    let s = Scenario::load(None, &sets).unwrap();
    // 0.1 km/h: the wheel moves 2.8 µm per step, so any number of iterations stays on the track;
    // the cost of a step does not depend on the speed.
    InProcess::new(&s, 0.1).unwrap()
}

#[divan::bench(args = [1, 2, 4])]
fn step_100m(bencher: Bencher, epb: usize) {
    let mut sim = setup(100.2, epb);
    bencher.bench_local(|| sim.advance().unwrap());
}

#[divan::bench(args = [1, 2, 4])]
fn step_1km(bencher: Bencher, epb: usize) {
    let mut sim = setup(1000.2, epb);
    bencher.bench_local(|| sim.advance().unwrap());
}
