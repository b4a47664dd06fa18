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

/// The poisoning of [`Poison`] for a binding that catches panics itself at its boundary (the
/// Python package: pyo3 turns a panic into a Python exception): alive during a call, it marks
/// the instance's flag when it is dropped while the call panics. Later calls see the flag and
/// fail.
#[derive(Debug)]
pub struct PoisonOnPanic(std::rc::Rc<std::cell::Cell<bool>>);

impl PoisonOnPanic {
    /// A guard of the instance whose flag is `poisoned`.
    #[must_use]
    pub fn new(poisoned: &std::rc::Rc<std::cell::Cell<bool>>) -> Self {
        Self(std::rc::Rc::clone(poisoned))
    }
}

impl Drop for PoisonOnPanic {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.0.set(true);
        }
    }
}

#[cfg(test)]
mod poison_tests {
    use super::PoisonOnPanic;
    use std::cell::Cell;
    use std::rc::Rc;

    #[test]
    fn a_guard_poisons_only_when_its_call_panics() {
        let flag = Rc::new(Cell::new(false));
        {
            let _g = PoisonOnPanic::new(&flag);
        }
        assert!(!flag.get(), "a call that returns does not poison");
        let f = Rc::clone(&flag);
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(move || {
            let _g = PoisonOnPanic::new(&f);
            panic!("inside the call");
        }));
        assert!(r.is_err());
        assert!(flag.get(), "a call that panics poisons");
    }
}
