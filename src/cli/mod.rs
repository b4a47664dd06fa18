//! The subcommands of the `railtrack` binary: their arguments (clap) and what each does, over
//! the library.

pub mod analysis;
pub mod bench;
pub mod cosim;
pub mod fmu;
pub mod settle;
pub mod sweep;

/// `--workers`: the threads of a sweep or a settlement (default: the number of cores).
///
/// # Errors
/// 0 or more than 1024.
pub fn workers(n: Option<usize>) -> Result<usize, String> {
    match n {
        Some(0) => Err("--workers 0: must be ≥ 1".into()),
        Some(n) if n > 1024 => Err(format!("--workers {n}: must be ≤ 1024")),
        Some(n) => Ok(n),
        None => Ok(std::thread::available_parallelism().map_or(1, std::num::NonZero::get)),
    }
}
