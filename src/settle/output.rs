//! The files of a settlement: `settlement.csv` (a row per zone sleeper and cycle, appended
//! as the cycles finish), `state.json` (what `--resume` continues from, written after every
//! cycle) and `settle_summary.json`.

use std::io::Write as _;
use std::path::Path;

use super::file::{Settle, SettleError};
use super::state::{JobResult, SettleState, STATE_FORMAT};

/// The columns of `settlement.csv`.
pub const CSV_COLUMNS: [&str; 8] = [
    "cycle",
    "day",
    "cumulative_axles",
    "sleeper",
    "x_m",
    "settlement_m",
    "max_ballast_force_n",
    "gap_m",
];

fn io(path: &Path) -> impl Fn(std::io::Error) -> SettleError + '_ {
    move |e| SettleError(format!("cannot write {}: {e}", path.display()))
}

/// Opens `out`: a new settlement (a directory with a `state.json` is refused without
/// `resume`), or the state to continue, with `settlement.csv` cut back to its cycles.
///
/// # Errors
/// As described, or I/O errors.
pub fn open(settle: &Settle, out: &Path, resume: bool) -> Result<SettleState, SettleError> {
    std::fs::create_dir_all(out).map_err(io(out))?;
    let state_path = out.join("state.json");
    let csv = out.join("settlement.csv");
    if !state_path.exists() {
        if resume && csv.exists() {
            return Err(SettleError(format!(
                "{}: settlement.csv without state.json: nothing to resume from",
                out.display()
            )));
        }
        let mut f = std::fs::File::create(&csv).map_err(io(&csv))?;
        writeln!(f, "{}", CSV_COLUMNS.join(",")).map_err(io(&csv))?;
        return Ok(SettleState::new(settle.fingerprint, settle.sleepers.len()));
    }
    if !resume {
        return Err(SettleError(format!(
            "{} holds a settlement (state.json): pass --resume to continue it, or choose another --out",
            out.display()
        )));
    }
    let text = std::fs::read_to_string(&state_path)
        .map_err(|e| SettleError(format!("cannot read {}: {e}", state_path.display())))?;
    let state: SettleState = serde_json::from_str(&text).map_err(|e| {
        SettleError(format!(
            "{}: not a state of railtrack settle: {e}",
            state_path.display()
        ))
    })?;
    check_state(settle, &state, &state_path)?;
    truncate_csv(&csv, state.cycle)?;
    Ok(state)
}

/// Whether `state` can continue `settle`.
fn check_state(settle: &Settle, state: &SettleState, path: &Path) -> Result<(), SettleError> {
    if state.format != STATE_FORMAT {
        return Err(SettleError(format!(
            "{}: format = {:?}; this railtrack reads {STATE_FORMAT:?}",
            path.display(),
            state.format
        )));
    }
    if state.fingerprint != settle.fingerprint || state.settlement_m.len() != settle.sleepers.len()
    {
        return Err(SettleError(format!(
            "{}: written by another settlement (fingerprint {:016x}, this one's is {:016x}); \
             continue it with its own settle file, or choose another --out",
            path.display(),
            state.fingerprint,
            settle.fingerprint
        )));
    }
    Ok(())
}

/// Keeps the header and the rows of cycles ≤ `cycles` (a cycle written but not saved in the
/// state runs again).
fn truncate_csv(csv: &Path, cycles: usize) -> Result<(), SettleError> {
    let text = std::fs::read_to_string(csv)
        .map_err(|e| SettleError(format!("cannot read {}: {e}", csv.display())))?;
    let mut kept = String::with_capacity(text.len());
    for (i, line) in text.lines().enumerate() {
        let keep = i == 0
            || line
                .split(',')
                .next()
                .and_then(|c| c.parse::<usize>().ok())
                .is_some_and(|c| c <= cycles);
        if keep {
            kept.push_str(line);
            kept.push('\n');
        }
    }
    crate::study::write_atomic(csv, kept.as_bytes()).map_err(|e| SettleError(e.0))
}

/// Appends cycle `c`'s rows (`state` after it, `gaps` the voids at rest).
///
/// # Errors
/// I/O errors.
pub fn append_cycle(
    settle: &Settle,
    out: &Path,
    state: &SettleState,
    results: &[JobResult],
    gaps: &[f64],
    c: usize,
) -> Result<(), SettleError> {
    let csv = out.join("settlement.csv");
    let f = std::fs::OpenOptions::new()
        .append(true)
        .open(&csv)
        .map_err(io(&csv))?;
    let mut w = std::io::BufWriter::new(f);
    let day = state.day;
    for (k, i) in settle.sleepers.clone().enumerate() {
        let f = results.iter().map(|r| r.max_at(k)).fold(0.0_f64, f64::max);
        writeln!(
            w,
            "{c},{day},{},{i},{},{:e},{},{:e}",
            state.cumulative_axles,
            settle.x_m(k),
            state.settlement_m[k],
            f,
            gaps[k]
        )
        .map_err(io(&csv))?;
    }
    w.flush().map_err(io(&csv))
}

/// Writes `state.json` atomically.
///
/// # Errors
/// I/O errors.
pub fn save_state(out: &Path, state: &SettleState) -> Result<(), SettleError> {
    let text = serde_json::to_string(state)
        .map_err(|e| SettleError(format!("cannot encode the state: {e}")))?;
    crate::study::write_atomic(&out.join("state.json"), text.as_bytes())
        .map_err(|e| SettleError(e.0))
}

/// Writes `settle_summary.json`.
///
/// # Errors
/// I/O errors.
pub fn write_summary(settle: &Settle, out: &Path, state: &SettleState) -> Result<(), SettleError> {
    let s = &settle.settings;
    let last = state.cycles.last();
    let first = state.cycles.first();
    let v = serde_json::json!({
        "name": settle.name,
        "law": s.law_name,
        "days": s.days,
        "cycle_days": s.cycle_days,
        "cycles": state.cycle,
        "feedback": s.feedback,
        "zone_m": [s.zone_m.0, s.zone_m.1],
        "sleepers": [settle.sleepers.start, settle.sleepers.end - 1],
        "traffic": settle.traffic.iter().map(|t| serde_json::json!({
            "name": t.name,
            "set": t.sets,
        })).collect::<Vec<_>>(),
        "cumulative_axles": state.cumulative_axles,
        "max_settlement_m": last.map(|c| c.max_settlement_m),
        "max_settlement_x_m": last.map(|c| c.max_settlement_x_m),
        "max_gap_m": last.map(|c| c.max_gap_m),
        "initial_max_ballast_force_n": first.map(|c| c.max_ballast_force_n),
        "final_max_ballast_force_n": last.map(|c| c.max_ballast_force_n),
        "initial_max_contact_force_n": first.map(|c| c.max_contact_force_n),
        "final_max_contact_force_n": last.map(|c| c.max_contact_force_n),
        "settlement_m": state.settlement_m,
        "x_m": (0..settle.sleepers.len()).map(|k| settle.x_m(k)).collect::<Vec<_>>(),
        "run_time_s": state.run_time_s,
        "update_time_s": state.update_time_s,
        "history": state.cycles,
    });
    let text = serde_json::to_string_pretty(&v)
        .map_err(|e| SettleError(format!("cannot encode settle_summary.json: {e}")))?;
    crate::study::write_atomic(&out.join("settle_summary.json"), (text + "\n").as_bytes())
        .map_err(|e| SettleError(e.0))
}
