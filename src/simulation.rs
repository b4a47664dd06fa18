//! The in-process run under its former module name: everything here is [`crate::sim`].

pub use crate::sim::*;
