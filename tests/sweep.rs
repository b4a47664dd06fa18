//! `railtrack sweep`: study files, case expansion, statistics against closed forms, bit
//! equality of every case with `railtrack run`, and resume after the study is killed.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use railtrack::study::{
    run_study, statistics, stats::percentile, QuantityStats, RunOptions, Study, SEED_KEY,
};

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_railtrack")
}

/// `railtrack sweep FILE --out OUT` with `extra` arguments.
fn sweep(file: &Path, out: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new(bin());
    c.arg("sweep").arg(file).arg("--out").arg(out).args(extra);
    c
}

fn tmp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("railtrack-sweep-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn study(text: &str) -> Result<Study, String> {
    Study::from_toml(text, "study.toml", Path::new("."), &[]).map_err(|e| e.to_string())
}

/// A study of rough-rail cases (German low-disturbance spectrum) at 200 and 300 km/h, seeds
/// 1 to `seeds`, `duration_s` of travel each.
fn rough_study(duration_s: f64, seeds: u32) -> String {
    format!(
        r#"
[set]
"solver.duration_s" = {duration_s:?}
"irregularity.track.psd" = "german-low"
[[axis]]
key = "run.speeds_kmh"
values = [200, 300]
[[axis]]
key = "irregularity.track.seed"
range = {{ from = 1, to = {seeds} }}
"#
    )
}

/// Six short cases: 50 ms of travel each.
fn short() -> String {
    rough_study(0.05, 3)
}

#[test]
fn percentiles_and_moments_match_their_definitions() {
    // numpy.percentile([1..10], q) (linear, definition 7): 5.5, 9.55, 9.91, 9.9865.
    let v: Vec<f64> = (1..=10).map(f64::from).collect();
    assert_eq!(percentile(&v, 0.5), 5.5);
    assert!((percentile(&v, 0.95) - 9.55).abs() < 1e-12);
    assert!((percentile(&v, 0.99) - 9.91).abs() < 1e-12);
    assert!((percentile(&v, 0.9985) - 9.9865).abs() < 1e-12);
    assert_eq!(percentile(&v, 0.0), 1.0);
    assert_eq!(percentile(&v, 1.0), 10.0);
    // Mean 5 and sample variance 32/7 of the textbook set.
    let s = QuantityStats::of(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]);
    assert_eq!(s.mean, 5.0);
    assert!((s.std - (32.0_f64 / 7.0).sqrt()).abs() < 1e-14);
    assert_eq!((s.min, s.max), (2.0, 9.0));
    // One value: no spread.
    let one = QuantityStats::of(&[3.0]);
    assert!(one.std.is_nan());
    assert_eq!((one.p50, one.p99_85), (3.0, 3.0));
}

#[test]
fn grid_zip_and_implicit_speeds_expand_in_order() {
    let s = study(&short()).unwrap();
    assert_eq!(s.n_cases(), 6);
    let d: Vec<String> = s.cases().iter().map(|c| s.describe(c)).collect();
    assert_eq!(d[0], "run.speeds_kmh = 200, irregularity.track.seed = 1");
    assert_eq!(d[2], "run.speeds_kmh = 200, irregularity.track.seed = 3");
    assert_eq!(d[3], "run.speeds_kmh = 300, irregularity.track.seed = 1");
    let zip = study(
        r#"mode = "zip"
[[axis]]
key = "run.speeds_kmh"
values = [200, 250]
[[axis]]
key = "track.pad.stiffness_n_m"
values = [1.0e8, 3.0e8]"#,
    )
    .unwrap();
    assert_eq!(zip.n_cases(), 2);
    assert_eq!(
        zip.describe(&zip.case(1)),
        "run.speeds_kmh = 250, track.pad.stiffness_n_m = 300000000"
    );
    // No speed axis: the base scenario's three speeds cross the other axes, innermost.
    let imp =
        study("[[axis]]\nkey = \"track.ballast.stiffness_n_m\"\nvalues = [5e7, 9e7]").unwrap();
    assert_eq!(imp.n_cases(), 6);
    assert_eq!(
        imp.describe(&imp.case(4)),
        "track.ballast.stiffness_n_m = 90000000, run.speeds_kmh = 250"
    );
    let sc = imp.scenario(&imp.case(4)).unwrap();
    assert_eq!(sc.run.speeds_kmh, vec![250.0]);
    assert_eq!(sc.track.ballast.stiffness_n_m, 9e7);
    // Float ranges include `to` and step from `from`.
    let r = study(
        "[[axis]]\nkey = \"run.speeds_kmh\"\nrange = { from = 200.0, to = 300.0, step = 25.0 }",
    )
    .unwrap();
    assert_eq!(r.n_cases(), 5);
}

