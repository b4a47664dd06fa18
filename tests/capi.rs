//! The C ABI: `interfaces/railtrack.h` compiled with `cc -std=c11` agrees with the library on
//! every constant and on the layout of its one struct; `examples/c/vehicle_2dof.c`, linked
//! against `librailtrack.so`, reproduces the in-process run to 1e-9 of the peak force on an
//! embedded track and as a client of `railtrack serve`; bad calls return codes with a text.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use railtrack::scenario::Scenario;
use railtrack::sim::run_speed;

use common::library_dir as target_dir;

fn work_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("railtrack-capi-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn cc(sources: &[&Path], out: &Path) {
    let lib = target_dir();
    assert!(
        lib.join("librailtrack.so").exists(),
        "{} has no librailtrack.so (crate-type cdylib)",
        lib.display()
    );
    let st = Command::new("cc")
        .args(["-std=c11", "-O2", "-Wall", "-Wextra", "-Werror", "-I"])
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/interfaces"))
        .args(sources)
        .arg("-L")
        .arg(&lib)
        .args(["-lrailtrack", "-lm"])
        // DT_RPATH, not DT_RUNPATH: this build's library wins over a stale one that cargo's
        // LD_LIBRARY_PATH (target/release first) may hold.
        .arg(format!("-Wl,--disable-new-dtags,-rpath,{}", lib.display()))
        .arg("-o")
        .arg(out)
        .status()
        .expect("cc is needed for the C ABI tests");
    assert!(st.success(), "cc failed");
}

