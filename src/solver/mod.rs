//! Time integration of the track: band matrices, integrators, the factorized effective
//! stiffness and the contact-ready step.

pub mod banded;
pub mod integrator;
pub mod kernels;
pub mod track;

pub use integrator::{Integrator, Newmark, StepCoefficients, WilsonTheta};
pub use track::{TrackError, TrackState, TrackStepper, TrackSystem};

use crate::model::IntegratorKind;

/// The integrator a scenario asks for.
#[must_use]
pub fn integrator_for(kind: IntegratorKind, theta: f64) -> Box<dyn Integrator> {
    match kind {
        IntegratorKind::WilsonTheta => Box::new(WilsonTheta { theta }),
        IntegratorKind::Newmark => Box::new(Newmark::average_acceleration()),
    }
}
