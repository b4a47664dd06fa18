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

/// A program on the PATH, if there is one.
fn on_path(name: &str) -> Option<std::path::PathBuf> {
    std::env::var_os("PATH").and_then(|p| {
        std::env::split_paths(&p)
            .map(|d| d.join(name))
            .find(|f| f.is_file())
    })
}

#[test]
fn refused_privileges_give_a_warning_and_the_server_serves_on() {
    // The server without CAP_SYS_NICE and CAP_IPC_LOCK (dropped from the bounding set before
    // exec), with RLIMIT_RTPRIO 0 and 64 KiB of RLIMIT_MEMLOCK: mlockall and SCHED_FIFO are
    // refused, as for an unprivileged user.
    let (Some(setpriv), Some(prlimit)) = (on_path("setpriv"), on_path("prlimit")) else {
        eprintln!(
            "SKIPPED: refused privileges: setpriv and prlimit (util-linux) are not on the PATH"
        );
        return;
    };
    let name = format!("test-{}-rt-refused", std::process::id());
    let mut cmd = Command::new(prlimit);
    cmd.args(["--rtprio=0", "--memlock=65536"])
        .arg(setpriv)
        .args([
            "--bounding-set",
            "-sys_nice,-ipc_lock",
            "--inh-caps",
            "-sys_nice,-ipc_lock",
        ])
        .arg(env!("CARGO_BIN_EXE_railtrack"))
        .args(["serve", "--instance", &name, "--realtime"]);
    let server = common::LoggedChild::spawn(cmd);
    for want in [
        "warning: --realtime: memory not locked: mlockall",
        "warning: --realtime: not under SCHED_FIFO: sched_setscheduler",
    ] {
        assert!(
            server.expect_log(want, Duration::from_secs(20)).is_some(),
            "no warning {want:?}"
        );
    }
    // It serves on: a vehicle runs against it.
    let out = std::env::temp_dir().join(format!("{name}.csv"));
    let status = bin()
        .args([
            "vehicle",
            "--instance",
            &name,
            "--shutdown",
            "--timeout",
            "20",
        ])
        .args(["--set", "solver.duration_s=0.01", "--out"])
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    let _ = std::fs::remove_file(&out);
}
