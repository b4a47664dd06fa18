//! The subcommands of the `railtrack` binary: their arguments (clap) and what each does, over
//! the library.

pub mod analysis;
pub mod bench;
pub mod cosim;
pub mod fmu;
pub mod settle;
pub mod sweep;
