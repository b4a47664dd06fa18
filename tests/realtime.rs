//! `--realtime` never changes results: `railtrack vehicle` against `railtrack serve`, both in
//! the real-time mode (memory locked, pinned, the server to the last core and the client to the
//! first, SCHED_FIFO where the host allows it; what it refuses is a warning), writes the same
//! history, byte for byte, as without it. Bad options
//! are refused by name. Unique service names; every wait bounded; servers killed on drop.

mod common;

use std::process::Command;
use std::time::Duration;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_railtrack"))
}

/// Serves instance `name` (with `realtime` flags) and runs one vehicle client against it with
/// the same flags: its history CSV.
fn cosimulate(name: &str, realtime: &[&str]) -> String {
    let mut cmd = bin();
    cmd.args(["serve", "--instance", name]).args(realtime);
    let server = common::LoggedChild::spawn(cmd);
    if !realtime.is_empty() {
        assert!(
            server
                .expect_log("real time:", Duration::from_secs(20))
                .is_some(),
            "the server states its real-time mode"
        );
    }
    let out = std::env::temp_dir().join(format!("{name}.csv"));
    let status = bin()
        .args([
            "vehicle",
            "--instance",
            name,
            "--shutdown",
            "--timeout",
            "20",
        ])
        .args(["--set", "solver.duration_s=0.05", "--out"])
        .arg(&out)
        .args(realtime)
        .status()
        .unwrap();
    assert!(status.success());
    let text = std::fs::read_to_string(&out).unwrap();
    let _ = std::fs::remove_file(&out);
    drop(server);
    text
}

#[test]
fn realtime_mode_gives_the_same_history_byte_for_byte() {
    let id = std::process::id();
    let plain = cosimulate(&format!("test-{id}-rt-plain"), &[]);
    let rt = cosimulate(
        &format!("test-{id}-rt-on"),
        &["--realtime", "--priority", "10"],
    );
    assert!(plain.lines().count() > 400);
    assert_eq!(plain, rt);
}

#[test]
fn realtime_options_are_checked_by_name() {
    for (args, want) in [
        (&["serve", "--cpu", "0"][..], "--cpu 0: needs --realtime"),
        (
            &["serve", "--realtime", "--priority", "0"],
            "--priority 0: must be in [1, 99]",
        ),
        (
            &["serve", "--realtime", "--cpu", "4096"],
            "--cpu 4096: must be one of the cores",
        ),
        (
            &["vehicle", "--out", "x.csv", "--priority", "-5"],
            "--priority -5: needs --realtime",
        ),
    ] {
        let o = bin().args(args).output().unwrap();
        assert!(!o.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(want), "{args:?}: {err}");
    }
}
