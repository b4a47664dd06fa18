//! Only the `railtrack` binary handles SIGINT and SIGTERM: a host that embeds the library keeps
//! its own handlers when it opens a transport (here the client ports of the iceoryx2
//! transport, as the C library, Python and the FMU open them).

use std::time::Duration;

use railtrack::cosim::transport::{ClientLink, WaitMode};

extern "C" fn host_handler(_: libc::c_int) {}

fn handler_of(sig: libc::c_int) -> libc::sighandler_t {
    // SAFETY: a zeroed sigaction is valid to be written; a null new action only reads.
    unsafe {
        let mut old: libc::sigaction = std::mem::zeroed();
        libc::sigaction(sig, std::ptr::null(), &mut old);
        old.sa_sigaction
    }
}

#[test]
fn opening_a_transport_keeps_the_hosts_signal_handlers() {
    let mine = host_handler as extern "C" fn(libc::c_int) as libc::sighandler_t;
    // SAFETY: the handler does nothing (async-signal-safe).
    unsafe {
        libc::signal(libc::SIGINT, mine);
        libc::signal(libc::SIGTERM, mine);
    }
    assert!(!railtrack::cosim::signals::termination_signals());
    let name = format!("test-{}-signals", std::process::id());
    let mut link = ClientLink::open(&name, WaitMode::Block, Duration::from_millis(200)).unwrap();
    // A request that no server answers: the client waits, blocking, until its timeout.
    let mut req = railtrack::cosim::protocol::Request::default();
    req.header.kind = railtrack::cosim::protocol::kind::PING;
    assert!(link.round_trip(&req).is_err());
    assert_eq!(handler_of(libc::SIGINT), mine, "SIGINT replaced");
    assert_eq!(handler_of(libc::SIGTERM), mine, "SIGTERM replaced");
    drop(link);
}
