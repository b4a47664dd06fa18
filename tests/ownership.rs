//! A live session belongs to its client: another client's handshake is refused with BUSY
//! (naming the instance and what to do), its other requests with NOT_OWNER, and neither changes
//! anything; the owner's RELEASE or death frees the session. Over iceoryx2, a second
//! `railtrack vehicle` against a busy server fails at once with that message, the owner's
//! session goes on, and after a RELEASE the next client is accepted.

mod common;

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::typed;
use railtrack::cosim::protocol::{coupling, kind, status, Request, Response};
use railtrack::cosim::Session;

const A: u128 = 0xA;
const B: u128 = 0xB;

fn handshake() -> Request {
    let mut r = Request::default();
    r.header.kind = kind::HANDSHAKE;
    r.dt_s = 1e-4;
    r.n_wheels = 1;
    r.coupling = coupling::FORCE;
    r.wheels[0].x_end_m = 15.0;
    r.wheels[0].static_load_n = 8e4;
    r.wheels[0].radius_m = 0.46;
    r
}

fn step(k: i64) -> Request {
    let mut r = Request::default();
    r.header.kind = kind::STEP;
    r.header.step_index = k;
    r.header.time_s = k as f64 * 1e-4;
    r.n_wheels = 1;
    r.wheels[0].x_m = 15.0;
    r.wheels[0].x_end_m = 15.0;
    r.wheels[0].force_n = 8e4;
    r
}

fn kind_only(k: u32) -> Request {
    let mut r = Request::default();
    r.header.kind = k;
    r
}

#[test]
fn a_session_belongs_to_the_client_that_opened_it() {
    let s = typed(|s| {
        s.track.length_m = 30.0;
        s.run.probe_x_m = 15.0;
    });
    let mut sess = Session::new(&s, 0).unwrap();
    sess.set_instance_name("line7");
    let mut out = Response::default();
    sess.handle_from(A, &handshake(), &mut out);
    assert_eq!(out.header.status, status::OK);
    for k in 0..3 {
        sess.handle_from(A, &step(k), &mut out);
        assert_eq!(out.header.status, status::OK);
    }
    let (state, at) = (sess.track_state().clone(), sess.step_index());
    // Another client: BUSY for its handshake, NOT_OWNER for the rest, PING answered.
    sess.handle_from(B, &handshake(), &mut out);
    assert_eq!(out.header.status, status::BUSY);
    let m = out.message_str();
    assert!(
        m.contains("\"line7\" is busy") && m.contains("--instance") && m.contains("retry once"),
        "{m}"
    );
    for r in [
        step(3),
        kind_only(kind::RESET),
        kind_only(kind::SHUTDOWN),
        kind_only(kind::RELEASE),
    ] {
        let o = sess.handle_from(B, &r, &mut out);
        assert_eq!(
            out.header.status,
            status::NOT_OWNER,
            "kind {}",
            r.header.kind
        );
        assert_eq!(o, railtrack::cosim::Outcome::Continue);
    }
    sess.handle_from(B, &kind_only(kind::PING), &mut out);
    assert_eq!(out.header.status, status::OK);
    assert_eq!(sess.track_state(), state);
    assert_eq!(sess.step_index(), at);
    assert_eq!(sess.owner(), Some(A));
    // The owner goes on, then releases; now B may open a session, and A is the foreign one.
    sess.handle_from(A, &step(3), &mut out);
    assert_eq!(out.header.status, status::OK);
    sess.handle_from(A, &kind_only(kind::RELEASE), &mut out);
    assert_eq!(out.header.status, status::OK);
    assert!(!sess.is_connected());
    sess.handle_from(B, &handshake(), &mut out);
    assert_eq!(out.header.status, status::OK);
    sess.handle_from(A, &step(0), &mut out);
    assert_eq!(out.header.status, status::NOT_OWNER);
    // The owner's death (the server's liveness check) frees it too.
    sess.disconnect();
    sess.handle_from(A, &handshake(), &mut out);
    assert_eq!(out.header.status, status::OK);
}

fn wait(child: &mut Child, limit: Duration) -> std::process::Output {
    let start = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            panic!("process did not finish within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut out = std::process::Output {
        status: child.wait().unwrap(),
        stdout: Vec::new(),
        stderr: Vec::new(),
    };
    if let Some(mut e) = child.stderr.take() {
        use std::io::Read as _;
        let _ = e.read_to_end(&mut out.stderr);
    }
    out
}

/// Kills the process when dropped (a failing test must not leave a busy-polling server behind).
struct Kill(Child);

