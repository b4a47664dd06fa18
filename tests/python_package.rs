//! The Python package (`python/`, PyO3 + maturin): its pytest suite (`python/tests`) against
//! this build's command line.
//!
//! Needs the package installed (`pip install ./python`, with `numpy` and `pytest`). Without it
//! the test is skipped with a message on stderr, so `cargo test` passes on a fresh machine;
//! `.ci/run` installs it and sets `RAILTRACK_REQUIRE_PYPKG=1`, which turns the skip into a
//! failure.

use std::process::{Command, Stdio};

fn package_available() -> bool {
    Command::new("python3")
        .args(["-c", "import railtrack, pytest, numpy"])
        .stderr(Stdio::null())
        .status()
        .map(|s| s.success())
        .unwrap_or(false)
}

#[test]
fn python_package_tests_pass_against_this_build() {
    if !package_available() {
        assert!(
            std::env::var_os("RAILTRACK_REQUIRE_PYPKG").is_none(),
            "RAILTRACK_REQUIRE_PYPKG is set, but python3 cannot import railtrack, pytest and \
             numpy (pip install ./python pytest)"
        );
        eprintln!(
            "SKIPPED python_package_tests_pass_against_this_build: python3 cannot import the \
             railtrack package (pip install ./python pytest to run it)"
        );
        return;
    }
    let out = Command::new("python3")
        .args(["-m", "pytest", "-q", "-s", "-rs", "-p", "no:cacheprovider"])
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/python/tests"))
        .env("RAILTRACK_BIN", env!("CARGO_BIN_EXE_railtrack"))
        .output()
        .expect("python3 runs");
    let text = format!(
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    eprintln!("{text}");
    match out.status.code() {
        Some(0) => {}
        // pytest's "no tests collected" is a failure here: the suite must run.
        Some(5) => panic!("pytest collected no tests in python/tests"),
        c => panic!("pytest failed (exit {c:?})"),
    }
    assert!(text.contains("passed"), "{text}");
}
