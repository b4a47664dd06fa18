//! Co-simulation over iceoryx2: the track solver as a server that an external vehicle
//! simulator drives step by step through shared memory. This is the only module that uses
//! iceoryx2.
//!
//! - [`protocol`]: the wire types (mirrored by `interfaces/railtrack_cosim.h`);
//! - [`session`]: the server's transport-independent state machine;
//! - see `interfaces/PROTOCOL.md` for the message sequence and coupling modes.

pub mod protocol;
pub mod session;
pub mod vehicle_client;

pub use session::{Outcome, Session};
