//! A 10-DOF half car on four wheels (after Zhai & Sun 1994) coupled to `railtrack serve` over
//! iceoryx2 with the exact (compliance) coupling: 4 × 4 rail compliance from the server, 4 × 4
//! vehicle compliance from the client's own implicit step, contact solved for all four wheels
//! together.
//!
//! ```sh
//! cargo run --release -- serve --instance car &
//! cargo run --release --example car_10dof -- --instance car --out car.csv --shutdown
//! ```
//!
//! DOFs: car body bounce and pitch, two bogies' bounce and pitch, four wheelsets' bounce
//! (downward positive; pitch positive nose-down, a point at `a` m ahead of a body's centre
//! moves `z − a φ`). One rail carries half of everything. Masses and suspension are the seed
//! paper's Table 1 (car body 53.5 t, bogie 3.6 t, wheelset 2.0 t, primary 1.31 MN/m and
//! 30 kN·s/m per wheel, secondary 3.8 MN/m and 90 kN·s/m per bogie, wheelbase 3.0 m); the pitch
//! inertias (slender bodies of 22 m and 3 m) and the bogie-centre spacing (14 m) are assumed.
//! The leading wheel carries the scenario's wheel flat. The start assumes equal static wheel
//! loads; the rail under the four wheels deflects slightly differently, so the contact forces
//! start within 0.6 % of the static load and settle.

#![allow(clippy::needless_range_loop)] // index loops mirror the DOF numbering

use std::path::PathBuf;
use std::time::Duration;

use clap::Parser;
use nalgebra::{DMatrix, DVector};
use railtrack::contact::{ContactLaw, ContactSolver};
use railtrack::cosim::protocol::{coupling, flags, kind, status, Request, Response};
use railtrack::cosim::transport::{ClientLink, WaitMode};
use railtrack::model::{WheelFlatProfile, GRAVITY_M_S2};
use railtrack::scenario::Scenario;
use railtrack::solver::integrator_for;

/// 10-DOF half car for `railtrack serve`.
#[derive(Parser)]
struct Args {
    /// Server instance.
    #[arg(long)]
    instance: String,
    /// CSV to write: t_s, wheel_x_m (leading wheel), contact_force_{1..4}_n, rail_disp_{1..4}_m.
    #[arg(long)]
    out: PathBuf,
    /// Speed, km/h.
    #[arg(long, default_value_t = 300.0)]
    speed: f64,
    /// Ask the server to exit at the end.
    #[arg(long)]
    shutdown: bool,
}

const N: usize = 10;
const WHEELS: [usize; 4] = [6, 7, 8, 9];

