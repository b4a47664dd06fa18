//! Steps run in the default floating-point environment; the opt-in flush-to-zero mode
//! (`RAILTRACK_FTZ=1`) gives the same histories to rounding level. Subnormals do arise on a
//! long track (the two modes differ in the last bits), so the comparison is not empty.

use std::process::Command;

fn history(ftz: &str, dir: &std::path::Path) -> Vec<Vec<f64>> {
    let out = dir.join(format!("ftz{ftz}"));
    let status = Command::new(env!("CARGO_BIN_EXE_railtrack"))
        .args(["run", "--no-plots", "--out"])
        .arg(&out)
        .args([
            "--set",
            "track.length_m=2000",
            "--set",
            "run.start_x_m=1000",
            "--set",
            "run.probe_x_m=1010",
            "--set",
            "solver.duration_s=0.15",
            "--set",
            "run.speeds_kmh=[300]",
        ])
        .env("RAILTRACK_FTZ", ftz)
        .output()
        .expect("railtrack run");
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    std::fs::read_to_string(out.join("300kmh/history.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect()
}

#[test]
fn flush_to_zero_changes_the_histories_at_rounding_level_only() {
    let dir = std::env::temp_dir().join(format!("railtrack-ftz-{}", std::process::id()));
    let a = history("0", &dir);
    let b = history("1", &dir);
    assert_eq!(a.len(), b.len());
    let columns = a[0].len();
    let mut differs = false;
    for c in 0..columns {
        let peak = a.iter().map(|r| r[c].abs()).fold(0.0, f64::max);
        let worst = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x[c] - y[c]).abs())
            .fold(0.0, f64::max);
        differs |= worst > 0.0;
        // 1e-10 of the column's peak: rounding-level differences grow through the flat's
        // impacts with loss of contact (observed 1.2e-12 for the contact force), and stay far
        // below any physical change (a change of the model moves these columns by > 1e-6).
        assert!(
            worst <= 1e-10 * peak.max(f64::MIN_POSITIVE),
            "column {c}: {worst} vs peak {peak}"
        );
    }
    assert!(
        differs,
        "no subnormal arose: the two modes gave the same bits"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