fn wait(child: &mut Child, limit: Duration) -> std::process::ExitStatus {
    let start = Instant::now();
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            panic!("process did not finish within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn the_header_agrees_with_the_library() {
    let dir = work_dir("abi");
    let src = dir.join("abi.c");
    std::fs::write(
        &src,
        r#"
#include <stdio.h>
#include <string.h>
#include "railtrack.h"
int main(void) {
    railtrack_t *h = NULL;
    char msg[256];
    /* constants and layout */
    printf("%u %d %d %d %d %d %d %d %u %u %u %u %zu %zu %d\n", railtrack_abi_version(),
           RAILTRACK_OK, RAILTRACK_ERR_ARGUMENT, RAILTRACK_ERR_SCENARIO, RAILTRACK_ERR_REFUSED,
           RAILTRACK_ERR_TRANSPORT, RAILTRACK_ERR_BUFFER, RAILTRACK_ERR_UNSUPPORTED,
           RAILTRACK_COUPLING_DISPLACEMENT, RAILTRACK_COUPLING_FORCE, RAILTRACK_TENTATIVE,
           RAILTRACK_PREPARE_NEXT, sizeof(railtrack_step_outputs),
           sizeof(railtrack_lateral_outputs), RAILTRACK_LATERAL_PROBE_COLUMNS);
    if (railtrack_abi_version() != RAILTRACK_ABI_VERSION) return 10;
    /* a bad scenario: a code and a text naming the key */
    int rc = railtrack_open_embedded("[track]\nlength_m = -5\n", &h);
    railtrack_last_error(msg, sizeof msg);
    printf("%d %s\n", rc, msg);
    /* null arguments */
    if (railtrack_open_embedded(NULL, NULL) != RAILTRACK_ERR_ARGUMENT) return 11;
    if (railtrack_step(NULL, 0, NULL, NULL, NULL, NULL, NULL, NULL) != RAILTRACK_ERR_ARGUMENT) return 12;
    if (railtrack_open_embedded(NULL, &h) != RAILTRACK_OK) return 13;
    double x = 50.0, p = 8e4, w = 0.0;
    /* a step before the handshake, a bad wheel count, a bad dt */
    if (railtrack_step(h, 0, &x, &x, &p, NULL, NULL, NULL) != RAILTRACK_ERR_REFUSED) return 14;
    if (railtrack_handshake(h, 65, 2, 1e-4, &x, &p, 0.46, &w) != RAILTRACK_ERR_ARGUMENT) return 15;
    const uint8_t bad_rail = 2, rail_1 = 1;
    if (railtrack_set_rails(h, 1, &bad_rail) != RAILTRACK_ERR_ARGUMENT) return 24;
    /* A one-rail track refuses a wheel on rail 1 when it is set, and accepts rail 0. */
    if (railtrack_set_rails(h, 1, &rail_1) != RAILTRACK_ERR_REFUSED) return 25;
    if (railtrack_set_rails(h, 0, NULL) != RAILTRACK_OK) return 27;
    rc = railtrack_handshake(h, 1, 2, 2e-4, &x, &p, 0.46, &w);
    railtrack_last_error(msg, sizeof msg);
    printf("%d %s\n", rc, msg);
    if (railtrack_handshake(h, 1, 2, 1e-4, &x, &p, 0.46, &w) != RAILTRACK_OK) return 16;
    size_t need = 0;
    if (railtrack_checkpoint(h, NULL, 0, &need) != RAILTRACK_ERR_BUFFER || need == 0) return 17;
    printf("checkpoint %zu bytes, static rail %.6e m, version %s\n", need, w, railtrack_version());
    /* checkpoint, two steps, restore, the same two steps: the same answers */
    static uint8_t cp[1 << 20];
    size_t len = 0;
    if (need > sizeof cp || railtrack_checkpoint(h, cp, sizeof cp, &len) != RAILTRACK_OK) return 18;
    double f = 9e4, r1[2], r2[2];
    railtrack_step_outputs o = {0};
    for (int k = 0; k < 2; k++) {
        o.rail_disp_m = &r1[k];
        if (railtrack_step(h, 0, &x, &x, &f, NULL, NULL, &o) != RAILTRACK_OK) return 19;
    }
    if (railtrack_restore(h, cp, len) != RAILTRACK_OK) return 20;
    for (int k = 0; k < 2; k++) {
        o.rail_disp_m = &r2[k];
        if (railtrack_step(h, 0, &x, &x, &f, NULL, NULL, &o) != RAILTRACK_OK) return 21;
    }
    if (memcmp(r1, r2, sizeof r1) != 0) return 22;
    if (railtrack_restore(h, cp, 10) != RAILTRACK_ERR_REFUSED) return 23;
    /* the scheme: the default scenario's Wilson-θ */
    railtrack_integrator_info info;
    if (railtrack_integrator(h, &info) != RAILTRACK_OK) return 28;
    printf("integrator %u %.3f %.6f %.3f %.3f\n", info.kind, info.theta, info.beta, info.gamma,
           info.alpha);
    railtrack_close(h);
    /* a bad instance name is the caller's argument, not a transport failure */
    railtrack_t *c = NULL;
    if (railtrack_open_client("no spaces allowed", 0.1, &c) != RAILTRACK_ERR_ARGUMENT) return 29;
    /* the real-time mode of this thread: a bad priority is refused, nothing done */
    uint32_t g = 99;
    if (railtrack_realtime(-1, 200, &g) != RAILTRACK_ERR_ARGUMENT || g != 99) return 30;
    railtrack_last_error(msg, sizeof msg);
    printf("realtime refused: %s\n", msg);
    if (railtrack_realtime(-1, 10, &g) != RAILTRACK_OK) return 31;
    railtrack_last_error(msg, sizeof msg);
    printf("realtime granted %u [%s]\n", g, msg);
    return 0;
}
"#,
    )
    .unwrap();
    let exe = dir.join("abi");
    cc(&[&src], &exe);
    let o = Command::new(&exe).output().unwrap();
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(o.status.success(), "exit {:?}: {text}", o.status.code());
    let mut lines = text.lines();
    use railtrack::ffi::capi::*;
    let expected = format!(
        "{ABI_VERSION} {RAILTRACK_OK} {RAILTRACK_ERR_ARGUMENT} {RAILTRACK_ERR_SCENARIO} \
         {RAILTRACK_ERR_REFUSED} {RAILTRACK_ERR_TRANSPORT} {RAILTRACK_ERR_BUFFER} \
         {RAILTRACK_ERR_UNSUPPORTED} {} {} {} {} {} {} {LATERAL_PROBE_COLUMNS}",
        railtrack::cosim::protocol::coupling::DISPLACEMENT,
        railtrack::cosim::protocol::coupling::FORCE,
        railtrack::cosim::protocol::flags::TENTATIVE,
        railtrack::cosim::protocol::flags::PREPARE_NEXT,
        std::mem::size_of::<StepOutputs>(),
        std::mem::size_of::<LateralOutputs>()
    );
    assert!(
        text.contains("realtime refused: priority = 200: must be in [1, 99] (SCHED_FIFO)"),
        "{text}"
    );
    let granted = text
        .lines()
        .find_map(|l| l.strip_prefix("realtime granted "))
        .and_then(|l| l.split(' ').next())
        .and_then(|g| g.parse::<u32>().ok())
        .unwrap();
    assert!(granted <= 7, "{granted}");
    assert_eq!(lines.next().unwrap(), expected);
    let bad = lines.next().unwrap();
    assert!(
        bad.starts_with(&format!("{RAILTRACK_ERR_SCENARIO} track.length_m = -5")),
        "{bad}"
    );
    let dt = lines.next().unwrap();
    assert!(
        dt.starts_with(&format!(
            "{RAILTRACK_ERR_REFUSED} dt_s = 0.0002: this track integrates"
        )),
        "{dt}"
    );
    assert!(lines.next().unwrap().starts_with("checkpoint "));
    let s = railtrack::scenario::Scenario::paper2016();
    assert_eq!(
        lines.next().unwrap(),
        format!("integrator 1 {:.3} 0.166667 0.500 0.000", s.solver.theta)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Max |ΔQ| of the C vehicle's history against the in-process run, and the peak.
fn compare(csv: &Path) -> (f64, f64, usize) {
    let reference = run_speed(&Scenario::paper2016(), 300.0, &mut |_, _| {}).unwrap();
    let text = std::fs::read_to_string(csv).unwrap();
    let mut worst = 0.0_f64;
    let mut rows = 0;
    for (line, r) in text.lines().skip(1).zip(&reference.history) {
        let v: Vec<f64> = line.split(',').map(|x| x.trim().parse().unwrap()).collect();
        assert!((v[0] - r.t_s).abs() < 1e-12, "{line}");
        worst = worst.max((v[2] - r.contact_force_n).abs());
        rows += 1;
    }
    (worst, reference.summary.max_contact_force_n, rows)
}

#[test]
fn the_c_vehicle_matches_the_in_process_run_embedded_and_as_a_client() {
    let dir = work_dir("vehicle");
    let exe = dir.join("vehicle_2dof");
    cc(
        &[Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/examples/c/vehicle_2dof.c"
        ))],
        &exe,
    );
    // Embedded.
    let csv = dir.join("embedded.csv");
    let mut c = Command::new(&exe)
        .args(["embedded"])
        .arg(&csv)
        .arg("300")
        .spawn()
        .unwrap();
    assert!(wait(&mut c, Duration::from_secs(120)).success());
    let (dq, peak, rows) = compare(&csv);
    assert_eq!(rows, 20_001);
    // The C vehicle computes its step in its own order of operations: round-off apart.
    assert!(dq <= 1e-9 * peak, "embedded: max |ΔQ| {dq} N of {peak} N");
    // Client of a server.
    let instance = format!("capi-{}", std::process::id());
    let mut server = Command::new(env!("CARGO_BIN_EXE_railtrack"))
        .args(["serve", "--quiet", "--instance", &instance])
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let csv = dir.join("client.csv");
    let mut c = Command::new(&exe)
        .arg(format!("client:{instance}"))
        .arg(&csv)
        .args(["300", "--shutdown"])
        .spawn()
        .unwrap();
    let ok = wait(&mut c, Duration::from_secs(120)).success();
    let _ = wait(&mut server, Duration::from_secs(20));
    assert!(ok);
    let (dq, peak, rows) = compare(&csv);
    assert_eq!(rows, 20_001);
    assert!(dq <= 1e-9 * peak, "client: max |ΔQ| {dq} N of {peak} N");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_fortran_vehicle_matches_the_in_process_run() {
    let have = Command::new("gfortran")
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !have {
        assert!(
            std::env::var_os("RAILTRACK_REQUIRE_FORTRAN").is_none(),
            "RAILTRACK_REQUIRE_FORTRAN is set, but gfortran is not installed"
        );
        eprintln!("SKIPPED the_fortran_vehicle_matches_the_in_process_run: no gfortran");
        return;
    }
    let dir = work_dir("fortran");
    let exe = dir.join("vehicle_2dof_f");
    let lib = target_dir();
    let root = env!("CARGO_MANIFEST_DIR");
    let st = Command::new("gfortran")
        .args(["-std=f2008", "-O2", "-Wall", "-Werror", "-J"])
        .arg(&dir)
        .arg(format!("{root}/interfaces/railtrack.f90"))
        .arg(format!("{root}/examples/fortran/vehicle_2dof.f90"))
        .arg("-L")
        .arg(&lib)
        .arg("-lrailtrack")
        // DT_RPATH, not DT_RUNPATH: this build's library wins over a stale one that cargo's
        // LD_LIBRARY_PATH (target/release first) may hold.
        .arg(format!("-Wl,--disable-new-dtags,-rpath,{}", lib.display()))
        .arg("-o")
        .arg(&exe)
        .status()
        .unwrap();
    assert!(st.success(), "gfortran failed");
    let csv = dir.join("fortran.csv");
    let mut c = Command::new(&exe).arg(&csv).arg("300").spawn().unwrap();
    assert!(wait(&mut c, Duration::from_secs(120)).success());
    let (dq, peak, rows) = compare(&csv);
    assert_eq!(rows, 20_001);
    assert!(dq <= 1e-9 * peak, "Fortran: max |ΔQ| {dq} N of {peak} N");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A force-coupled client through the C ABI on a rough two-rail track (independent random
/// profiles, a flat on the leading wheelset), solving its contact exactly with the answers of
/// ABI 2 alone: the prepared `next_w_free_m`, `next_compliance` and `next_rail_irregularity_m`
/// of every step (and of step 0, from `railtrack_start`). Newmark, so the collocation force is
/// the reported force of `history.csv`. It must equal the in-process run to 1e-9 of the peak
/// (the same arithmetic in another order: round-off). Without the rail irregularity it was
/// 0.44 of the peak off; with its own interpolation of the profile, 6.7e-7.
#[test]
fn a_force_coupled_c_client_on_a_rough_rail_reproduces_the_in_process_run() {
    use railtrack::contact::{ContactLaw, ContactSolver};
    use railtrack::ffi::capi::*;
    use railtrack::scenario::vehicle::{VehicleState, VehicleStepper};
    use railtrack::scenario::Scenario;
    use railtrack::sim::{run_speed, scenario_vehicle};
    use std::ffi::CString;

    let sets = [
        "track.rails=2",
        "solver.integrator=\"newmark\"",
        "solver.duration_s=0.03",
        "run.start_x_m=88",
        "irregularity.track.psd=\"german-low\"",
        "irregularity.track.rails=\"independent\"",
    ];
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let s = Scenario::from_toml_layers(None, "test", &sets).unwrap();
    let speed = 300.0;
    let reference = run_speed(&s, speed, &mut |_, _| {}).unwrap();
    let (vehicle, wheels, coeffs) = scenario_vehicle(&s, speed).unwrap();
    let m = vehicle.n_wheels();
    assert_eq!(m, 2);
    let dt = s.solver.dt_s;
    let x_at = |j: usize, t: f64| {
        wheels.kinematics.start_x_m
            + wheels.kinematics.offsets_m[j]
            + wheels.kinematics.speed_m_s * t
    };
    let toml = CString::new(s.to_toml()).unwrap();
    let mut h = std::ptr::null_mut();
    unsafe {
        assert_eq!(railtrack_open_embedded(toml.as_ptr(), &mut h), RAILTRACK_OK);
        let rails = [0u8, 1];
        assert_eq!(railtrack_set_rails(h, 2, rails.as_ptr()), RAILTRACK_OK);
    }
    let mut v = vec![0.0; m];
    let (mut wf, mut hm, mut rr) = (vec![0.0; m], vec![0.0; m * m], vec![0.0; m]);
    let (mut q, mut rail, mut pen) = (vec![0.0; m], vec![0.0; m], vec![0.0; m]);
    let mut probes = vec![0.0; 4 * PROBE_COLUMNS];
    let mut n_probes = 0u32;
    // Raw pointers into buffers that are never resized: read between the calls.
    let o = StepOutputs {
        contact_force_n: q.as_mut_ptr(),
        rail_disp_m: rail.as_mut_ptr(),
        w_free_m: std::ptr::null_mut(),
        compliance: std::ptr::null_mut(),
        next_w_free_m: wf.as_mut_ptr(),
        next_compliance: hm.as_mut_ptr(),
        penetration_m: pen.as_mut_ptr(),
        rail_disp_colloc_m: std::ptr::null_mut(),
        rail_vel_m_s: v.as_mut_ptr(),
        rail_acc_m_s2: std::ptr::null_mut(),
        rail_irregularity_m: std::ptr::null_mut(),
        next_rail_irregularity_m: rr.as_mut_ptr(),
        probes: probes.as_mut_ptr(),
        probe_capacity: 4,
        n_probes: &mut n_probes,
        rail_irregularity_end_m: std::ptr::null_mut(),
    };
    let x0: Vec<f64> = (0..m).map(|j| x_at(j, 0.0)).collect();
    let x1: Vec<f64> = (0..m).map(|j| x_at(j, dt)).collect();
    let loads = vehicle.static_wheel_loads_n().unwrap();
    let rc = unsafe {
        railtrack_start(
            h,
            m as u32,
            2,
            dt,
            x0.as_ptr(),
            loads.as_ptr(),
            s.vehicle.wheel_radius_m,
            x1.as_ptr(),
            &o,
        )
    };
    assert_eq!(rc, RAILTRACK_OK);
    // The start's answers: the static loads, the law's penetration, one probe per rail, and
    // each wheel's own rail's profile at the prepared positions.
    let law = ContactLaw::from_params(&s.contact);
    assert_eq!(q, loads);
    assert_eq!(n_probes, 2, "the default probe on both rails");
    for j in 0..m {
        assert_eq!(pen[j].to_bits(), law.penetration(loads[j]).to_bits());
        let p = s.rail_profile(j as u8).unwrap().unwrap();
        assert_eq!(rr[j].to_bits(), p.at(x1[j]).to_bits(), "wheel {j}");
    }
    assert!((rr[0] - rr[1]).abs() > 1e-5, "the rails differ: {rr:?}");
    // The vehicle in equilibrium on the static rail.
    let u_w: Vec<f64> = (0..m)
        .map(|j| rail[j] + wheels.irregularities.at(j, x0[j]) + law.penetration(loads[j]))
        .collect();
    let mut state = vehicle.static_state(&u_w).unwrap();
    let mut next = VehicleState::zeros(vehicle.n_dof());
    let mut stepper = VehicleStepper::new(&vehicle, coeffs).unwrap();
    let mut solver = ContactSolver::new(m);
    let laws = vec![law; m];
    let steps = (s.solver.duration_s / dt).round() as usize;
    let mut max_err: f64 = 0.0;
    let mut peak: f64 = 0.0;
    for k in 0..steps {
        let t = k as f64 * dt;
        let xc: Vec<f64> = (0..m).map(|j| x_at(j, t + dt)).collect();
        let xn: Vec<f64> = (0..m).map(|j| x_at(j, t + 2.0 * dt)).collect();
        stepper.begin(&state);
        // Irregularity: the wheel's own flat plus the rail's, as the track reported it.
        let r: Vec<f64> = (0..m)
            .map(|j| wheels.irregularities.wheel_at(j, xc[j]) + rr[j])
            .collect();
        let mut qc = vec![0.0; m];
        solver
            .solve_compliance(
                &laws,
                stepper.z_free(),
                &wf,
                &r,
                &hm,
                Some(stepper.compliance()),
                &mut qc,
            )
            .unwrap();
        let rc = unsafe {
            railtrack_step(
                h,
                RAILTRACK_PREPARE_NEXT_FLAG,
                xc.as_ptr(),
                xc.as_ptr(),
                qc.as_ptr(),
                std::ptr::null(),
                xn.as_ptr(),
                &o,
            )
        };
        assert_eq!(rc, RAILTRACK_OK, "step {k}");
        stepper.finish(&state, &qc, &mut next);
        std::mem::swap(&mut state, &mut next);
        let want = reference.history[k + 1].contact_force_n;
        max_err = max_err.max((qc[0] - want).abs());
        peak = peak.max(want.abs());
    }
    unsafe { railtrack_close(h) };
    eprintln!(
        "force-coupled C client on a rough two-rail track: max |ΔQ| = {max_err:.3e} N = {:.2e} of the peak {:.1} kN",
        max_err / peak,
        peak / 1e3
    );
    assert!(peak > 2.0 * loads[0], "the run must go over the flat");
    assert!(max_err <= 1e-9 * peak, "{max_err} N vs peak {peak} N");
}

const RAILTRACK_PREPARE_NEXT_FLAG: u32 = 2;

/// The C program of the lateral test: two wheels on the two rails of a 3-D track, force
/// coupling, lateral forces and contact offsets set each step; prints every lateral answer.
const LATERAL_C: &str = r#"
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "railtrack.h"
static const char *SCENARIO =
    "[track]\nmodel = \"3d\"\nrails = 2\nlength_m = 80\n[run]\nprobe_x_m = 35\n";
static int fail(const char *what, int rc) {
    char msg[512];
    railtrack_last_error(msg, sizeof msg);
    fprintf(stderr, "%s: %d %s\n", what, rc, msg);
    return 1;
}
/* every value as the hex digits of its bits: exact */
static void row(const char *tag, int n, const double *v) {
    printf("%s", tag);
    for (int i = 0; i < n; i++) {
        unsigned long long u;
        memcpy(&u, &v[i], sizeof u);
        printf(" %016llx", u);
    }
    printf("\n");
}
int main(int argc, char **argv) {
    railtrack_t *h = NULL;
    int rc = argc > 1 && strncmp(argv[1], "client:", 7) == 0
                 ? railtrack_open_client(argv[1] + 7, 20.0, &h)
                 : railtrack_open_embedded(SCENARIO, &h);
    if (rc) return fail("open", rc);
    double dt, theta, len;
    railtrack_info(h, &dt, &theta, &len);
    if (isnan(dt)) dt = 1e-4; /* a client knows the server's after its start */
    const uint8_t rails[2] = {0, 1};
    if ((rc = railtrack_set_rails(h, 2, rails))) return fail("rails", rc);
    double y[2] = {1.5e4, -4e3}, e[2] = {0.01, -0.02};
    /* beyond the running surface: refused by name, nothing set */
    double far[2] = {0.01, 0.08};
    if (railtrack_set_lateral(h, 2, y, NULL) != RAILTRACK_ERR_ARGUMENT) return 30;
    if ((rc = railtrack_set_lateral(h, 2, y, e))) return fail("lateral", rc);
    double x[2] = {30.0, 30.0}, p[2] = {8e4, 7e4};
    double lat[2], roll[2], latc[2], rollc[2], free_[2], vfree[2], qy[4], yy[4], nfree[2],
        nvfree[2], nqy[4], nyy[4], probes[4 * RAILTRACK_LATERAL_PROBE_COLUMNS], disp[2];
    uint32_t np = 0;
    railtrack_lateral_outputs lo = {lat, NULL, roll, NULL, latc, rollc, free_, vfree, qy, yy,
                                    nfree, nvfree, nqy, nyy, probes, 4, &np};
    railtrack_step_outputs so = {0};
    so.rail_disp_m = disp;
    if ((rc = railtrack_start(h, 2, RAILTRACK_COUPLING_FORCE, dt, x, p, 0.46, x, &so)))
        return fail("start", rc);
    if ((rc = railtrack_get_lateral(h, &lo))) return fail("get_lateral", rc);
    row("start", 2, disp);
    row("lat", 2, lat);
    row("roll", 2, roll);
    row("next", 2, nfree);
    row("nyy", 4, nyy);
    for (int k = 0; k < 20; k++) {
        double w = sin(0.3 * k), xc[2], xe[2], nx[2], q[2] = {8e4 + 2e3 * w, 7e4 - 1e3 * w};
        for (int j = 0; j < 2; j++) {
            xc[j] = 30.0 + 0.005 * k;
            xe[j] = xc[j] + 0.001;
            nx[j] = xc[j] + 0.005;
        }
        double yk[2] = {1.5e4 + 3e3 * w, -4e3 + 1e3 * w};
        if ((rc = railtrack_set_lateral(h, 2, yk, e))) return fail("lateral", rc);
        if ((rc = railtrack_step(h, RAILTRACK_PREPARE_NEXT, xc, xe, q, NULL, nx, &so)))
            return fail("step", rc);
        if ((rc = railtrack_get_lateral(h, &lo))) return fail("get_lateral", rc);
        row("disp", 2, disp);
        row("lat", 2, lat);
        row("roll", 2, roll);
        row("latc", 2, latc);
        row("rollc", 2, rollc);
        row("free", 2, free_);
        row("vfree", 2, vfree);
        row("qy", 4, qy);
        row("yy", 4, yy);
        row("next", 2, nfree);
        row("nvfree", 2, nvfree);
        row("nqy", 4, nqy);
        row("nyy", 4, nyy);
        row("probe", (int)(np < 4 ? np : 4) * RAILTRACK_LATERAL_PROBE_COLUMNS, probes);
    }
    /* a bad offset in a step: refused by name, the step not taken */
    if ((rc = railtrack_set_lateral(h, 2, y, far))) return fail("lateral", rc);
    double xs[2] = {30.2, 30.2}, qs[2] = {8e4, 7e4};
    rc = railtrack_step(h, 0, xs, xs, qs, NULL, NULL, &so);
    char msg[512];
    railtrack_last_error(msg, sizeof msg);
    printf("refused %d %s\n", rc, msg);
    if (argc > 2) railtrack_shutdown(h);
    railtrack_close(h);
    return 0;
}
"#;

/// The same calls on the typed step in this process, printed as the C program prints them (the
/// bits of every value).
fn lateral_reference() -> String {
    use railtrack::track::{
        Coupling, SessionSetup, StepInput, StepOutput, TrackSession, WheelSetup, WheelStep,
    };
    let s = common::scenario(&[
        "track.model=3d",
        "track.rails=2",
        "track.length_m=80",
        "run.probe_x_m=35",
    ]);
    let mut t = TrackSession::new(&s, 2).unwrap();
    let (y, e) = ([1.5e4, -4e3], [0.01, -0.02]);
    let wheels: Vec<WheelSetup> = (0..2)
        .map(|j| WheelSetup {
            x_m: 30.0,
            static_load_n: [8e4, 7e4][j],
            radius_m: 0.46,
            rail: j as u8,
            lateral_force_n: y[j],
            contact_offset_m: e[j],
        })
        .collect();
    let mut text = String::new();
    let mut row = |tag: &str, v: &[f64]| {
        text.push_str(tag);
        for x in v {
            text.push_str(&format!(" {:016x}", x.to_bits()));
        }
        text.push('\n');
    };
    let pick = |o: &StepOutput, f: fn(&railtrack::track::WheelAnswer) -> f64| -> Vec<f64> {
        o.wheels.iter().map(f).collect()
    };
    let o = t
        .start(&SessionSetup {
            wheels: &wheels,
            coupling: Coupling::Force,
            law: None,
            next_x_m: Some(&[30.0, 30.0]),
        })
        .unwrap();
    row("start", &pick(o, |w| w.rail_disp_m));
    row("lat", &pick(o, |w| w.rail_lat_disp_m));
    row("roll", &pick(o, |w| w.rail_roll_rad));
    row("next", &pick(o, |w| w.next_lat_free_m));
    row("nyy", &o.next_compliance_yy);
    for k in 0..20 {
        let w = (0.3 * k as f64).sin();
        let xc = 30.0 + 0.005 * k as f64;
        let steps: Vec<WheelStep> = (0..2)
            .map(|j| WheelStep {
                x_m: xc,
                x_end_m: xc + 0.001,
                force_n: [8e4 + 2e3 * w, 7e4 - 1e3 * w][j],
                next_x_m: xc + 0.005,
                lateral_force_n: [1.5e4 + 3e3 * w, -4e3 + 1e3 * w][j],
                contact_offset_m: e[j],
                ..WheelStep::default()
            })
            .collect();
        let o = t
            .step(&StepInput {
                wheels: &steps,
                tentative: false,
                prepare_next: true,
            })
            .unwrap();
        row("disp", &pick(o, |w| w.rail_disp_m));
        row("lat", &pick(o, |w| w.rail_lat_disp_m));
        row("roll", &pick(o, |w| w.rail_roll_rad));
        row("latc", &pick(o, |w| w.rail_lat_disp_colloc_m));
        row("rollc", &pick(o, |w| w.rail_roll_colloc_rad));
        row("free", &pick(o, |w| w.lat_free_m));
        row("vfree", &pick(o, |w| w.lat_vel_free_m_s));
        row("qy", &o.compliance_qy);
        row("yy", &o.compliance_yy);
        row("next", &pick(o, |w| w.next_lat_free_m));
        row("nvfree", &pick(o, |w| w.next_lat_vel_free_m_s));
        row("nqy", &o.next_compliance_qy);
        row("nyy", &o.next_compliance_yy);
        let probes: Vec<f64> = o
            .lateral_probes
            .iter()
            .take(4)
            .flat_map(|p| {
                [
                    p.lat_disp_m,
                    p.lat_vel_m_s,
                    p.lat_acc_m_s2,
                    p.roll_rad,
                    p.roll_rate_rad_s,
                    p.roll_acc_rad_s2,
                ]
            })
            .collect();
        row("probe", &probes);
    }
    text
}

#[test]
fn the_c_abi_carries_the_3d_track_embedded_and_as_a_client() {
    let dir = work_dir("lateral");
    let src = dir.join("lateral.c");
    std::fs::write(&src, LATERAL_C).unwrap();
    let exe = dir.join("lateral");
    cc(&[&src], &exe);
    let reference = lateral_reference();
    assert!(reference.lines().count() > 200, "{reference}");
    let check = |o: std::process::Output, what: &str| {
        let text = String::from_utf8_lossy(&o.stdout).to_string();
        assert!(
            o.status.success(),
            "{what}: exit {:?}: {text}{}",
            o.status.code(),
            String::from_utf8_lossy(&o.stderr)
        );
        let (answers, refused) = text.split_once("refused ").expect("the refusal line");
        // The same arithmetic on both sides: every printed digit agrees.
        assert_eq!(answers, reference, "{what}");
        assert!(
            refused.starts_with(&format!("{}", railtrack::ffi::capi::RAILTRACK_ERR_REFUSED))
                && refused.contains("wheels[1].contact_offset_m"),
            "{what}: {refused}"
        );
    };
    check(Command::new(&exe).output().unwrap(), "embedded");
    let instance = format!("capi-lat-{}", std::process::id());
    let mut server = Command::new(env!("CARGO_BIN_EXE_railtrack"))
        .args(["serve", "--quiet", "--instance", &instance])
        .args(["--set", "track.model=3d", "--set", "track.rails=2"])
        .args(["--set", "track.length_m=80", "--set", "run.probe_x_m=35"])
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let mut c = Command::new(&exe)
        .arg(format!("client:{instance}"))
        .arg("--shutdown")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let st = wait(&mut c, Duration::from_secs(120));
    if !st.success() {
        let _ = server.kill();
    }
    let _ = wait(&mut server, Duration::from_secs(20));
    let mut o = c.wait_with_output().unwrap();
    o.status = st;
    check(o, "client");
    let _ = std::fs::remove_dir_all(&dir);
}
