//! The foreign interfaces: the C ABI ([`capi`], `interfaces/railtrack.h`) and the FMI 3.0 /
//! 2.0 Co-Simulation FMU ([`fmi`]), thin layers over the typed track step — the C ABI and the
//! Python package through the safe [`TrackHandle`], the FMU over a
//! [`crate::track::TrackSession`].

pub mod capi;
pub mod fmi;
mod handle;

pub use handle::{HandleError, HandleErrorKind, TrackHandle, MAX_WHEELS};

/// The one panic guard of every foreign entry point (C ABI, FMI 3.0, FMI 2.0). An instance
/// whose call panicked is **poisoned**: its state may be half-updated, so every later call on
/// it fails with the first failure's message, and only freeing it is allowed.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Poison(Option<String>);

impl Poison {
    /// The first failure's message, once poisoned.
    #[must_use]
    pub fn message(&self) -> Option<&str> {
        self.0.as_deref()
    }

    /// Runs `f` unless poisoned, with panics caught: `Ok` with its result, or `Err` with the
    /// text of the failure (a panic poisons).
    ///
    /// # Errors
    /// A poisoned instance, or a panic in `f`.
    pub fn guard<T>(&mut self, f: impl FnOnce() -> T) -> Result<T, String> {
        if let Some(m) = &self.0 {
            return Err(format!(
                "the instance failed earlier and can only be freed: {m}"
            ));
        }
        catch(f).inspect_err(|m| self.0 = Some(m.clone()))
    }
}

/// Runs `f` with panics caught; `Err` holds the panic's text.
///
/// # Errors
/// A panic in `f`.
pub fn catch<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).map_err(|p| {
        let what = p
            .downcast_ref::<&str>()
            .map(|s| (*s).to_string())
            .or_else(|| p.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".to_string());
        format!("internal error (caught at the foreign boundary): {what}")
    })
}
