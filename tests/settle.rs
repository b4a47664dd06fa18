//! `railtrack settle`: the loop, its files, `--resume` and its refusals.
//!
//! - Open loop (`feedback = false`): the settlement is exactly the law applied to the initial
//!   track's forces for all the traffic at once (Varandas' sum does not depend on the order).
//! - Closed loop: the settlement grows monotonically and deepens where the track's stiffness
//!   steps, and a killed settlement resumed gives the same files as an uninterrupted one.
//! - Halving `cycle_days` changes the settlement by little (the loop converges in it).
//! - Bad input: an unknown law, negative days, a zone off the track, a parameter out of range,
//!   a train that changes the track.

use std::path::{Path, PathBuf};

use railtrack::settle::engine::{run_job, run_settle, SettleOptions};
use railtrack::settle::file::Settle;
use railtrack::settle::law::SleeperLoad;

fn text(feedback: bool, days: f64, cycle_days: f64) -> String {
    format!(
        r#"
name = "test"
[set]
"irregularity.wheel_flat.length_m" = 0.0
"track.length_m" = 60.0
"track.zones" = [{{ from_m = 30.0, to_m = 60.0, ballast_stiffness_n_m = 6.0e7 }}]
"solver.dt_s" = 2.0e-4
"run.start_x_m" = 5.0
"run.probe_x_m" = 30.0

[[traffic]]
name = "fast"
set = {{ "run.speeds_kmh" = [200.0], "solver.duration_s" = 0.75 }}
axles_per_day = 200

[[traffic]]
name = "slow"
set = {{ "run.speeds_kmh" = [120.0], "solver.duration_s" = 1.2, "vehicle.sprung_mass_kg" = 9000.0 }}
passes_per_day = 60

[settlement]
law = "varandas"
days = {days}
cycle_days = {cycle_days}
zone = [12.0, 40.0]
feedback = {feedback}
"#
    )
}

fn settle(t: &str) -> Settle {
    Settle::from_toml(t, "test.toml", "test", Path::new(".")).unwrap()
}

fn out_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("railtrack-settle-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn opts(resume: bool) -> SettleOptions {
    SettleOptions { workers: 2, resume }
}

