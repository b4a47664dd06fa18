//! The pad and ballast forces at many sleepers at once (the support envelope of a run along the
//! whole line): the DOFs and coefficients of each sleeper's supports in flat arrays, read in
//! one pass over a state.

use super::TrackState;

/// The supports at a probe's sleeper ([`super::Probe`]).
#[derive(Debug, Clone, Copy)]
pub(crate) struct ProbeSupports {
    /// The rail node over the sleeper.
    pub rail_dof: usize,
    /// The sleeper (on slab track the slab node under the fastener).
    pub sleeper_dof: usize,
    /// The deck node under the sleeper (`None`: the ground).
    pub base_dof: Option<usize>,
    /// Pad stiffness, N/m, and damping, N·s/m.
    pub pad: [f64; 2],
    /// Ballast stiffness, N/m, and damping, N·s/m.
    pub ballast: [f64; 2],
    /// The ballast gap of a hanging sleeper, m (0: none).
    pub gap_m: f64,
}

/// No deck under the sleeper: its ballast rests on the ground.
const GROUND: usize = usize::MAX;

/// The supports of a set of sleepers: for each, the rail node over it, the sleeper (or, on slab
/// track, the slab node under the fastener), the deck node under it, and the pad and ballast
/// stiffness (N/m) and damping (N·s/m).
#[derive(Debug, Clone)]
pub struct SupportGauges {
    rail: Vec<usize>,
    sleeper: Vec<usize>,
    base: Vec<usize>,
    pad: Vec<[f64; 2]>,
    ballast: Vec<[f64; 2]>,
    /// The hanging sleepers: index and ballast gap, m (their unilateral law).
    hanging: Vec<(usize, f64)>,
}

impl SupportGauges {
    /// The supports of the probes' sleepers, in their order.
    #[must_use]
    pub(crate) fn new(supports: &[ProbeSupports]) -> Self {
        let n = supports.len();
        let mut g = Self {
            rail: Vec::with_capacity(n),
            sleeper: Vec::with_capacity(n),
            base: Vec::with_capacity(n),
            pad: Vec::with_capacity(n),
            ballast: Vec::with_capacity(n),
            hanging: Vec::new(),
        };
        for (i, s) in supports.iter().enumerate() {
            g.rail.push(s.rail_dof);
            g.sleeper.push(s.sleeper_dof);
            g.base.push(s.base_dof.unwrap_or(GROUND));
            g.pad.push(s.pad);
            g.ballast.push(s.ballast);
            if s.gap_m > 0.0 {
                g.hanging.push((i, s.gap_m));
            }
        }
        g
    }

    /// Number of sleepers.
    #[must_use]
    pub fn len(&self) -> usize {
        self.rail.len()
    }

    /// Whether there are none.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.rail.is_empty()
    }

    /// The pad force `k_p (w − z) + c_p (ẇ − ż)` and the ballast force `k_b (z − y) + c_b (ż −
    /// ẏ)` (`y` the deck under the sleeper, zero on the ground; a hanging sleeper's by its
    /// unilateral law) of every sleeper in `s`, N, into `pad` and `ballast`, the same as
    /// [`super::Probe::support_forces`] of each.
    pub fn forces(&self, s: &TrackState, pad: &mut [f64], ballast: &mut [f64]) {
        let (u, v) = (&s.u, &s.v);
        for i in 0..self.rail.len().min(pad.len()).min(ballast.len()) {
            let (r, z) = (self.rail[i], self.sleeper[i]);
            let (zs, vs) = (u[z], v[z]);
            let [kp, cp] = self.pad[i];
            pad[i] = kp * (u[r] - zs) + cp * (v[r] - vs);
            let b = self.base[i];
            let (yb, vb) = if b == GROUND {
                (0.0, 0.0)
            } else {
                (u[b], v[b])
            };
            let [kb, cb] = self.ballast[i];
            ballast[i] = kb * (zs - yb) + cb * (vs - vb);
        }
        for &(i, gap_m) in &self.hanging {
            if let Some(b) = ballast.get_mut(i) {
                let z = self.sleeper[i];
                let [kb, cb] = self.ballast[i];
                // The unilateral support's law (static form of the ramp).
                *b = crate::contact::ContactLaw::Support {
                    stiffness_n_m: kb,
                    damping_ns_m: cb,
                    gap_m,
                    rate_per_s: 0.0,
                    offset_m_s: -v[z],
                }
                .force(u[z]);
            }
        }
    }
}
