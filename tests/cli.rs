//! The command line: output files, their public names, errors and warnings.

use std::path::PathBuf;
use std::process::Command;

fn railtrack() -> Command {
    Command::new(env!("CARGO_BIN_EXE_railtrack"))
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("railtrack-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn run_writes_summary_history_and_plots_with_the_public_names() {
    let out = temp_dir("run");
    let status = railtrack()
        .args(["run", "--out"])
        .arg(&out)
        .args([
            "--set",
            "solver.duration_s=0.01",
            "--set",
            "run.speeds_kmh=[200, 250.5]",
        ])
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let runs = summary["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 2);
    for key in [
        "speed_kmh",
        "static_wheel_load_n",
        "max_rail_displacement_m",
        "max_rail_velocity_m_s",
        "max_rail_acceleration_m_s2",
        "max_contact_force_n",
        "min_contact_force_n",
        "loss_of_contact_s",
        "max_pad_force_n",
        "max_ballast_force_n",
        "max_rail_moment_n_m",
        "max_contact_force_per_wheel_n",
        "steps",
        "wall_time_s",
    ] {
        assert!(runs[0].get(key).is_some(), "summary.json lacks {key}");
    }
    assert_eq!(runs[0]["steps"], 100);
    assert_eq!(runs[1]["speed_kmh"], 250.5);
    for dir in ["200kmh", "250.5kmh"] {
        let csv = std::fs::read_to_string(out.join(dir).join("history.csv")).unwrap();
        let mut lines = csv.lines();
        assert_eq!(
            lines.next().unwrap(),
            "t_s,wheel_x_m,contact_force_n,wheel_disp_m,rail_disp_contact_m,rail_disp_probe_m,\
             rail_vel_probe_m_s,rail_acc_probe_m_s2,sleeper_disp_probe_m,irregularity_m,\
             pad_force_probe_n,ballast_force_probe_n,rail_moment_probe_n_m"
        );
        let rows: Vec<Vec<f64>> = lines
            .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
            .collect();
        assert_eq!(rows.len(), 101);
        assert!(rows.iter().all(|r| r.len() == 13));
        assert!((rows[100][0] - 0.01).abs() < 1e-12);
    }
    for png in [
        "rail_acceleration.png",
        "rail_velocity.png",
        "rail_displacement.png",
        "contact_force.png",
    ] {
        let bytes = std::fs::read(out.join(png)).unwrap();
        assert_eq!(&bytes[1..4], b"PNG", "{png}");
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bad_set_fails_with_the_key_and_no_output() {
    let out = temp_dir("bad");
    let o = railtrack()
        .args(["run", "--out"])
        .arg(&out)
        .args(["--set", "track.sleeper_spacing_m=-0.6"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("track.sleeper_spacing_m = -0.6"), "{err}");
    assert!(!out.exists());
}

#[test]
fn wheel_leaving_the_track_stops_with_a_warning() {
    let out = temp_dir("leave");
    let o = railtrack()
        .args(["run", "--no-plots", "--out"])
        .arg(&out)
        .args([
            "--set",
            "track.length_m=12",
            "--set",
            "run.start_x_m=10",
            "--set",
            "run.probe_x_m=11",
            "--set",
            "run.speeds_kmh=[360]",
            "--set",
            "solver.duration_s=0.05",
        ])
        .output()
        .unwrap();
    assert!(o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("warning") && err.contains("beyond the track"),
        "{err}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    // 2 m at 100 m/s: a step from t reaches x(t + θΔt) with θ = 1.5, so the last valid step
    // starts at t = 19.8 ms (≤ 19.85 ms) and ends at 19.9 ms: 199 steps.
    let steps = summary["runs"][0]["steps"].as_u64().unwrap();
    assert_eq!(steps, 199);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn scenario_show_prints_the_resolved_scenario() {
    let o = railtrack()
        .args(["scenario", "show", "--set", "contact.model=hertz"])
        .output()
        .unwrap();
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    let v: toml::Table = text.parse().unwrap();
    assert_eq!(v["contact"]["model"].as_str(), Some("hertz"));
    assert_eq!(
        v["irregularity"]["wheel_flat"]["impact_x_m"].as_float(),
        v["run"]["probe_x_m"].as_float()
    );
}

#[test]
fn static_writes_rail_and_sleeper_tables_that_balance_the_loads() {
    let out = temp_dir("static");
    let o = railtrack()
        .args(["static", "--load", "90:1e5", "--load", "93.3:5e4", "--out"])
        .arg(&out)
        .args([
            "--set",
            "track.zones=[{from_m=91.0, to_m=95.0, ballast_stiffness_n_m=2e7}]",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let read = |f: &str| -> (String, Vec<Vec<f64>>) {
        let text = std::fs::read_to_string(out.join(f)).unwrap();
        let mut lines = text.lines();
        let head = lines.next().unwrap().to_string();
        let rows = lines
            .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
            .collect();
        (head, rows)
    };
    let (head, rail) = read("static_rail.csv");
    assert_eq!(head, "x_m,rail_0_disp_m,rail_0_moment_n_m");
    assert_eq!(rail.len(), 601); // 300 bays × 2 elements + 1 nodes
    let (head, sleepers) = read("static_sleepers.csv");
    assert_eq!(head, "x_m,sleeper_disp_m,pad_force_n,ballast_force_n");
    assert_eq!(sleepers.len(), 301);
    let pads: f64 = sleepers.iter().map(|r| r[2]).sum();
    let ballast: f64 = sleepers.iter().map(|r| r[3]).sum();
    assert!((pads - 1.5e5).abs() < 1e-6 * 1.5e5, "Σ pad {pads}");
    assert!(
        (ballast - 1.5e5).abs() < 1e-6 * 1.5e5,
        "Σ ballast {ballast}"
    );
    // The rail in the soft zone deflects more under half the load than over stiff ballast
    // under the full load.
    let at = |x: f64| rail.iter().find(|r| (r[0] - x).abs() < 1e-6).unwrap()[1];
    assert!(at(93.3) > at(90.0), "{} vs {}", at(93.3), at(90.0));
    let _ = std::fs::remove_dir_all(&out);
    for (args, needle) in [
        (
            vec!["static", "--load", "200:1"],
            "--load 200:1: x = 200 m is off the track",
        ),
        (
            vec!["static", "--load", "90"],
            "--load 90: expected X_M:P_N",
        ),
        (
            vec!["static", "--load", "9o:1"],
            "position \"9o\" is not a number",
        ),
    ] {
        let o = railtrack().args(&args).output().unwrap();
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

#[test]
fn receptance_writes_the_table_and_the_plot() {
    let out = temp_dir("receptance");
    let o = railtrack()
        .args(["receptance", "--out"])
        .arg(&out)
        .args([
            "--set",
            "receptance.points=50",
            "--set",
            "track.length_m=60",
        ])
        .args(["--set", "run.probe_x_m=30"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(out.join("receptance.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "frequency_hz,rail_mid_span_m_n,rail_mid_span_phase_deg,rail_over_sleeper_m_n,\
         rail_over_sleeper_phase_deg,sleeper_m_n,sleeper_phase_deg"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 50);
    assert!((rows[0][0] - 10.0).abs() < 1e-9 && (rows[49][0] - 5000.0).abs() < 1e-6);
    // Log-spaced: constant ratio between neighbours.
    let q = rows[1][0] / rows[0][0];
    assert!(rows
        .windows(2)
        .all(|w| ((w[1][0] / w[0][0]) / q - 1.0).abs() < 1e-9));
    let png = std::fs::read(out.join("receptance.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn irregularity_writes_the_rail_profile() {
    let out = temp_dir("irregularity").join("profile.csv");
    let o = railtrack()
        .args(["irregularity", "--dx-m", "0.1", "--out"])
        .arg(&out)
        .args([
            "--set",
            "irregularity.track.psd=german-low",
            "--set",
            "track.length_m=60",
        ])
        .args(["--set", "run.probe_x_m=30"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), "x_m,rail_0_m");
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 601);
    assert!((rows[600][0] - 60.0).abs() < 1e-9);
    assert!(rows.iter().any(|r| r[1].abs() > 1e-4), "a rough profile");
    let o = railtrack()
        .args(["irregularity", "--dx-m", "0"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--dx-m 0: must be in (0, 180] m"));
    let _ = std::fs::remove_dir_all(out.parent().unwrap());
}

#[test]
fn a_half_car_run_writes_every_wheel() {
    let out = temp_dir("halfcar");
    let o = railtrack()
        .args(["run", "--out"])
        .arg(&out)
        .args([
            "--set",
            "vehicle.kind=half-car",
            "--set",
            "run.start_x_m=20",
        ])
        .args([
            "--set",
            "solver.duration_s=0.01",
            "--set",
            "run.speeds_kmh=[100]",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("100kmh").join("history.csv")).unwrap();
    let head = csv.lines().next().unwrap();
    assert!(
        head.ends_with(
            "rail_moment_probe_n_m,contact_force_w0_n,contact_force_w1_n,contact_force_w2_n,\
             contact_force_w3_n"
        ),
        "{head}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(
        v["runs"][0]["max_contact_force_per_wheel_n"]
            .as_array()
            .unwrap()
            .len(),
        4
    );
    let png = std::fs::read(out.join("contact_force_wheels.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn static_on_the_3d_track_writes_the_lateral_columns_that_balance_the_lateral_load() {
    let out = temp_dir("static-3d");
    let o = railtrack()
        .args(["static", "--load", "90:1e5:0:2e4:0.01", "--out"])
        .arg(&out)
        .args(["--set", "track.model=3d"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("3-D: 20.0 kN lateral in all"), "{stdout}");
    let read = |f: &str| -> (String, Vec<Vec<f64>>) {
        let text = std::fs::read_to_string(out.join(f)).unwrap();
        let mut lines = text.lines();
        let head = lines.next().unwrap().to_string();
        let rows = lines
            .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
            .collect();
        (head, rows)
    };
    let (head, rail) = read("static_rail.csv");
    assert_eq!(
        head,
        "x_m,rail_0_disp_m,rail_0_moment_n_m,rail_0_lat_disp_m,rail_0_roll_rad"
    );
    let under = rail.iter().find(|r| (r[0] - 90.0).abs() < 1e-9).unwrap();
    assert!(under[3] > 0.0 && under[4] > 0.0, "{under:?}");
    let (head, sleepers) = read("static_sleepers.csv");
    assert_eq!(
        head,
        "x_m,sleeper_disp_m,pad_force_n,ballast_force_n,sleeper_lat_disp_m"
    );
    // The default lateral ballast stiffness, 5e7 N/m per rail seat, carries the 20 kN.
    let ground: f64 = sleepers.iter().map(|r| 5e7 * r[4]).sum();
    assert!(
        (ground - 2e4).abs() < 1e-6 * 2e4,
        "Σ lateral ballast {ground} N"
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn the_3d_track_refuses_what_it_does_not_solve_with_the_key_value_and_range() {
    for (args, needle) in [
        (
            vec!["static", "--load", "90:1e5:0:2e4"],
            "a lateral force (Y = 20000 N) or contact offset (e = 0 m) needs track.model = \"3d\" (the track is vertical)",
        ),
        (
            vec!["static", "--set", "track.model=3d", "--load", "90:1e5:0:0:0.06"],
            "contact offset e = 0.06 m must be in [-0.05, 0.05] m",
        ),
        (
            vec!["static", "--set", "track.model=3d", "--load", "90:1e5:0:2e4:x"],
            "contact offset \"x\" is not a finite number (m)",
        ),
        (
            vec!["static", "--set", "track.model=4d"],
            "track.model",
        ),
        (
            vec!["static", "--set", "track.pad.lateral_stiffness_n_m=-1"],
            "track.pad.lateral_stiffness_n_m",
        ),
    ] {
        // A command that would start serving must refuse before it does: under a timeout.
        let mut child = railtrack()
            .args(&args)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
        while child.try_wait().unwrap().is_none() {
            if std::time::Instant::now() > deadline {
                let _ = child.kill();
                panic!("{args:?} did not refuse within 60 s");
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        let o = child.wait_with_output().unwrap();
        assert!(!o.status.success(), "{args:?} succeeded");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

#[test]
fn run_on_the_3d_track_writes_the_lateral_columns() {
    let out = temp_dir("run-3d");
    let o = railtrack()
        .args(["run", "--no-plots", "--out"])
        .arg(&out)
        .args([
            "--set",
            "track.model=3d",
            "--set",
            "run.speeds_kmh=[300]",
            "--set",
            "solver.duration_s=0.01",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(out.join("300kmh").join("history.csv")).unwrap();
    let header = text.lines().next().unwrap();
    assert!(
        header.ends_with(
            "rail_moment_probe_n_m,lateral_force_n,rail_lat_disp_contact_m,\
             rail_roll_contact_rad,rail_lat_disp_probe_m,rail_lat_acc_probe_m_s2"
        ),
        "{header}"
    );
    assert_eq!(text.lines().count(), 102);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn receptance_direction_lateral_and_roll_write_the_same_columns_on_the_3d_track() {
    for direction in ["lateral", "roll"] {
        let out = temp_dir(&format!("receptance-{direction}"));
        let o = railtrack()
            .args(["receptance", "--direction", direction, "--out"])
            .arg(&out)
            .args(["--set", "track.model=3d", "--set", "receptance.points=20"])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(
            stdout.contains(&format!("receptance ({direction})")),
            "{stdout}"
        );
        let text = std::fs::read_to_string(out.join("receptance.csv")).unwrap();
        assert_eq!(
            text.lines().next().unwrap(),
            "frequency_hz,rail_mid_span_m_n,rail_mid_span_phase_deg,rail_over_sleeper_m_n,\
             rail_over_sleeper_phase_deg,sleeper_m_n,sleeper_phase_deg"
        );
        assert_eq!(text.lines().count(), 21);
        assert!(out.join("receptance.png").exists());
        let _ = std::fs::remove_dir_all(&out);
    }
    for (args, needle) in [
        (
            vec!["receptance", "--direction", "lateral"],
            "--direction lateral: the lateral receptance: that needs track.model = \"3d\"",
        ),
        (
            vec!["receptance", "--direction", "sideways"],
            "[possible values: vertical, lateral, roll]",
        ),
    ] {
        let o = railtrack().args(&args).output().unwrap();
        assert!(!o.status.success(), "{args:?} succeeded");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

#[test]
fn a_wheelset_run_names_its_creep_coefficients_and_their_source() {
    let out = temp_dir("wheelset-creep");
    let run = |extra: &[&str]| {
        let o = railtrack()
            .args(["run", "--out"])
            .arg(&out)
            .args([
                "--set",
                "track.model=\"3d\"",
                "--set",
                "track.rails=2",
                "--set",
                "vehicle.kind=\"wheelset-lateral\"",
                "--set",
                "run.speeds_kmh=[200]",
                "--set",
                "solver.duration_s=0.002",
                "--no-plots",
            ])
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let kalker = run(&[]);
    assert!(
        kalker.contains("f11 = 12.82")
            && kalker.contains("(Kalker)")
            && kalker.contains("Hertz ellipse"),
        "{kalker}"
    );
    let given = run(&["--set", "vehicle.wheelset.creep_f11_n=5e6"]);
    assert!(given.contains("f11 = 5.0000 MN (given)"), "{given}");
    let _ = std::fs::remove_dir_all(&out);
}