#[test]
fn bad_study_files_name_the_key_and_what_is_allowed() {
    let cases = [
        ("speed = 3", "unknown key `speed`"),
        ("mode = \"cross\"", "mode = \"cross\": must be \"grid\" or \"zip\""),
        ("keep_histories = 1", "keep_histories = 1: must be true or false"),
        ("[[axis]]\nvalues = [1]", "axis[0] has no key"),
        ("[[axis]]\nkey = \"run.speeds_kmh\"", "neither values nor range"),
        (
            "[[axis]]\nkey = \"run.speeds_kmh\"\nvalues = [200]\nrange = { from = 1, to = 2 }",
            "both values and range",
        ),
        ("[[axis]]\nkey = \"irregularity.track.seed\"\nrange = { from = 1, to = 5, step = 0 }", "step = 0: must be > 0"),
        ("[[axis]]\nkey = \"irregularity.track.seed\"\nrange = { from = 5, to = 1 }", "to = 1: must be ≥ from = 5"),
        ("[[axis]]\nkey = \"run.speeds_kmh\"\nvalues = []", "must be a non-empty array"),
        (
            "[[axis]]\nkey = \"run.speeds_kmh\"\nvalues = [200]\n[[axis]]\nkey = \"run.speeds_kmh\"\nvalues = [300]",
            "is also axis[0]",
        ),
        (
            "mode = \"zip\"\n[[axis]]\nkey = \"run.speeds_kmh\"\nvalues = [200, 300]\n[[axis]]\nkey = \"irregularity.track.seed\"\nvalues = [1]",
            "has 1 values and axis[0] (run.speeds_kmh) has 2",
        ),
        // A value the scenario refuses: the case, its axis values and the scenario's message.
        ("[[axis]]\nkey = \"track.pad.stiffness_n_m\"\nvalues = [2e8, -1.0]", "case 3 (track.pad.stiffness_n_m = -1, run.speeds_kmh = 200): track.pad.stiffness_n_m = -1: must be"),
        ("[[axis]]\nkey = \"track.pad.stiffnes_n_m\"\nvalues = [2e8]", "stiffnes_n_m"),
        ("[[axis]]\nkey = \"run.speeds_kmh\"\nvalues = [[200, 300]]", "each case runs one speed"),
    ];
    for (text, want) in cases {
        let e = study(text).expect_err(text);
        assert!(e.contains(want), "{text}\n→ {e}\nwanted: {want}");
    }
    let e = Study::from_toml(
        &short(),
        "s.toml",
        Path::new("."),
        &["run.speeds_kmh=[250]".into()],
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("--set run.speeds_kmh=[250]") && e.contains("is an axis"),
        "{e}"
    );
}

fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let head = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (head, rows)
}

fn col(head: &[String], name: &str) -> usize {
    head.iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name}"))
}

