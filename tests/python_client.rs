//! The Python client of `examples/python/` (official `iceoryx2` package, ctypes mirrors of the C
//! header) produces the same contact forces as the Rust client against the same server: within
//! 1e-9 of the peak (observed ≈ 5e-12: the same formulas in another language's rounding).
//!
//! Needs `python3` with `iceoryx2==0.10.0`. Without it the test is skipped with a message on
//! stderr, so `cargo test` passes on a fresh machine; `.ci/run` installs the package and sets
//! `RAILTRACK_REQUIRE_PYTHON=1`, which turns the skip into a failure.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn python_available() -> bool {
    Command::new("python3")
        .args(["-c", "import iceoryx2"])
        .stderr(Stdio::null())
        .status()
        .map(|s| s.success())
        .unwrap_or(false)
}

fn wait_with_timeout(child: &mut std::process::Child, limit: Duration) -> std::process::ExitStatus {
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

fn forces(path: &std::path::Path) -> Vec<(f64, f64)> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            (v[0], v[2])
        })
        .collect()
}

#[test]
fn python_client_matches_the_rust_client() {
    if !python_available() {
        assert!(
            std::env::var_os("RAILTRACK_REQUIRE_PYTHON").is_none(),
            "RAILTRACK_REQUIRE_PYTHON is set, but python3 cannot import iceoryx2 \
             (pip install iceoryx2==0.10.0)"
        );
        eprintln!(
            "SKIPPED python_client_matches_the_rust_client: python3 cannot import iceoryx2 \
             (pip install iceoryx2==0.10.0 to run it)"
        );
        return;
    }
    let exe = env!("CARGO_BIN_EXE_railtrack");
    let dir = std::env::temp_dir().join(format!("railtrack-py-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let sets = [
        "--set",
        "solver.duration_s=0.1",
        "--set",
        "run.start_x_m=86",
        "--set",
        "contact.model=hertz",
    ];
    let shown = Command::new(exe)
        .args(["scenario", "show"])
        .args(sets)
        .output()
        .unwrap();
    assert!(shown.status.success());
    let scenario = dir.join("scenario.toml");
    std::fs::write(&scenario, &shown.stdout).unwrap();
    let mut results = Vec::new();
    for (who, name) in [("python", "py"), ("rust", "rs")] {
        let instance = format!("test-{}-{name}", std::process::id());
        let mut server = Command::new(exe)
            .args(["serve", "--quiet", "--instance", &instance])
            .args(sets)
            .spawn()
            .unwrap();
        let out = dir.join(format!("{name}.csv"));
        let mut client = if who == "python" {
            Command::new("python3")
                .arg(concat!(
                    env!("CARGO_MANIFEST_DIR"),
                    "/examples/python/vehicle_2dof.py"
                ))
                .args(["--instance", &instance, "--shutdown", "--scenario"])
                .arg(&scenario)
                .arg("--out")
                .arg(&out)
                .spawn()
                .unwrap()
        } else {
            Command::new(exe)
                .args(["vehicle", "--instance", &instance, "--shutdown"])
                .args(sets)
                .arg("--out")
                .arg(&out)
                .spawn()
                .unwrap()
        };
        let status = wait_with_timeout(&mut client, Duration::from_secs(60));
        let _ = server.kill();
        let _ = server.wait();
        assert!(status.success(), "{who} client failed");
        results.push(forces(&out));
    }
    let (py, rs) = (&results[0], &results[1]);
    assert_eq!(py.len(), rs.len());
    assert_eq!(py.len(), 1001);
    let qmax = rs.iter().map(|r| r.1).fold(0.0, f64::max);
    for (a, b) in py.iter().zip(rs) {
        assert!(
            (a.0 - b.0).abs() < 1e-12,
            "time stamps differ: {} vs {}",
            a.0,
            b.0
        );
        assert!(
            (a.1 - b.1).abs() <= 1e-9 * qmax,
            "t {}: python {} vs rust {}",
            a.0,
            a.1,
            b.1
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
