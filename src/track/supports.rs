//! The supports of one sleeper (one fastener on slab track): the DOFs they act between and their
//! coefficients, and the pad and ballast forces they carry in a state. A probe reads its
//! sleeper's through it, and the support envelope of a run every sleeper's.

use super::{TrackState, TrackSystem};

/// The pad between the rail and a sleeper and the ballast under it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SleeperSupports {
    /// The rail node over the sleeper.
    rail_dof: usize,
    /// The sleeper (on slab track the slab node under the fastener).
    sleeper_dof: usize,
    /// The deck node under the sleeper (`None`: the ground).
    base_dof: Option<usize>,
    /// Pad stiffness, N/m, and damping, N·s/m.
    pad: [f64; 2],
    /// Ballast stiffness, N/m, and damping, N·s/m.
    ballast: [f64; 2],
    /// The sleeper's support (its ballast law with a gap or a settlement).
    support: crate::scenario::model::Support,
}

impl SleeperSupports {
    /// The supports of sleeper `sleeper` of `system`.
    #[must_use]
    pub fn at(system: &TrackSystem, sleeper: usize) -> Self {
        let d = system.dofs();
        let sup = system.params.support(sleeper);
        Self {
            rail_dof: d.rail_w[sleeper * d.elements_per_bay],
            sleeper_dof: d.sleeper[sleeper],
            base_dof: d.sleeper_deck_dof(sleeper),
            pad: [sup.pad_stiffness_n_m, sup.pad_damping_ns_m],
            ballast: [sup.ballast_stiffness_n_m, sup.ballast_damping_ns_m],
            support: sup,
        }
    }

    /// The sleeper's DOF.
    #[must_use]
    pub fn sleeper_dof(&self) -> usize {
        self.sleeper_dof
    }

    /// The pad force `k_p (w − z) + c_p (ẇ − ż)` and the ballast force in `s`, N: the ballast's
    /// `k_b (z − y) + c_b (ż − ẏ)` with `y` the deck under the sleeper (zero on the ground), or
    /// a hanging or settled sleeper's law
    /// ([`crate::scenario::model::Support::ballast_force_n`]: its force over the preload).
    #[must_use]
    pub fn forces(&self, s: &TrackState) -> (f64, f64) {
        let (u, v) = (&s.u, &s.v);
        let (r, z) = (self.rail_dof, self.sleeper_dof);
        let (zs, vs) = (u[z], v[z]);
        let [kp, cp] = self.pad;
        let [kb, cb] = self.ballast;
        let pad = kp * (u[r] - zs) + cp * (v[r] - vs);
        let ballast = if self.support.is_unilateral() || self.support.settlement_m > 0.0 {
            // A hanging or settled sleeper rests on the ground (never on a deck).
            self.support.ballast_force_n(zs, vs)
        } else {
            let (yb, vb) = self.base_dof.map_or((0.0, 0.0), |b| (u[b], v[b]));
            kb * (zs - yb) + cb * (vs - vb)
        };
        (pad, ballast)
    }
}
