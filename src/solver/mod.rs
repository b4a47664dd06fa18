//! The track as a linear system in time: the factorized effective stiffness and the
//! contact-ready step ([`track`]), and the integrator of a scenario's `[solver]` table.

pub mod track;

pub use crate::integrate::{
    GeneralizedAlpha, Hht, Integrator, Newmark, StepCoefficients, WilsonTheta,
};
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
        IntegratorKind::GeneralizedAlpha => Box::new(GeneralizedAlpha::chung_hulbert(
            crate::model::DEFAULT_RHO_INFINITY,
        )),
    }
}

/// The integrator a scenario's `[solver]` table asks for.
#[must_use]
pub fn integrator_of(s: &Solver) -> Box<dyn Integrator> {
    match s.integrator {
        IntegratorKind::Hht => Box::new(Hht { alpha: s.hht_alpha }),
        IntegratorKind::GeneralizedAlpha => Box::new(GeneralizedAlpha {
            rho_infinity: s.rho_infinity,
            arnold_bruls: s.alpha_variant == crate::model::AlphaVariant::ArnoldBruls,
        }),
        k => integrator_for(k, s.theta),
    }
}
