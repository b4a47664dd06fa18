//! Shared helpers of the verification tests.
#![allow(dead_code)]

use railtrack::scenario::Scenario;

/// The embedded scenario with overrides given as `KEY=VALUE`.
pub fn scenario(sets: &[&str]) -> Scenario {
    let sets: Vec<String> = sets.iter().map(|s| (*s).to_string()).collect();
    Scenario::load(None, &sets).expect("valid scenario")
}

/// Relative difference `|a − b| / |b|`.
pub fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}
