//! What a settlement carries from cycle to cycle (and across `--resume`): each sleeper's load
//! record, its settlement, and a summary of every cycle so far.

use serde::{Deserialize, Serialize};

use super::law::SleeperLoad;

/// The format of `state.json`.
pub const STATE_FORMAT: &str = "railtrack-settle-state-1";

/// One train's run on the track of a cycle: what the law needs of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobResult {
    /// Axles of the train (wheels on the modelled rail).
    pub axles: usize,
    /// The largest ballast force at each zone sleeper during each axle's passage, N, row-major
    /// `zone sleepers × axles`.
    pub axle_peaks_n: Vec<f64>,
    /// The largest contact force of the run, N.
    pub max_contact_force_n: f64,
}

impl JobResult {
    /// The largest ballast force at zone sleeper `k`, N.
    #[must_use]
    pub fn max_at(&self, k: usize) -> f64 {
        self.axle_peaks_n[k * self.axles..(k + 1) * self.axles]
            .iter()
            .fold(f64::MIN, |m, &f| m.max(f))
    }
}

/// A cycle's summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CycleSummary {
    /// Cycle, from 1.
    pub cycle: usize,
    /// The day the cycle's track stands for (its start).
    pub day_start: f64,
    /// The day after its traffic.
    pub day: f64,
    /// Axles that have passed by its end.
    pub cumulative_axles: f64,
    /// The largest settlement after it, m, and where, m.
    pub max_settlement_m: f64,
    /// Position of the largest settlement, m.
    pub max_settlement_x_m: f64,
    /// The largest ballast force in the zone during its runs, N.
    pub max_ballast_force_n: f64,
    /// The largest contact force of its runs, N.
    pub max_contact_force_n: f64,
    /// The largest void under a zone sleeper after it (the settled track at rest), m.
    pub max_gap_m: f64,
}

/// Everything a settlement carries across cycles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SettleState {
    /// [`STATE_FORMAT`].
    pub format: String,
    /// The settle file's fingerprint ([`super::file::Settle::fingerprint`]).
    pub fingerprint: u64,
    /// Cycles done.
    pub cycle: usize,
    /// Days of traffic done.
    #[serde(default)]
    pub day: f64,
    /// Axles that have passed.
    pub cumulative_axles: f64,
    /// Each zone sleeper's load record.
    pub loads: Vec<SleeperLoad>,
    /// Each zone sleeper's settlement, m.
    pub settlement_m: Vec<f64>,
    /// Open loop (`feedback = false`): the runs on the initial track, once.
    #[serde(default)]
    pub initial: Option<Vec<JobResult>>,
    /// Every cycle so far.
    pub cycles: Vec<CycleSummary>,
    /// Wall time of the runs so far, s.
    #[serde(default)]
    pub run_time_s: f64,
    /// Wall time of the laws and the settled tracks' statics so far, s.
    #[serde(default)]
    pub update_time_s: f64,
}

impl SettleState {
    /// Before the first cycle, for `sleepers` zone sleepers.
    #[must_use]
    pub fn new(fingerprint: u64, sleepers: usize) -> Self {
        Self {
            format: STATE_FORMAT.to_string(),
            fingerprint,
            cycle: 0,
            day: 0.0,
            cumulative_axles: 0.0,
            loads: vec![SleeperLoad::default(); sleepers],
            settlement_m: vec![0.0; sleepers],
            initial: None,
            cycles: Vec::new(),
            run_time_s: 0.0,
            update_time_s: 0.0,
        }
    }
}
