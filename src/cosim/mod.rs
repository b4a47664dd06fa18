//! Co-simulation over iceoryx2: the track solver as a server that an external vehicle
//! simulator drives step by step through shared memory (or, with the `zenoh` feature, over
//! zenoh from another host). This is the only module that uses iceoryx2 and zenoh.
//!
//! - [`protocol`]: the wire types (mirrored by `interfaces/railtrack_cosim.h`);
//! - [`session`]: the server's transport-independent state machine over the typed track step
//!   ([`crate::track::TrackSession`]); [`wire`]: the conversions between the two;
//! - [`transport`]: the iceoryx2 ports and the wait modes; [`link`]: the choice of transport,
//!   a server's ports and the client [`Link`] over either;
//! - see `interfaces/PROTOCOL.md` for the message sequence and coupling modes.

pub mod client;
pub mod demo;
pub(crate) mod legacy;
pub mod link;
pub mod message;
pub mod protocol;
pub mod realtime;
pub mod server;
pub mod session;
pub mod signals;
pub mod transport;
pub mod vehicle_client;
pub mod wire;
#[cfg(feature = "zenoh")]
pub mod zenoh_link;

pub use client::{Client, ClientBuilder, ClientError};
pub use link::Link;
pub use session::{Outcome, Session};
pub use transport::{TransportConfig, TransportKind, WaitMode};

/// Lowers iceoryx2's log level to errors (unless `IOX2_LOG_LEVEL` says otherwise), so that its
/// notes about default configuration do not clutter the command line.
pub fn quiet_middleware_logs() {
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
}