#[test]
fn the_open_loop_is_the_law_on_the_initial_forces() {
    let s = settle(&text(false, 400.0, 50.0));
    let out = out_dir("open");
    let o = run_settle(&s, &out, opts(false), &mut |_, _| {}).unwrap();
    assert_eq!(o.state.day, 400.0);
    // The first cycles are shortened until they settle by at most max_increment_m.
    assert!(o.state.cycle > 8);
    // Every train once on the unsettled track, all 400 days of its axles in one batch.
    let n = s.sleepers.len();
    let zero = vec![0.0; n];
    let law = &s.settings.law;
    let mut loads = vec![SleeperLoad::default(); n];
    for t in 0..s.traffic.len() {
        let r = run_job(&s, t, &zero).unwrap();
        let passes = match s.traffic[t].frequency {
            railtrack::settle::file::Frequency::AxlesPerDay(a) => a / r.axles as f64 * 400.0,
            railtrack::settle::file::Frequency::PassesPerDay(p) => p * 400.0,
        };
        for (k, l) in loads.iter_mut().enumerate() {
            for a in 0..r.axles {
                law.add(l, r.axle_peaks_n[k * r.axles + a], passes);
            }
        }
    }
    for (k, l) in loads.iter().enumerate() {
        let exact = law.settlement_m(l);
        let got = o.state.settlement_m[k];
        assert!(exact > 0.0);
        assert!(
            (got - exact).abs() <= 1e-12 * exact,
            "sleeper {k}: {got} vs {exact}"
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_killed_settlement_resumes_to_the_same_result() {
    let s = settle(&text(true, 300.0, 50.0));
    let whole = out_dir("whole");
    let a = run_settle(&s, &whole, opts(false), &mut |_, _| {}).unwrap();
    // Closed loop: monotonic in every sleeper and cycle.
    let csv = std::fs::read_to_string(whole.join("settlement.csv")).unwrap();
    let n = s.sleepers.len();
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    let cycles = a.state.cycle;
    assert_eq!(rows.len(), cycles * n);
    for c in 1..cycles {
        for k in 0..n {
            assert!(rows[c * n + k][5] >= rows[(c - 1) * n + k][5]);
        }
    }
    // Killed after day 100 (the state is saved before the progress report).
    let killed = out_dir("killed");
    let r = std::panic::catch_unwind(|| {
        let _ = run_settle(&s, &killed, opts(false), &mut |day, _| {
            assert!(day < 100, "killed");
        });
    });
    assert!(r.is_err());
    let b = run_settle(&s, &killed, opts(true), &mut |_, _| {}).unwrap();
    assert!(b.ran > 0 && b.ran < cycles, "{} of {cycles}", b.ran);
    // Everything but the wall times.
    assert_eq!(a.state.loads, b.state.loads);
    assert_eq!(a.state.settlement_m, b.state.settlement_m);
    assert_eq!(a.state.cycles, b.state.cycles);
    assert_eq!(a.state.settlement_m, b.state.settlement_m);
    assert_eq!(
        csv,
        std::fs::read_to_string(killed.join("settlement.csv")).unwrap()
    );
    // Without --resume the directory is refused.
    let e = run_settle(&s, &killed, opts(false), &mut |_, _| {}).unwrap_err();
    assert!(e.0.contains("--resume"), "{e}");
    for d in [whole, killed] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn halving_the_cycle_changes_the_settlement_little() {
    let mut finals = Vec::new();
    for cd in [40.0, 20.0] {
        let s = settle(&text(true, 400.0, cd));
        let out = out_dir(&format!("cycle{cd}"));
        let o = run_settle(&s, &out, opts(false), &mut |_, _| {}).unwrap();
        finals.push(o.state.settlement_m.clone());
        let _ = std::fs::remove_dir_all(&out);
    }
    let peak = finals[1].iter().fold(0.0_f64, |m, &v| m.max(v));
    let worst = finals[0]
        .iter()
        .zip(&finals[1])
        .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
    // The loop's cycle is resolved: 40 and 20 days agree to 1 % of the largest settlement.
    assert!(worst <= 0.01 * peak, "{worst:e} of {peak:e}");
}

#[test]
fn bad_settle_files_are_refused_with_the_key() {
    let base = text(true, 400.0, 50.0);
    let cases = [
        (
            base.replace("law = \"varandas\"", "law = \"shenton\""),
            "settlement.law = \"shenton\"",
        ),
        (
            base.replace("days = 400", "days = -5"),
            "settlement.days = -5",
        ),
        (
            base.replace("zone = [12.0, 40.0]", "zone = [12.0, 400.0]"),
            "settlement.zone",
        ),
        (
            base.replace(
                "feedback = true",
                "feedback = true\n[settlement.varandas]\nbeta = 1.5",
            ),
            "settlement.varandas.beta = 1.5",
        ),
        (
            base.replace(
                "\"run.speeds_kmh\" = [200.0]",
                "\"run.speeds_kmh\" = [200.0], \"track.rails\" = 2",
            ),
            "a train cannot change the track",
        ),
        (
            base.replace("axles_per_day = 200", "axles_per_day = 0"),
            "must be in (0",
        ),
    ];
    for (t, want) in cases {
        let e = Settle::from_toml(&t, "test.toml", "test", Path::new(".")).unwrap_err();
        assert!(e.0.contains(want), "want {want:?} in: {e}");
    }
}

#[test]
fn li_selig_and_sato_run_the_loop_monotonically() {
    let base = text(true, 200.0, 50.0);
    let li = base.replace("law = \"varandas\"", "law = \"li-selig\"")
        + "[settlement.li_selig]\nwidth_m = 0.3\nlength_m = 1.2\n\
           [[settlement.li_selig.layers]]\nsoil = \"other\"\nthickness_m = 0.3\n\
           unit_weight_n_m3 = 18000\nfriction_angle_deg = 45\n\
           [[settlement.li_selig.layers]]\nsoil = \"clay-low\"\nthickness_m = 2.0\n\
           unit_weight_n_m3 = 19000\nfriction_angle_deg = 20\ncohesion_pa = 15000\n";
    let sato = base.replace("law = \"varandas\"", "law = \"sato\"")
        + "[settlement.sato]\nalpha = 1e-4\nbeta_m = 1e-9\ngamma_m = 2e-3\n";
    for (name, t) in [("li", li), ("sato", sato)] {
        let s = match Settle::from_toml(&t, "test.toml", "test", Path::new(".")) {
            Ok(s) => s,
            Err(e) => panic!("{name}: {e}"),
        };
        let out = out_dir(name);
        let o = run_settle(&s, &out, opts(false), &mut |_, _| {}).unwrap();
        assert_eq!(o.state.day, 200.0);
        let smax = o.state.cycles.last().unwrap().max_settlement_m;
        assert!(smax > 0.0, "{name}");
        for w in o.state.cycles.windows(2) {
            assert!(w[1].max_settlement_m >= w[0].max_settlement_m, "{name}");
        }
        if name == "sato" {
            // Force-independent: every zone sleeper settles by the closed form of its axles.
            let n = o.state.cumulative_axles;
            let exact = 2e-3 * (1.0 - (-1e-4 * n).exp()) + 1e-9 * n;
            for &v in &o.state.settlement_m {
                assert!((v - exact).abs() <= 1e-12 * exact);
            }
        }
        let _ = std::fs::remove_dir_all(&out);
    }
}

#[test]
fn a_settle_process_killed_with_sigkill_resumes_to_the_same_files() {
    // The command line, killed (SIGKILL) once its state holds a few cycles, then resumed.
    let dir = out_dir("sigkill-files");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("s.toml");
    std::fs::write(&file, text(true, 300.0, 50.0)).unwrap();
    let run = |out: &Path, resume: bool| {
        let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_railtrack"));
        c.args(["settle", "--quiet", "--no-plots", "--workers", "2", "--out"])
            .arg(out)
            .arg(&file);
        if resume {
            c.arg("--resume");
        }
        c
    };
    let whole = dir.join("whole");
    assert!(run(&whole, false).output().unwrap().status.success());
    let killed = dir.join("killed");
    let mut child = run(&killed, false)
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let state = killed.join("state.json");
    let t0 = std::time::Instant::now();
    loop {
        let cycles = std::fs::read_to_string(&state)
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .and_then(|v| v["cycle"].as_u64())
            .unwrap_or(0);
        if cycles >= 3 || t0.elapsed().as_secs() > 60 {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    let _ = child.kill();
    let _ = child.wait();
    let day = std::fs::read_to_string(&state)
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v["day"].as_f64())
        .unwrap_or(0.0);
    assert!(day > 0.0 && day < 300.0, "killed at day {day}: not mid-run");
    assert!(run(&killed, true).output().unwrap().status.success());
    for f in ["settlement.csv", "settle_summary.json"] {
        let (a, b) = (
            std::fs::read_to_string(whole.join(f)).unwrap(),
            std::fs::read_to_string(killed.join(f)).unwrap(),
        );
        if f == "settlement.csv" {
            assert_eq!(a, b, "{f}");
        } else {
            // The summary's settlement and history agree; its wall times do not.
            let (va, vb): (serde_json::Value, serde_json::Value) = (
                serde_json::from_str(&a).unwrap(),
                serde_json::from_str(&b).unwrap(),
            );
            for k in [
                "settlement_m",
                "history",
                "max_settlement_m",
                "cumulative_axles",
            ] {
                assert_eq!(va[k], vb[k], "{f}: {k}");
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
