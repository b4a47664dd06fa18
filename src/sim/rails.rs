//! The peaks of every rail over a run: each rail's wheels and the rail under them (the rail's
//! response at the wheel, the element's own response to the wheels it carries included).

use serde::{Deserialize, Serialize};

use crate::track::StepOutput;

/// The peaks of one rail over a run, over every wheel on it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RailPeaks {
    /// The rail (0 or 1).
    pub rail: u8,
    /// Largest contact force of its wheels, N (as `max_contact_force_per_wheel_n`).
    pub max_contact_force_n: f64,
    /// Largest rail displacement under its wheels at the end of a step, m (downward positive;
    /// on the 3-D track of the contact point, `w + e φ`).
    pub max_rail_disp_contact_m: f64,
    /// 3-D track: largest |lateral displacement of the running surface| under its wheels, m
    /// (the interpolated nodes).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_abs_rail_lat_disp_contact_m: Option<f64>,
    /// 3-D track: largest |roll| of the rail under its wheels, rad (the interpolated nodes).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_abs_rail_roll_contact_rad: Option<f64>,
}

/// Records [`RailPeaks`] from the answers of a run's steps.
#[derive(Debug, Clone)]
pub(crate) struct RailRecorder {
    wheel_rails: Vec<u8>,
    peaks: Vec<RailPeaks>,
}

impl RailRecorder {
    /// For wheels on `wheel_rails` (one per wheel) of a track with `n_rails` rails, lateral
    /// peaks on the 3-D track.
    pub(crate) fn new(wheel_rails: &[u8], n_rails: usize, three_d: bool) -> Self {
        let lateral = three_d.then_some(0.0);
        Self {
            wheel_rails: wheel_rails.to_vec(),
            peaks: (0..n_rails)
                .map(|r| RailPeaks {
                    rail: r as u8,
                    max_contact_force_n: f64::NEG_INFINITY,
                    max_rail_disp_contact_m: f64::NEG_INFINITY,
                    max_abs_rail_lat_disp_contact_m: lateral,
                    max_abs_rail_roll_contact_rad: lateral,
                })
                .collect(),
        }
    }

    /// Takes one step's answers in.
    pub(crate) fn record(&mut self, out: &StepOutput) {
        for (w, &r) in out.wheels.iter().zip(&self.wheel_rails) {
            let Some(p) = self.peaks.get_mut(usize::from(r)) else {
                continue;
            };
            p.max_rail_disp_contact_m = p.max_rail_disp_contact_m.max(w.rail_disp_m);
            if let Some(l) = &mut p.max_abs_rail_lat_disp_contact_m {
                *l = l.max(w.rail_lat_disp_m.abs());
            }
            if let Some(l) = &mut p.max_abs_rail_roll_contact_rad {
                *l = l.max(w.rail_roll_rad.abs());
            }
        }
    }

    /// The peaks of the rails that carry a wheel, with each wheel's largest contact force
    /// (`max_per_wheel_n`, as [`super::RunSummary::max_contact_force_per_wheel_n`]).
    pub(crate) fn peaks(&self, max_per_wheel_n: &[f64]) -> Vec<RailPeaks> {
        self.peaks
            .iter()
            .filter(|p| self.wheel_rails.contains(&p.rail))
            .map(|p| RailPeaks {
                max_contact_force_n: self
                    .wheel_rails
                    .iter()
                    .zip(max_per_wheel_n)
                    .filter(|(&r, _)| r == p.rail)
                    .fold(f64::NEG_INFINITY, |m, (_, &q)| m.max(q)),
                ..p.clone()
            })
            .collect()
    }
}