fn check(what: &str, r: &Response) -> Result<(), String> {
    if r.header.status == status::OK {
        Ok(())
    } else {
        Err(format!(
            "{what}: status {}: {}",
            r.header.status,
            r.message_str()
        ))
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    railtrack::cosim::quiet_middleware_logs();
    let args = Args::parse();
    if !(args.speed > 0.0 && args.speed <= 1000.0) {
        return Err(format!("--speed {}: must be in (0, 1000] km/h", args.speed).into());
    }
    let scenario = Scenario::paper2016();
    let g = GRAVITY_M_S2;
    // Half car on one rail.
    let (mc, jc, mt, jt, mw) = (
        53.5e3 / 2.0,
        53.5e3 * 22.0_f64.powi(2) / 12.0 / 2.0,
        3.6e3 / 2.0,
        3.6e3 * 9.0 / 12.0 / 2.0,
        2.0e3 / 2.0,
    );
    let (k1, c1, k2, c2) = (1.31e6, 3.0e4, 3.8e6, 9.0e4);
    let (lc, lt) = (7.0, 1.5);
    let mut m = DMatrix::<f64>::zeros(N, N);
    for (i, v) in [mc, jc, mt, jt, mt, jt, mw, mw, mw, mw].iter().enumerate() {
        m[(i, i)] = *v;
    }
    let (mut k, mut c) = (DMatrix::<f64>::zeros(N, N), DMatrix::<f64>::zeros(N, N));
    let mut spring = |gv: &[(usize, f64)], ks: f64, cs: f64| {
        for &(i, a) in gv {
            for &(j, b) in gv {
                k[(i, j)] += ks * a * b;
                c[(i, j)] += cs * a * b;
            }
        }
    };
    // Secondary: car body at ±lc to bogie centres.
    spring(&[(0, 1.0), (1, -lc), (2, -1.0)], k2, c2);
    spring(&[(0, 1.0), (1, lc), (4, -1.0)], k2, c2);
    // Primary: bogie at ±lt to wheelsets.
    spring(&[(2, 1.0), (3, -lt), (6, -1.0)], k1, c1);
    spring(&[(2, 1.0), (3, lt), (7, -1.0)], k1, c1);
    spring(&[(4, 1.0), (5, -lt), (8, -1.0)], k1, c1);
    spring(&[(4, 1.0), (5, lt), (9, -1.0)], k1, c1);
    let gravity = DVector::from_vec(vec![
        mc * g,
        0.0,
        mt * g,
        0.0,
        mt * g,
        0.0,
        mw * g,
        mw * g,
        mw * g,
        mw * g,
    ]);
    let offsets = [lc + lt, lc - lt, -lc + lt, -lc - lt]; // wheel positions ahead of the car centre

    let dt = scenario.solver.dt_s;
    let co = integrator_for(scenario.solver.integrator, scenario.solver.theta).coefficients(dt);
    let khat = &k + &m * co.k_mass + &c * co.k_damp;
    let kinv = khat.try_inverse().ok_or("singular vehicle matrix")?;
    let v_comp = DMatrix::from_fn(4, 4, |i, j| kinv[(WHEELS[i], WHEELS[j])]);
    let law = ContactLaw::from_params(&scenario.contact);
    let laws = [law; 4];
    let radius = scenario.vehicle.wheel_radius_m;
    let flat = WheelFlatProfile::new(
        scenario.irregularity.wheel_flat.length_m,
        radius,
        scenario.flat_impact_x_m(),
    );
    let speed = args.speed / 3.6;
    let x_lead0 = scenario.run.start_x_m + offsets[0] - offsets[3];
    let x_at = |t: f64, j: usize| x_lead0 - (offsets[0] - offsets[j]) + speed * t;
    let load = (mc + 2.0 * mt + 4.0 * mw) * g / 4.0;

    let mut link = ClientLink::open(&args.instance, WaitMode::Busy, Duration::from_secs(5))?;
    link.wait_for_server(Duration::from_secs(10))?;
    let mut req = Request::default();
    req.header.kind = kind::HANDSHAKE;
    req.header.flags = flags::PREPARE_NEXT;
    req.dt_s = dt;
    req.n_wheels = 4;
    req.coupling = coupling::FORCE;
    for j in 0..4 {
        let w = &mut req.wheels[j];
        w.x_end_m = x_at(0.0, j);
        w.static_load_n = load;
        w.radius_m = radius;
        w.next_x_m = x_at(co.collocation * dt, j);
    }
    let r = link.round_trip(&req)?;
    check("handshake", r)?;
    let length = r.track_length_m;
    // Static state: wheels on the deflected rail, the rest from the suspension equilibrium.
    let mut u = DVector::<f64>::zeros(N);
    for j in 0..4 {
        let irr = if j == 0 {
            flat.depth_at(x_at(0.0, 0))
        } else {
            0.0
        };
        u[WHEELS[j]] = r.wheels[j].rail_disp_m + irr + law.penetration(load);
    }
    let free: Vec<usize> = (0..6).collect();
    let krr = k.select_rows(&free).select_columns(&free);
    let krw = k.select_rows(&free).select_columns(&WHEELS);
    let uw = DVector::from_fn(4, |j, _| u[WHEELS[j]]);
    let ur = krr
        .lu()
        .solve(&(gravity.rows(0, 6) - &krw * &uw))
        .ok_or("singular suspension")?;
    u.rows_mut(0, 6).copy_from(&ur);
    let (mut v, mut a) = (DVector::<f64>::zeros(N), DVector::<f64>::zeros(N));
    let mut w_free: Vec<f64> = (0..4).map(|j| r.wheels[j].next_w_free_m).collect();
    let mut h: Vec<f64> = r.next_compliance[..16].to_vec();

    let steps = (scenario.solver.duration_s / dt).round() as usize;
    let mut solver = ContactSolver::new(4);
    let mut q = [load; 4];
    let mut out = String::from("t_s,wheel_x_m,contact_force_1_n,contact_force_2_n,contact_force_3_n,contact_force_4_n,rail_disp_1_m,rail_disp_2_m,rail_disp_3_m,rail_disp_4_m\n");
    let mut peak = [0.0_f64; 4];
    req.header.kind = kind::STEP;
    for step in 0..steps {
        let t = step as f64 * dt;
        let t1 = (step + 1) as f64 * dt;
        if x_at(t1 + co.collocation * dt, 0) > length {
            eprintln!("the leading wheel reaches the end of the track at t = {t:.4} s");
            break;
        }
        // Vehicle step: free response and compliance at the collocation time.
        let mut p = DVector::<f64>::zeros(N);
        let mut qv = DVector::<f64>::zeros(N);
        for i in 0..N {
            let (pi, qi) = co.history(u[i], v[i], a[i]);
            p[i] = pi;
            qv[i] = qi;
        }
        let rhs = &gravity + &m * p + &c * qv;
        let z_free = &kinv * rhs;
        let mut d = [0.0; 4];
        let mut amat = [0.0; 16];
        for j in 0..4 {
            let xc = x_at(t + co.collocation * dt, j);
            let irr = if j == 0 { flat.depth_at(xc) } else { 0.0 };
            d[j] = z_free[WHEELS[j]] - w_free[j] - irr;
            for i in 0..4 {
                amat[j * 4 + i] = h[j * 4 + i] + v_comp[(j, i)];
            }
        }
        solver.solve(&laws, &d, &amat, &mut q)?;
        let mut uc = z_free;
        for j in 0..4 {
            for i in 0..N {
                uc[i] -= kinv[(i, WHEELS[j])] * q[j];
            }
        }
        for i in 0..N {
            let (u1, v1, a1) = co.update(u[i], v[i], a[i], uc[i]);
            (u[i], v[i], a[i]) = (u1, v1, a1);
        }
        // Track step.
        req.header.step_index = step as i64;
        req.header.time_s = t;
        let prepare = step + 1 < steps && x_at(t1 + 2.0 * co.collocation * dt, 0) <= length;
        req.header.flags = if prepare { flags::PREPARE_NEXT } else { 0 };
        for j in 0..4 {
            let w = &mut req.wheels[j];
            w.x_m = x_at(t + co.collocation * dt, j);
            w.x_end_m = x_at(t1, j);
            w.force_n = q[j];
            w.next_x_m = x_at(t1 + co.collocation * dt, j);
        }
        let r = link.round_trip(&req)?;
        check("step", r)?;
        for j in 0..4 {
            w_free[j] = r.wheels[j].next_w_free_m;
            peak[j] = peak[j].max(q[j]);
        }
        h.copy_from_slice(&r.next_compliance[..16]);
        out.push_str(&format!(
            "{t1},{},{},{},{},{},{},{},{},{}\n",
            x_at(t1, 0),
            q[0],
            q[1],
            q[2],
            q[3],
            r.wheels[0].rail_disp_m,
            r.wheels[1].rail_disp_m,
            r.wheels[2].rail_disp_m,
            r.wheels[3].rail_disp_m
        ));
    }
    if args.shutdown {
        let mut bye = Request::default();
        bye.header.kind = kind::SHUTDOWN;
        link.round_trip(&bye)?;
    }
    std::fs::write(&args.out, out)?;
    println!(
        "static wheel load {:.1} kN; peak contact forces {:.1} / {:.1} / {:.1} / {:.1} kN (wheel 1 has the flat); wrote {}",
        load / 1e3,
        peak[0] / 1e3,
        peak[1] / 1e3,
        peak[2] / 1e3,
        peak[3] / 1e3,
        args.out.display()
    );
    Ok(())
}