#[test]
fn every_case_equals_railtrack_run_bit_for_bit() {
    let dir = tmp_dir("bits");
    let file = dir.join("study.toml");
    std::fs::write(&file, format!("keep_histories = true\n{}", short())).unwrap();
    let out = dir.join("out");
    let st = sweep(&file, &out, &["--workers", "2", "--quiet"])
        .status()
        .unwrap();
    assert!(st.success());
    let (head, rows) = read_csv(&out.join("cases.csv"));
    assert_eq!(rows.len(), 6);
    // Case 4: 300 km/h, seed 2, run as a user would run it by hand.
    let run_dir = dir.join("run");
    let st = Command::new(bin())
        .args(["run", "--out", run_dir.to_str().unwrap(), "--no-plots"])
        .args([
            "--set",
            "solver.duration_s=0.05",
            "--set",
            "irregularity.track.psd=\"german-low\"",
        ])
        .args([
            "--set",
            "run.speeds_kmh=[300]",
            "--set",
            "irregularity.track.seed=2",
        ])
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(st.success());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run_dir.join("summary.json")).unwrap())
            .unwrap();
    let s = &summary["runs"][0];
    let row = &rows[4];
    assert_eq!(row[col(&head, "run.speeds_kmh")], "300");
    assert_eq!(row[col(&head, SEED_KEY)], "2");
    for q in railtrack::study::SUMMARY_QUANTITIES {
        let v: f64 = row[col(&head, q)].parse().unwrap();
        assert_eq!(v.to_bits(), s[q].as_f64().unwrap().to_bits(), "{q}");
    }
    assert_eq!(row[col(&head, "steps")], s["steps"].to_string());
    // Every summary.json quantity has its column, under its name.
    for (k, v) in s.as_object().unwrap() {
        match v.get(0).and_then(|e| e.as_object()) {
            // An array of records (`rails`): a column per field of each.
            Some(fields) => {
                for f in fields.keys().filter(|f| *f != "rail") {
                    let name = format!("{k}[0].{f}");
                    assert!(head.contains(&name), "cases.csv lacks {name}");
                    let got: f64 = row[col(&head, &name)].parse().unwrap();
                    assert_eq!(got.to_bits(), v[0][f].as_f64().unwrap().to_bits(), "{name}");
                }
            }
            None => {
                let name = if v.is_array() {
                    format!("{k}[0]")
                } else {
                    k.clone()
                };
                assert!(head.contains(&name), "cases.csv lacks {name}");
            }
        }
    }
    let a = std::fs::read(out.join("cases/case-000004/history.csv")).unwrap();
    let b = std::fs::read(run_dir.join("300kmh/history.csv")).unwrap();
    assert!(a == b, "history.csv of case 4 differs from railtrack run's");
    // The seeds differ, so the groups have spread; statistics.json has one group per speed.
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("statistics.json")).unwrap())
            .unwrap();
    let g = j["groups"].as_array().unwrap();
    assert_eq!(g.len(), 2);
    assert_eq!(g[1]["axes"]["run.speeds_kmh"], 300.0);
    assert_eq!(g[1]["n"], 3);
    let forces: Vec<f64> = rows[3..6]
        .iter()
        .map(|r| r[col(&head, "max_contact_force_n")].parse().unwrap())
        .collect();
    let want = QuantityStats::of(&forces);
    let got = &g[1]["max_contact_force_n"];
    assert_eq!(got["max"].as_f64().unwrap(), want.max);
    assert_eq!(got["p50"].as_f64().unwrap(), want.p50);
    assert!(want.std > 0.0);
    assert!(out.join("exceedance_contact_force.png").exists());
    assert!(out.join("max_contact_force_vs_speed.png").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_killed_study_resumes_with_exactly_the_missing_cases() {
    let dir = tmp_dir("resume");
    let file = dir.join("study.toml");
    // Sixteen cases of 0.3 s of travel each, on one worker.
    std::fs::write(&file, rough_study(0.3, 8)).unwrap();
    let out = dir.join("out");
    let cases = out.join("cases");
    let mut child = sweep(&file, &out, &["--workers", "1", "--quiet", "--no-plots"])
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let count = |d: &Path| {
        std::fs::read_dir(d).map_or(0, |e| {
            e.flatten()
                .filter(|f| f.file_name().to_string_lossy().starts_with("case-"))
                .count()
        })
    };
    let t0 = Instant::now();
    while count(&cases) < 3 && t0.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().unwrap(); // SIGKILL
    let _ = child.wait();
    let partial = count(&cases);
    assert!(
        (3..16).contains(&partial),
        "{partial} cases before the kill"
    );
    // Without --resume the directory is refused.
    let o = sweep(&file, &out, &["--quiet"]).output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--resume"));
    let o = sweep(
        &file,
        &out,
        &["--workers", "2", "--resume", "--quiet", "--no-plots"],
    )
    .output()
    .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains(&format!("{} case(s) run", 16 - partial)),
        "{text}"
    );
    // The same study uninterrupted, in-process.
    let s = Study::load(&file, &[]).unwrap();
    let fresh = dir.join("fresh");
    let r = run_study(
        &s,
        &fresh,
        &RunOptions {
            workers: 2,
            resume: false,
        },
        &mut |_, _| {},
    )
    .unwrap();
    assert_eq!((r.ran, r.failures.len()), (16, 0));
    let (h1, a) = read_csv(&out.join("cases.csv"));
    let (h2, b) = read_csv(&fresh.join("cases.csv"));
    assert_eq!(h1, h2);
    let wall = col(&h1, "wall_time_s");
    let ids: Vec<&str> = a.iter().map(|r| r[0].as_str()).collect();
    let want: Vec<String> = (0..16).map(|i| i.to_string()).collect();
    assert_eq!(ids, want, "every case exactly once, in order");
    for (x, y) in a.iter().zip(&b) {
        for (k, (u, v)) in x.iter().zip(y).enumerate() {
            if k != wall {
                assert_eq!(u, v, "{}", h1[k]);
            }
        }
    }
    // Statistics over the eight seeds of each speed.
    let recs: Vec<_> = r.records.iter().collect();
    let st = statistics(&s, &recs);
    assert_eq!(st.groups.len(), 2);
    assert!(st.groups.iter().all(|g| g.case_ids.len() == 8));
    // No temporary file is left.
    let leftovers = std::fs::read_dir(&cases)
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .count();
    assert_eq!(leftovers, 0);
    let _ = std::fs::remove_dir_all(&dir);
}