impl Drop for Kill {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn over_iceoryx2_a_second_client_is_refused_until_the_owner_releases() {
    use railtrack::cosim::transport::{ClientLink, WaitMode};
    let exe = env!("CARGO_BIN_EXE_railtrack");
    let instance = format!("own-{}", std::process::id());
    let dir = std::env::temp_dir().join(format!("railtrack-own-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut server = Kill(
        Command::new(exe)
            .args(["serve", "--quiet", "--instance", &instance])
            .spawn()
            .unwrap(),
    );
    // This test process is the owner: it opens a session on the embedded scenario's track.
    let mut owner = ClientLink::open(&instance, WaitMode::Busy, Duration::from_secs(10)).unwrap();
    owner.wait_for_server(Duration::from_secs(20)).unwrap();
    let mut h = handshake();
    h.wheels[0].x_end_m = 90.0;
    assert_eq!(owner.round_trip(&h).unwrap().header.status, status::OK);
    let mut st = step(0);
    st.wheels[0].x_m = 90.0;
    st.wheels[0].x_end_m = 90.0;
    assert_eq!(owner.round_trip(&st).unwrap().header.status, status::OK);
    let vehicle = |out: &str| {
        Command::new(exe)
            .args(["vehicle", "--instance", &instance, "--out"])
            .arg(dir.join(out))
            .args(["--set", "solver.duration_s=0.01", "--shutdown"])
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    // A second client: refused at once with the reason, not a timeout.
    let mut second = Kill(vehicle("second.csv"));
    let o = wait(&mut second.0, Duration::from_secs(60));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("status 11") && err.contains("is busy") && err.contains(&instance),
        "{err}"
    );
    // The owner's session is untouched: it goes on at step 1.
    st.header.step_index = 1;
    st.header.time_s = 1e-4;
    let r = owner.round_trip(&st).unwrap();
    assert_eq!(r.header.status, status::OK, "{}", r.message_str());
    // Released, the instance takes the next client (which then shuts the server down).
    assert_eq!(
        owner
            .round_trip(&kind_only(kind::RELEASE))
            .unwrap()
            .header
            .status,
        status::OK
    );
    let mut third = Kill(vehicle("third.csv"));
    let o = wait(&mut third.0, Duration::from_secs(60));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let _ = wait(&mut server.0, Duration::from_secs(20));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn each_client_gets_its_own_answers_while_another_runs_at_full_rate() {
    // Protocol 2 answers every client on its own services: a second client pinging while the
    // owner steps at full rate gets every answer (with a broadcast response service and a
    // 4-deep buffer it could lose one and time out).
    use railtrack::cosim::transport::{ClientLink, WaitMode};
    let exe = env!("CARGO_BIN_EXE_railtrack");
    let instance = format!("own2-{}", std::process::id());
    let _server = Kill(
        Command::new(exe)
            .args(["serve", "--quiet", "--instance", &instance])
            .spawn()
            .unwrap(),
    );
    let started = std::sync::Barrier::new(2);
    let pinged = std::sync::atomic::AtomicBool::new(false);
    std::thread::scope(|s| {
        let owner = s.spawn(|| {
            let mut link =
                ClientLink::open(&instance, WaitMode::Busy, Duration::from_secs(10)).unwrap();
            link.wait_for_server(Duration::from_secs(20)).unwrap();
            let mut h = handshake();
            h.wheels[0].x_end_m = 90.0;
            assert_eq!(link.round_trip(&h).unwrap().header.status, status::OK);
            started.wait();
            let mut st = step(0);
            st.wheels[0].x_m = 90.0;
            st.wheels[0].x_end_m = 90.0;
            st.header.flags = railtrack::cosim::protocol::flags::TENTATIVE;
            // At least 20 000 steps, and on until the other client has all its answers: a
            // shutdown before that would leave its last ping unanswered.
            let mut k = 0;
            while k < 20_000 || !pinged.load(std::sync::atomic::Ordering::Acquire) {
                let r = link.round_trip(&st).unwrap();
                assert_eq!(r.header.status, status::OK);
                assert_eq!(r.n_wheels, 1, "an answer of the other client");
                k += 1;
            }
            link.round_trip(&kind_only(kind::SHUTDOWN)).unwrap();
        });
        let other = s.spawn(|| {
            // Done, however this thread ends: the owner then stops stepping.
            struct Done<'a>(&'a std::sync::atomic::AtomicBool);
            impl Drop for Done<'_> {
                fn drop(&mut self) {
                    self.0.store(true, std::sync::atomic::Ordering::Release);
                }
            }
            let _done = Done(&pinged);
            let mut link =
                ClientLink::open(&instance, WaitMode::Busy, Duration::from_secs(2)).unwrap();
            link.wait_for_server(Duration::from_secs(20)).unwrap();
            started.wait();
            for k in 0..3_000 {
                let r = link
                    .round_trip(&kind_only(kind::PING))
                    .unwrap_or_else(|e| panic!("ping {k}: {e}"));
                assert_eq!(r.header.status, status::OK);
                assert_eq!(r.header.kind, kind::PING, "an answer of the owner");
            }
        });
        other.join().unwrap();
        owner.join().unwrap();
    });
}
