//! Track settlement over many passes, closed loop (`railtrack settle`): the dynamics drive the
//! ballast, the ballast reshapes the track that the next trains see.
//!
//! [`file`](mod@file) reads the settle file, [`law`] holds the settlement laws, [`engine`] runs the
//! cycles, [`output`] writes their files and [`state`] is what carries from cycle to cycle.

pub mod engine;
pub mod file;
pub mod law;
pub mod output;
#[cfg(feature = "plots")]
pub mod plot;
pub mod state;
