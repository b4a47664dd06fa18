//! The track as a linear system in time: the factorized effective stiffness and the
//! contact-ready step ([`track`]); the integrator and band-matrix modules are re-exported under
//! their former paths.

pub mod track;

/// The integrators, under their former path (now [`crate::integrate`]).
pub use crate::integrate as integrator;
/// The band matrices, under their former path (now [`crate::linalg::banded`]).
pub use crate::linalg::banded;
/// The complex band LU, under its former path (now [`crate::linalg::complex_band`]).
pub use crate::linalg::complex_band;
/// The hot loops, under their former path (now [`crate::linalg::kernels`]).
pub use crate::linalg::kernels;

pub use integrator::{Hht, Integrator, Newmark, StepCoefficients, WilsonTheta};
pub use track::{TrackError, TrackState, TrackStepper, TrackSystem};

use crate::model::{IntegratorKind, Solver, DEFAULT_HHT_ALPHA};

/// The integrator of `kind` (Wilson-θ with `theta`; HHT with the default α).
#[must_use]
pub fn integrator_for(kind: IntegratorKind, theta: f64) -> Box<dyn Integrator> {
    match kind {
        IntegratorKind::WilsonTheta => Box::new(WilsonTheta { theta }),
        IntegratorKind::Newmark => Box::new(Newmark::average_acceleration()),
        IntegratorKind::Hht => Box::new(Hht {
            alpha: DEFAULT_HHT_ALPHA,
        }),
    }
}

/// The integrator a scenario's `[solver]` table asks for.
#[must_use]
pub fn integrator_of(s: &Solver) -> Box<dyn Integrator> {
    match s.integrator {
        IntegratorKind::Hht => Box::new(Hht { alpha: s.hht_alpha }),
        k => integrator_for(k, s.theta),
    }
}
