//! The plots of a settlement: the settlement profile along the line at chosen days, the largest
//! settlement against days, and the largest contact and ballast forces against days.

use std::path::Path;

use super::file::Settle;
use super::state::SettleState;
use crate::output::plot::{line_plot, Series};

/// The profiles of `settlement.csv` after the cycles whose ends are nearest to `days` (day 0:
/// the unsettled track).
fn profiles(
    settle: &Settle,
    out: &Path,
    state: &SettleState,
    days: &[f64],
) -> Result<Vec<Series>, String> {
    let text = std::fs::read_to_string(out.join("settlement.csv")).map_err(|e| e.to_string())?;
    let ends: Vec<f64> = std::iter::once(0.0)
        .chain(state.cycles.iter().map(|c| c.day))
        .collect();
    let mut wanted: Vec<usize> = days
        .iter()
        .map(|&d| {
            (0..ends.len())
                .min_by(|&a, &b| (ends[a] - d).abs().total_cmp(&(ends[b] - d).abs()))
                .unwrap_or(0)
        })
        .collect();
    wanted.sort_unstable();
    wanted.dedup();
    let mut series: Vec<Series> = wanted
        .iter()
        .map(|&c| Series {
            label: format!("day {:.0}", ends[c]),
            points: Vec::new(),
        })
        .collect();
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let (Some(c), Some(x), Some(s)) = (
            f.first().and_then(|v| v.parse::<usize>().ok()),
            f.get(4).and_then(|v| v.parse::<f64>().ok()),
            f.get(5).and_then(|v| v.parse::<f64>().ok()),
        ) else {
            continue;
        };
        if let Some(i) = wanted.iter().position(|&w| w == c) {
            series[i].points.push((x, 1e3 * s));
        }
    }
    if let Some(i) = wanted.iter().position(|&w| w == 0) {
        series[i].points = (0..settle.sleepers.len())
            .map(|k| (settle.x_m(k), 0.0))
            .collect();
    }
    // Each profile over the line from 6 m before the zone to 6 m after it: the sleepers beyond
    // the zone as `settlement.outside` settles them, a deck's as it does not.
    let sc = &settle.traffic[0].scenario;
    let sp = settle.spacing_m;
    let lo = settle.sleepers.start.saturating_sub((6.0 / sp) as usize);
    let hi = (settle.sleepers.end + (6.0 / sp) as usize).min(sc.track.bays() + 1);
    for s in &mut series {
        if s.points.len() != settle.sleepers.len() {
            continue;
        }
        let zone: Vec<f64> = s.points.iter().map(|p| p.1).collect();
        let line = settle.line_settlement(sc, &zone);
        s.points = (lo..hi).map(|i| (i as f64 * sp, line[i])).collect();
    }
    Ok(series)
}

/// Writes `settlement_profile.png`, `settlement_vs_days.png` and `forces_vs_days.png`.
///
/// # Errors
/// A file that cannot be read or drawn, as text.
pub fn write_settle_plots(settle: &Settle, out: &Path, state: &SettleState) -> Result<(), String> {
    let loop_text = if settle.settings.feedback {
        "closed loop"
    } else {
        "open loop (the initial track's forces)"
    };
    let title = format!("{}: {}, {loop_text}", settle.name, settle.settings.law_name);
    let mut series = profiles(settle, out, state, &settle.settings.profile_days)?;
    // The deck ends near the zone, as vertical lines over the profiles' height.
    let top = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1))
        .fold(0.0_f64, f64::max);
    let (a, b) = (
        settle.x_m(0) - 6.0,
        settle.x_m(settle.sleepers.len() - 1) + 6.0,
    );
    for d in &settle.traffic[0].scenario.track.bridges {
        for (x, what) in [(d.start_m, "starts"), (d.end_m(), "ends")] {
            if (a..=b).contains(&x) {
                series.push(Series {
                    label: format!("bridge deck {what} at {x} m"),
                    points: vec![(x, 0.0), (x, top)],
                });
            }
        }
    }
    line_plot(
        &out.join("settlement_profile.png"),
        &format!("Settlement along the line — {title}"),
        "position along the track x, m",
        "settlement of the ballast, mm (downward)",
        &series,
    )?;
    let c = &state.cycles;
    line_plot(
        &out.join("settlement_vs_days.png"),
        &format!("Largest settlement — {title}"),
        "days of traffic",
        "largest settlement in the zone, mm",
        &[Series {
            label: "largest settlement".into(),
            points: c
                .iter()
                .map(|s| (s.day, 1e3 * s.max_settlement_m))
                .collect(),
        }],
    )?;
    line_plot(
        &out.join("forces_vs_days.png"),
        &format!("Largest forces on the settling track — {title}"),
        "days of traffic (the track at the start of each cycle)",
        "force, kN",
        &[
            Series {
                label: "wheel–rail contact (any train)".into(),
                points: c
                    .iter()
                    .map(|s| (s.day_start, 1e-3 * s.max_contact_force_n))
                    .collect(),
            },
            Series {
                label: "ballast under a zone sleeper".into(),
                points: c
                    .iter()
                    .map(|s| (s.day_start, 1e-3 * s.max_ballast_force_n))
                    .collect(),
            },
        ],
    )
}
