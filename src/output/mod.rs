//! Writers: `history.csv`, `summary.json` and PNG plots.

pub mod plot;

use std::io::Write;
use std::path::Path;

use serde::Serialize;

use crate::simulation::{HistoryRow, RunSummary};

/// `summary.json`: one entry per speed.
#[derive(Debug, Clone, Serialize)]
pub struct Summary<'a> {
    /// Runs in scenario order.
    pub runs: Vec<&'a RunSummary>,
}

/// Directory name of a speed: `300kmh`, `250.5kmh`.
#[must_use]
pub fn speed_dir_name(speed_kmh: f64) -> String {
    format!("{}kmh", format_number(speed_kmh))
}

fn format_number(v: f64) -> String {
    if v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{}", v as i64)
    } else {
        format!("{v}")
    }
}

/// Writes a history as CSV with a header of [`HistoryRow::COLUMNS`].
///
/// # Errors
/// I/O errors.
pub fn write_history_csv(path: &Path, rows: &[HistoryRow]) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(w, "{}", HistoryRow::COLUMNS.join(","))?;
    for r in rows {
        let v = r.values();
        let mut first = true;
        for x in v {
            if !first {
                w.write_all(b",")?;
            }
            first = false;
            write_number(&mut w, x)?;
        }
        w.write_all(b"\n")?;
    }
    w.flush()
}

/// Shortest round-trip text of `x`: plain notation for moderate magnitudes, exponent otherwise.
fn write_number(w: &mut impl Write, x: f64) -> std::io::Result<()> {
    let a = x.abs();
    if x == 0.0 {
        w.write_all(b"0")
    } else if (1e-4..1e7).contains(&a) {
        write!(w, "{x}")
    } else {
        write!(w, "{x:e}")
    }
}

/// Writes `summary.json`.
///
/// # Errors
/// I/O errors.
pub fn write_summary_json(path: &Path, runs: &[RunSummary]) -> std::io::Result<()> {
    let s = Summary {
        runs: runs.iter().collect(),
    };
    let text = serde_json::to_string_pretty(&s).map_err(std::io::Error::other)?;
    std::fs::write(path, text + "\n")
}
