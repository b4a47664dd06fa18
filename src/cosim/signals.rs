//! Whether the transports handle SIGINT and SIGTERM. Off by default, so that a host that embeds
//! the library (a C program, Python, an FMU master) keeps its own handlers; the `railtrack`
//! binary turns it on at start, and then Ctrl-C or SIGTERM ends a server's or client's waits as
//! a termination request.

use std::sync::atomic::{AtomicBool, Ordering};

static ON: AtomicBool = AtomicBool::new(false);

/// Lets the transports opened after this call install handlers for SIGINT and SIGTERM that end
/// their waits (iceoryx2's termination-request handling; the zenoh transport's own handler).
/// What the `railtrack` binary does at start; a library user's host keeps its handlers unless
/// it calls this.
pub fn handle_termination_signals() {
    ON.store(true, Ordering::SeqCst);
}

/// Whether [`handle_termination_signals`] was called.
#[must_use]
pub fn termination_signals() -> bool {
    ON.load(Ordering::SeqCst)
}
