//! Irregularities, evaluated in one place: wheel-fixed ones (a wheel flat, seed Eq. 14), which
//! travel with a wheel, and rail-fixed ones (profiles along the line), which every wheel meets
//! at the same track position. The irregularity `r` enters the contact as
//! `δ = z_w − w_r(x) − r` (downward positive: a flat lets the wheel drop).

use serde::{Deserialize, Serialize};

/// The geometry of a wheel flat on a rolling wheel (seed Eq. 14).
///
/// On the wheel, the flat is `r(y) = ½ D [1 − cos(2π y / L)]` for `0 ≤ y ≤ L` with depth
/// `D = L²/(16 R)`. As the wheel rolls without slip, the flat meets the rail once per revolution
/// (every `2πR` of travel), centred on `impact_x_m + k·2πR` for integer `k`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WheelFlatProfile {
    /// Flat length `L`, m.
    pub length_m: f64,
    /// Maximum depth `D = L²/(16R)`, m.
    pub depth_m: f64,
    /// Wheel circumference `2πR`, m.
    pub circumference_m: f64,
    /// A track position where the centre of the flat touches the rail, m.
    pub impact_x_m: f64,
}

impl WheelFlatProfile {
    /// A flat of length `length_m` on a wheel of radius `wheel_radius_m`, centred on the rail at
    /// `impact_x_m`.
    #[must_use]
    pub fn new(length_m: f64, wheel_radius_m: f64, impact_x_m: f64) -> Self {
        Self {
            length_m,
            depth_m: length_m * length_m / (16.0 * wheel_radius_m),
            circumference_m: 2.0 * std::f64::consts::PI * wheel_radius_m,
            impact_x_m,
        }
    }

    /// Depth of the flat under the contact when the wheel is at `x_m`, m (≥ 0).
    #[must_use]
    pub fn depth_at(&self, x_m: f64) -> f64 {
        if self.length_m <= 0.0 {
            return 0.0;
        }
        let c = self.circumference_m;
        // Rolled distance from an impact centre, folded into [−c/2, c/2).
        let s = (x_m - self.impact_x_m + 0.5 * c).rem_euclid(c) - 0.5 * c;
        let y = s + 0.5 * self.length_m;
        if (0.0..=self.length_m).contains(&y) {
            0.5 * self.depth_m * (1.0 - (2.0 * std::f64::consts::PI * y / self.length_m).cos())
        } else {
            0.0
        }
    }
}

/// Every irregularity a run sees: one optional flat per wheel and the rail profile.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Irregularities {
    /// Wheel flat of each wheel (`None`: a round wheel), leading wheel first.
    pub wheel_flats: Vec<Option<WheelFlatProfile>>,
}

impl Irregularities {
    /// No irregularity under any of `n_wheels` wheels.
    #[must_use]
    pub fn none(n_wheels: usize) -> Self {
        Self {
            wheel_flats: vec![None; n_wheels],
        }
    }

    /// A flat on the leading wheel only (the scenario's `[irregularity.wheel_flat]`), none on
    /// the other `n_wheels − 1`.
    #[must_use]
    pub fn leading_flat(n_wheels: usize, flat: WheelFlatProfile) -> Self {
        let mut s = Self::none(n_wheels);
        if flat.length_m > 0.0 {
            if let Some(f) = s.wheel_flats.first_mut() {
                *f = Some(flat);
            }
        }
        s
    }

    /// Irregularity under wheel `wheel` at track position `x_m`, m (wheel-fixed plus
    /// rail-fixed); 0 for a wheel index without an entry.
    #[inline]
    #[must_use]
    pub fn at(&self, wheel: usize, x_m: f64) -> f64 {
        match self.wheel_flats.get(wheel) {
            Some(Some(f)) => f.depth_at(x_m),
            _ => 0.0,
        }
    }
}
