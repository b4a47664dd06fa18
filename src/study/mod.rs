//! Studies: one scenario run over axes of scenario keys (`railtrack sweep`).
//!
//! A study file names a base scenario (the embedded default when absent), overrides for every
//! case (`[set]`) and axes (`[[axis]]`, each a scenario key and its values). The cases are the
//! grid of the axes (or, with `mode = "zip"`, their element-wise pairing). Every case is a
//! scenario built exactly as `railtrack run --set …` builds it, run at one speed; its
//! `summary.json` quantities go into `cases.csv`, and [`statistics`] groups the cases over the
//! rail-irregularity seed.
//!
//! The results of a study live in one directory: a file per finished case, written atomically
//! (`cases/case-<id>.json`), so a study that is stopped in any way resumes with exactly the
//! missing cases ([`run_study`] with `resume`).

#[cfg(feature = "plots")]
pub mod plot;
pub mod stats;

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::scenario::{Scenario, PAPER2016_TOML};
use crate::sim::{run_speed, RunSummary, SpeedRun};

pub use stats::{statistics, Group, QuantityStats, Statistics, STAT_QUANTITIES};

/// The scenario key of the rail-irregularity seed: statistics are taken over it.
pub const SEED_KEY: &str = "irregularity.track.seed";
/// The scenario key of the speeds: each case runs one speed (an axis value is a scalar).
pub const SPEED_KEY: &str = "run.speeds_kmh";
/// Largest number of cases a study may expand to.
pub const MAX_CASES: usize = 10_000_000;
/// Format tag of a case file.
pub const CASE_FORMAT: &str = "railtrack-case 1";

/// A study file or study directory that cannot be used: the message names the key, the value
/// and what is allowed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StudyError(pub String);

impl fmt::Display for StudyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for StudyError {}

fn err<T>(msg: impl Into<String>) -> Result<T, StudyError> {
    Err(StudyError(msg.into()))
}

/// How the axes combine into cases.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Every combination of the axes' values, the first axis outermost.
    Grid,
    /// The i-th case takes the i-th value of every axis (the axes have one length).
    Zip,
}

/// One axis: a scenario key and its values.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// Scenario key, as for `--set` (`run.speeds_kmh`, `irregularity.track.seed`, …).
    pub key: String,
    /// Its values, in case order.
    pub values: Vec<toml::Value>,
    /// True for the speeds of the base scenario, added when no axis names `run.speeds_kmh`
    /// and the scenario has more than one speed (always crossed with the other axes).
    pub implicit: bool,
}

/// A parsed, validated study.
#[derive(Debug, Clone)]
pub struct Study {
    /// Name of the study for messages (its file).
    pub source: String,
    /// The base scenario's file, `None` for the embedded default.
    pub scenario_path: Option<PathBuf>,
    scenario_text: Option<String>,
    /// How the axes combine.
    pub mode: Mode,
    /// The overrides of every case, `KEY=VALUE`: the study's `[set]`, then the command line's.
    pub sets: Vec<String>,
    /// The axes, explicit ones first in file order, then the implicit speed axis if any.
    pub axes: Vec<Axis>,
    /// Write each case's `history.csv` (`keep_histories = true`).
    pub keep_histories: bool,
    fingerprint: u32,
    origin: StudySource,
}

/// One case of a study: its index and one value per axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// Index in expansion order, from 0.
    pub id: usize,
    /// One value per axis of [`Study::axes`].
    pub values: Vec<toml::Value>,
}

/// Everything a study is built from, as text: the study file, its scenario file and the
/// command line's overrides. It serializes (JSON), so one machine reads the files and
/// others build the same cases ([`Study::from_source`]).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct StudySource {
    /// The study file's TOML text.
    pub study_text: String,
    /// Its name in messages (the path given).
    pub source: String,
    /// The base scenario's path as resolved (for messages and the case scenarios' name).
    pub scenario_path: Option<String>,
    /// The base scenario's TOML text.
    pub scenario_text: Option<String>,
    /// `KEY=VALUE` overrides of the command line, after the study's `[set]`.
    pub cli_sets: Vec<String>,
}

impl StudySource {
    /// Reads a study file and the scenario file it names (relative to the study's folder).
    ///
    /// # Errors
    /// A file that cannot be read, or a study that is not TOML.
    pub fn read(path: &Path, cli_sets: &[String]) -> Result<Self, StudyError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| StudyError(format!("cannot read {}: {e}", path.display())))?;
        let dir = path.parent().unwrap_or(Path::new("."));
        Self::from_toml(&text, &path.display().to_string(), dir, cli_sets)
    }

    /// The source of a study given as text; its `scenario` is read from `base_dir`.
    ///
    /// # Errors
    /// A scenario file that cannot be read, or a study that is not TOML.
    pub fn from_toml(
        text: &str,
        source: &str,
        base_dir: &Path,
        cli_sets: &[String],
    ) -> Result<Self, StudyError> {
        let table = parse_study_table(text, source)?;
        let scenario_path = match table.get("scenario") {
            None => None,
            Some(toml::Value::String(s)) if !s.is_empty() => {
                let p = Path::new(s);
                Some(if p.is_relative() {
                    base_dir.join(p)
                } else {
                    p.to_path_buf()
                })
            }
            Some(v) => {
                return err(format!(
                    "{source}: scenario = {v}: must be the path of a scenario file (a string)"
                ))
            }
        };
        let scenario_text = match &scenario_path {
            None => None,
            Some(p) => Some(std::fs::read_to_string(p).map_err(|e| {
                StudyError(format!(
                    "{source}: scenario = {:?}: cannot read it: {e}",
                    p.display().to_string()
                ))
            })?),
        };
        Ok(Self {
            study_text: text.to_string(),
            source: source.to_string(),
            scenario_path: scenario_path.map(|p| p.display().to_string()),
            scenario_text,
            cli_sets: cli_sets.to_vec(),
        })
    }
}

fn parse_study_table(text: &str, source: &str) -> Result<toml::Table, StudyError> {
    let table: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| StudyError(format!("{source}: {}", e.message())))?;
    for k in table.keys() {
        if !TOP_KEYS.contains(&k.as_str()) {
            return err(format!(
                "{source}: unknown key `{k}`; a study has {}",
                TOP_KEYS.join(", ")
            ));
        }
    }
    Ok(table)
}

const TOP_KEYS: [&str; 6] = ["scenario", "mode", "set", "axis", "keep_histories", "name"];

impl Study {
    /// Reads a study file; `cli_sets` (`KEY=VALUE`) apply after its `[set]`. A relative
    /// `scenario` is taken from the study file's directory.
    ///
    /// # Errors
    /// The file cannot be read, or any error of [`Self::from_toml`].
    pub fn load(path: &Path, cli_sets: &[String]) -> Result<Self, StudyError> {
        Self::from_source(&StudySource::read(path, cli_sets)?)
    }

    /// Parses and validates a study from its TOML text, reading its scenario file (relative
    /// to `base_dir`). Every case's scenario is built once here, so a bad value fails before
    /// anything runs.
    ///
    /// # Errors
    /// The key, the value and what is allowed, for a malformed study or any case whose
    /// scenario is refused.
    pub fn from_toml(
        text: &str,
        source: &str,
        base_dir: &Path,
        cli_sets: &[String],
    ) -> Result<Self, StudyError> {
        Self::from_source(&StudySource::from_toml(text, source, base_dir, cli_sets)?)
    }

    /// As [`Self::from_toml`], from a [`StudySource`] that holds every text it needs (no
    /// file is read: what a cluster worker builds its cases from).
    ///
    /// # Errors
    /// As [`Self::from_toml`].
    pub fn from_source(src: &StudySource) -> Result<Self, StudyError> {
        let source = src.source.as_str();
        let cli_sets = src.cli_sets.as_slice();
        let table = parse_study_table(&src.study_text, source)?;
        let scenario_path = src.scenario_path.as_ref().map(PathBuf::from);
        let scenario_text = src.scenario_text.clone();
        let (mode, keep_histories, mut sets) = study_options(&table, source)?;
        sets.extend(cli_sets.iter().cloned());
        let mut axes = parse_axes(&table, source)?;
        check_axes(&axes, mode, cli_sets, source)?;
        let name = scenario_path
            .as_ref()
            .map_or_else(|| "paper2016".to_string(), |p| p.display().to_string());
        let base = Scenario::from_toml_layers(scenario_text.as_deref(), &name, &sets)
            .map_err(|e| StudyError(format!("{source}: the base scenario: {e}")))?;
        let resolved: toml::Table = base.to_toml().parse().unwrap_or_default();
        for a in &mut axes {
            if matches!(lookup(&resolved, &a.key), Some(toml::Value::Array(_))) {
                for v in &mut a.values {
                    if !v.is_array() {
                        *v = toml::Value::Array(vec![v.clone()]);
                    }
                }
            }
        }
        if !axes.iter().any(|a| a.key == SPEED_KEY) && base.run.speeds_kmh.len() > 1 {
            axes.push(Axis {
                key: SPEED_KEY.to_string(),
                values: base
                    .run
                    .speeds_kmh
                    .iter()
                    .map(|&v| toml::Value::Array(vec![toml::Value::Float(v)]))
                    .collect(),
                implicit: true,
            });
        }
        let study = Self {
            source: source.to_string(),
            scenario_path,
            scenario_text,
            mode,
            sets,
            axes,
            keep_histories,
            fingerprint: 0,
            origin: src.clone(),
        };
        study.checked(&base)
    }

    /// The study once every case's scenario builds and runs one speed, with its fingerprint.
    fn checked(mut self, base: &Scenario) -> Result<Self, StudyError> {
        let source = self.source.clone();
        let n = self.n_cases();
        if n == 0 {
            return err(format!(
                "{source}: the study has no cases (an axis without values)"
            ));
        }
        if n > MAX_CASES {
            return err(format!(
                "{source}: the axes expand to {n} cases; at most {MAX_CASES} are allowed"
            ));
        }
        for case in self.cases() {
            let s = self.scenario(&case)?;
            if s.run.speeds_kmh.len() != 1 {
                return err(format!(
                    "{source}: case {} ({}) has run.speeds_kmh = {:?}: each case runs one speed; give the speeds as an axis of scalars",
                    case.id,
                    self.describe(&case),
                    s.run.speeds_kmh
                ));
            }
        }
        self.fingerprint = self.compute_fingerprint(base);
        Ok(self)
    }

    /// The texts the study was built from.
    #[must_use]
    pub fn origin(&self) -> &StudySource {
        &self.origin
    }

    /// Number of cases.
    #[must_use]
    pub fn n_cases(&self) -> usize {
        let (implicit, explicit): (Vec<&Axis>, Vec<&Axis>) =
            self.axes.iter().partition(|a| a.implicit);
        let inner: usize = implicit.iter().map(|a| a.values.len()).product();
        let outer = match self.mode {
            _ if explicit.is_empty() => 1,
            Mode::Grid => explicit
                .iter()
                .try_fold(1usize, |acc, a| acc.checked_mul(a.values.len()))
                .unwrap_or(usize::MAX),
            Mode::Zip => explicit[0].values.len(),
        };
        outer.saturating_mul(inner)
    }

    /// The cases in expansion order: the grid (first axis outermost) or the zip of the
    /// explicit axes, each crossed with the implicit speeds (innermost).
    #[must_use]
    pub fn cases(&self) -> Vec<Case> {
        let n = self.n_cases();
        (0..n).map(|id| self.case(id)).collect()
    }

    /// Case `id` (`id < n_cases()`).
    #[must_use]
    pub fn case(&self, id: usize) -> Case {
        let mut values = vec![toml::Value::Boolean(false); self.axes.len()];
        let mut rest = id;
        // Innermost first: implicit axes, then the explicit ones from the last.
        for (i, a) in self
            .axes
            .iter()
            .enumerate()
            .rev()
            .filter(|(_, a)| a.implicit)
        {
            let len = a.values.len().max(1);
            values[i] = a.values[rest % len].clone();
            rest /= len;
        }
        let explicit: Vec<usize> = (0..self.axes.len())
            .filter(|&i| !self.axes[i].implicit)
            .collect();
        match self.mode {
            Mode::Grid => {
                for &i in explicit.iter().rev() {
                    let len = self.axes[i].values.len().max(1);
                    values[i] = self.axes[i].values[rest % len].clone();
                    rest /= len;
                }
            }
            Mode::Zip => {
                for &i in &explicit {
                    values[i] = self.axes[i].values[rest].clone();
                }
            }
        }
        Case { id, values }
    }

    /// The overrides of a case, `KEY=VALUE`, in the order they apply: the study's, then the
    /// case's axis values.
    #[must_use]
    pub fn case_sets(&self, case: &Case) -> Vec<String> {
        let mut s = self.sets.clone();
        for (a, v) in self.axes.iter().zip(&case.values) {
            s.push(format!("{}={v}", a.key));
        }
        s
    }

    /// The scenario of a case, as `railtrack run [SCENARIO] --set …` with
    /// [`Self::case_sets`] builds it.
    ///
    /// # Errors
    /// The scenario's refusal, with the case and its axis values.
    pub fn scenario(&self, case: &Case) -> Result<Scenario, StudyError> {
        let name = self
            .scenario_path
            .as_ref()
            .map_or_else(|| "paper2016".to_string(), |p| p.display().to_string());
        Scenario::from_toml_layers(self.scenario_text.as_deref(), &name, &self.case_sets(case))
            .map_err(|e| {
                StudyError(format!(
                    "{}: case {} ({}): {e}",
                    self.source,
                    case.id,
                    self.describe(case)
                ))
            })
    }

    /// `key = value, …` of a case's axis values.
    #[must_use]
    pub fn describe(&self, case: &Case) -> String {
        self.axes
            .iter()
            .zip(&case.values)
            .map(|(a, v)| format!("{} = {}", a.key, axis_text(v)))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// CRC-32C of everything that decides the cases' numbers: the resolved base scenario,
    /// the overrides, the axes, the mode and the crate's version. A case file of another
    /// fingerprint is not part of this study.
    #[must_use]
    pub fn fingerprint(&self) -> u32 {
        self.fingerprint
    }

    fn compute_fingerprint(&self, base: &Scenario) -> u32 {
        let mut text = String::new();
        text.push_str(env!("CARGO_PKG_VERSION"));
        text.push('\n');
        text.push_str(self.scenario_text.as_deref().unwrap_or(PAPER2016_TOML));
        text.push('\n');
        text.push_str(&base.to_toml());
        for s in &self.sets {
            text.push_str(s);
            text.push('\n');
        }
        text.push_str(if self.mode == Mode::Zip {
            "zip\n"
        } else {
            "grid\n"
        });
        for a in &self.axes {
            text.push_str(&a.key);
            for v in &a.values {
                text.push(' ');
                text.push_str(&v.to_string());
            }
            text.push('\n');
        }
        crate::codec::crc32c(text.as_bytes())
    }
}

/// The key of a `KEY=VALUE` override.
fn set_key(s: &str) -> &str {
    s.split_once('=').map_or(s, |(k, _)| k).trim()
}

/// `[set]` entries as `KEY=VALUE`; nested tables (`[set.solver] dt_s = …`) give dotted keys.
pub(crate) fn flatten_sets(t: &toml::Table, prefix: &str, out: &mut Vec<String>) {
    for (k, v) in t {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(inner) => flatten_sets(inner, &key, out),
            _ => out.push(format!("{key}={v}")),
        }
    }
}

fn lookup<'a>(t: &'a toml::Table, key: &str) -> Option<&'a toml::Value> {
    let mut parts = key.split('.');
    let mut v = t.get(parts.next()?)?;
    for p in parts {
        v = v.as_table()?.get(p)?;
    }
    Some(v)
}

/// `mode`, `keep_histories` and the `[set]` overrides of a study table (`name` checked).
fn study_options(
    table: &toml::Table,
    source: &str,
) -> Result<(Mode, bool, Vec<String>), StudyError> {
    let mode = match table.get("mode") {
        None => Mode::Grid,
        Some(toml::Value::String(s)) if s == "grid" => Mode::Grid,
        Some(toml::Value::String(s)) if s == "zip" => Mode::Zip,
        Some(v) => return err(format!("{source}: mode = {v}: must be \"grid\" or \"zip\"")),
    };
    let keep_histories = match table.get("keep_histories") {
        None => false,
        Some(toml::Value::Boolean(b)) => *b,
        Some(v) => {
            return err(format!(
                "{source}: keep_histories = {v}: must be true or false"
            ))
        }
    };
    if let Some(v) = table.get("name") {
        if !v.is_str() {
            return err(format!("{source}: name = {v}: must be a string"));
        }
    }
    let mut sets = Vec::new();
    match table.get("set") {
        None => {}
        Some(toml::Value::Table(t)) => flatten_sets(t, "", &mut sets),
        Some(v) => {
            return err(format!(
                "{source}: set = {v}: must be a table of scenario keys, e.g. [set] \"solver.duration_s\" = 0.5"
            ))
        }
    }
    Ok((mode, keep_histories, sets))
}

/// No axis is also set for every case on the command line; zipped axes have one length.
fn check_axes(
    axes: &[Axis],
    mode: Mode,
    cli_sets: &[String],
    source: &str,
) -> Result<(), StudyError> {
    for a in axes {
        if let Some(s) = cli_sets.iter().find(|s| set_key(s) == a.key) {
            return err(format!(
                "--set {s}: {} is an axis of {source}; an axis key cannot be set for every case",
                a.key
            ));
        }
    }
    if mode == Mode::Zip && axes.len() > 1 {
        let n = axes[0].values.len();
        if let Some((i, a)) = axes.iter().enumerate().find(|(_, a)| a.values.len() != n) {
            return err(format!(
                "{source}: axis[{i}] ({}) has {} values and axis[0] ({}) has {n}: with mode = \"zip\" every axis has the same number of values",
                a.key,
                a.values.len(),
                axes[0].key
            ));
        }
    }
    Ok(())
}

fn parse_axes(table: &toml::Table, source: &str) -> Result<Vec<Axis>, StudyError> {
    let list = match table.get("axis") {
        None => return Ok(Vec::new()),
        Some(toml::Value::Array(a)) => a,
        Some(v) => {
            return err(format!(
                "{source}: axis = {v}: must be an array of tables, each [[axis]] with a key and values or a range"
            ))
        }
    };
    let mut axes: Vec<Axis> = Vec::new();
    for (i, a) in list.iter().enumerate() {
        let t = table_of(
            a,
            &format!("{source}: axis[{i}]"),
            &["key", "values", "range"],
            "an axis has key, and values or range",
        )?;
        let key = match t.get("key") {
            Some(toml::Value::String(s))
                if !s.is_empty() && s.split('.').all(|p| !p.is_empty()) =>
            {
                s.clone()
            }
            Some(v) => {
                return err(format!(
                "{source}: axis[{i}].key = {v}: must be a scenario key such as \"run.speeds_kmh\""
            ))
            }
            None => return err(format!("{source}: axis[{i}] has no key")),
        };
        if let Some(j) = axes.iter().position(|b| b.key == key) {
            return err(format!(
                "{source}: axis[{i}].key = \"{key}\" is also axis[{j}]: each key is one axis"
            ));
        }
        let values = match (t.get("values"), t.get("range")) {
            (Some(_), Some(_)) => {
                return err(format!(
                    "{source}: axis[{i}] ({key}) has both values and range: give one"
                ))
            }
            (None, None) => {
                return err(format!(
                    "{source}: axis[{i}] ({key}) has neither values nor range"
                ))
            }
            (Some(toml::Value::Array(v)), None) if !v.is_empty() => v.clone(),
            (Some(v), None) => {
                return err(format!(
                    "{source}: axis[{i}].values = {v}: must be a non-empty array"
                ))
            }
            (None, Some(r)) => range_values(r, &format!("{source}: axis[{i}].range"))?,
        };
        axes.push(Axis {
            key,
            values,
            implicit: false,
        });
    }
    Ok(axes)
}

/// `v` as a table whose keys are all `allowed`; `at` names it in messages, `has` says what
/// it holds.
fn table_of<'a>(
    v: &'a toml::Value,
    at: &str,
    allowed: &[&str],
    has: &str,
) -> Result<&'a toml::Table, StudyError> {
    let Some(t) = v.as_table() else {
        return err(format!("{at} = {v}: must be a table; {has}"));
    };
    if let Some(k) = t.keys().find(|k| !allowed.contains(&k.as_str())) {
        return err(format!("{at}.{k}: unknown key; {has}"));
    }
    Ok(t)
}

/// The values of `range = { from, to, step }` (inclusive; step 1 unless given): integers
/// when all three are integers, else floats `from + k·step`.
fn range_values(r: &toml::Value, at: &str) -> Result<Vec<toml::Value>, StudyError> {
    let t = table_of(
        r,
        at,
        &["from", "to", "step"],
        "a range has from, to and step",
    )?;
    let get = |k: &str| -> Result<Option<&toml::Value>, StudyError> {
        match t.get(k) {
            None => Ok(None),
            Some(v @ (toml::Value::Integer(_) | toml::Value::Float(_))) => Ok(Some(v)),
            Some(v) => err(format!("{at}.{k} = {v}: must be a number")),
        }
    };
    let (Some(from), Some(to)) = (get("from")?, get("to")?) else {
        return err(format!("{at} needs from and to"));
    };
    let step = get("step")?;
    if let (
        toml::Value::Integer(a),
        toml::Value::Integer(b),
        None | Some(toml::Value::Integer(_)),
    ) = (from, to, step)
    {
        let s = step.and_then(toml::Value::as_integer).unwrap_or(1);
        if s <= 0 {
            return err(format!("{at}.step = {s}: must be > 0"));
        }
        if b < a {
            return err(format!("{at}.to = {b}: must be ≥ from = {a}"));
        }
        let n = (b - a) / s + 1;
        if n as u128 > MAX_CASES as u128 {
            return err(format!("{at}: {n} values; at most {MAX_CASES}"));
        }
        return Ok((0..n).map(|k| toml::Value::Integer(a + k * s)).collect());
    }
    let f = |v: &toml::Value| v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
    let (a, b) = (f(from).unwrap_or(f64::NAN), f(to).unwrap_or(f64::NAN));
    let s = step.and_then(f).unwrap_or(1.0);
    if !(s > 0.0 && s.is_finite()) {
        return err(format!("{at}.step = {s:e}: must be a finite number > 0"));
    }
    if !(a.is_finite() && b.is_finite()) {
        return err(format!("{at}: from and to must be finite"));
    }
    if b < a {
        return err(format!("{at}.to = {b}: must be ≥ from = {a}"));
    }
    // The last value is `to` when it is within 1e-9 steps of the grid.
    let n = ((b - a) / s + 1e-9).floor() + 1.0;
    if n > MAX_CASES as f64 {
        return err(format!("{at}: {n} values; at most {MAX_CASES}"));
    }
    Ok((0..n as usize)
        .map(|k| toml::Value::Float(a + k as f64 * s))
        .collect())
}

/// An axis value as text in `cases.csv` and in messages: strings bare, one-element arrays
/// (a speed) as their element, everything else as TOML.
#[must_use]
pub fn axis_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        toml::Value::Array(a) if a.len() == 1 => axis_text(&a[0]),
        toml::Value::Float(f) => num(*f),
        other => other.to_string(),
    }
}

/// An axis value as JSON (one-element arrays as their element).
#[must_use]
pub fn axis_json(v: &toml::Value) -> serde_json::Value {
    match v {
        toml::Value::String(s) => serde_json::Value::String(s.clone()),
        toml::Value::Integer(i) => serde_json::Value::from(*i),
        toml::Value::Float(f) => serde_json::Number::from_f64(*f)
            .map_or(serde_json::Value::Null, serde_json::Value::Number),
        toml::Value::Boolean(b) => serde_json::Value::Bool(*b),
        toml::Value::Array(a) if a.len() == 1 => axis_json(&a[0]),
        toml::Value::Array(a) => serde_json::Value::Array(a.iter().map(axis_json).collect()),
        other => serde_json::Value::String(other.to_string()),
    }
}

/// One finished case: what its file holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaseRecord {
    /// [`CASE_FORMAT`].
    pub format: String,
    /// The case's index.
    pub case_id: usize,
    /// [`Study::fingerprint`] of the study it belongs to.
    pub study_fingerprint: u32,
    /// Its overrides, `KEY=VALUE`, in the order they applied.
    pub sets: Vec<String>,
    /// Its `summary.json` entry.
    pub summary: RunSummary,
}

/// Path of a case's file in a study directory.
#[must_use]
pub fn case_path(out: &Path, id: usize) -> PathBuf {
    out.join("cases").join(format!("case-{id:06}.json"))
}

/// Writes `bytes` to `path` atomically: a temporary file in the same directory, then a rename.
///
/// # Errors
/// I/O errors, with the path.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), StudyError> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let io = |e: std::io::Error| StudyError(format!("cannot write {}: {e}", path.display()));
    {
        use std::io::Write as _;
        let mut f = std::fs::File::create(&tmp).map_err(io)?;
        f.write_all(bytes).map_err(io)?;
        f.sync_all().map_err(io)?;
    }
    std::fs::rename(&tmp, path).map_err(io)
}

/// Reads the finished cases of `study` in `out`: a map from case index to record.
///
/// # Errors
/// A case file that cannot be read or parsed, or that belongs to another study (another
/// fingerprint or other overrides): the file and the difference.
pub fn finished_cases(
    study: &Study,
    out: &Path,
) -> Result<BTreeMap<usize, CaseRecord>, StudyError> {
    let mut done = BTreeMap::new();
    let dir = out.join("cases");
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return Ok(done);
    };
    let n = study.n_cases();
    for e in entries.flatten() {
        let p = e.path();
        let name = e.file_name().to_string_lossy().into_owned();
        if !(name.starts_with("case-") && name.ends_with(".json")) {
            continue;
        }
        let text = std::fs::read_to_string(&p)
            .map_err(|e| StudyError(format!("cannot read {}: {e}", p.display())))?;
        let rec: CaseRecord = serde_json::from_str(&text).map_err(|e| {
            StudyError(format!(
                "{}: not a case file of railtrack sweep: {e}",
                p.display()
            ))
        })?;
        if rec.format != CASE_FORMAT {
            return err(format!(
                "{}: format = {:?}; this railtrack reads {CASE_FORMAT:?}",
                p.display(),
                rec.format
            ));
        }
        if rec.case_id >= n || case_path(out, rec.case_id) != p {
            return err(format!(
                "{}: case_id = {} does not belong here (the study has cases 0..{})",
                p.display(),
                rec.case_id,
                n
            ));
        }
        let expect = study.case_sets(&study.case(rec.case_id));
        if rec.study_fingerprint != study.fingerprint() || rec.sets != expect {
            return err(format!(
                "{}: written by another study (fingerprint {:08x}, this study's is {:08x}); finish it with its own study file, or choose another --out",
                p.display(),
                rec.study_fingerprint,
                study.fingerprint()
            ));
        }
        done.insert(rec.case_id, rec);
    }
    Ok(done)
}

/// What [`run_study`] did.
#[derive(Debug, Clone)]
pub struct StudyOutcome {
    /// Every finished case (those of earlier runs with `resume`, and this run's), by index.
    pub records: Vec<CaseRecord>,
    /// Cases run by this call.
    pub ran: usize,
    /// Cases found finished in the directory.
    pub resumed: usize,
    /// Cases that failed: index and message (they have no file; `resume` runs them again).
    pub failures: Vec<(usize, String)>,
    /// Wall-clock time of this call, s.
    pub wall_time_s: f64,
}

/// Options of [`run_study`].
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Worker threads (≥ 1).
    pub workers: usize,
    /// Keep the cases already in the directory and run only the missing ones.
    pub resume: bool,
}

/// Opens a study directory: creates it, removes temporaries of a stopped run and reads the
/// finished cases. Without `resume`, a directory that holds cases is refused.
///
/// # Errors
/// A directory that cannot be created; cases without `resume`; case files of another study.
pub fn open_dir(
    study: &Study,
    out: &Path,
    resume: bool,
) -> Result<BTreeMap<usize, CaseRecord>, StudyError> {
    let cases_dir = out.join("cases");
    std::fs::create_dir_all(&cases_dir)
        .map_err(|e| StudyError(format!("cannot create {}: {e}", cases_dir.display())))?;
    remove_stale_temporaries(&cases_dir);
    let done = finished_cases(study, out)?;
    if !done.is_empty() && !resume {
        return err(format!(
            "{} already holds {} finished case(s) of a study: pass --resume to run only the missing ones, or choose another --out",
            out.display(),
            done.len()
        ));
    }
    Ok(done)
}

/// Writes a finished case's file atomically (a case computed elsewhere, e.g. on a cluster
/// worker).
///
/// # Errors
/// A record of another study (fingerprint, index or overrides), or an I/O error.
pub fn write_case(study: &Study, out: &Path, rec: &CaseRecord) -> Result<(), StudyError> {
    if rec.format != CASE_FORMAT
        || rec.study_fingerprint != study.fingerprint()
        || rec.case_id >= study.n_cases()
        || rec.sets != study.case_sets(&study.case(rec.case_id))
    {
        return err(format!(
            "case {} (fingerprint {:08x}) is not a case of {} (fingerprint {:08x})",
            rec.case_id,
            rec.study_fingerprint,
            study.source,
            study.fingerprint()
        ));
    }
    let text = serde_json::to_string_pretty(rec)
        .map_err(|e| StudyError(format!("cannot encode case {}: {e}", rec.case_id)))?;
    write_atomic(&case_path(out, rec.case_id), (text + "\n").as_bytes())
}

/// Rebuilds `cases.csv` and `statistics.json` from the case files in `out`, and returns the
/// finished cases by index.
///
/// # Errors
/// As [`finished_cases`], or an output that cannot be written.
pub fn finish_study(study: &Study, out: &Path) -> Result<Vec<CaseRecord>, StudyError> {
    let records: Vec<CaseRecord> = finished_cases(study, out)?.into_values().collect();
    let refs: Vec<&CaseRecord> = records.iter().collect();
    write_cases_csv(study, &refs, &out.join("cases.csv"))?;
    let st = statistics(study, &refs);
    let text = serde_json::to_string_pretty(&st.to_json())
        .map_err(|e| StudyError(format!("cannot encode statistics.json: {e}")))?;
    write_atomic(&out.join("statistics.json"), (text + "\n").as_bytes())?;
    Ok(records)
}

/// Runs the cases of `study` that `out` does not hold yet on `workers` threads, writing each
/// case's file (and, with `keep_histories`, its `history.csv`) as it finishes; then writes
/// `cases.csv` and `statistics.json` ([`finish_study`]). `progress(done, total)` is called on
/// the calling thread after every case; `cases.csv` is also rewritten at most once a second
/// while the study runs.
///
/// # Errors
/// As [`open_dir`] and [`finish_study`].
pub fn run_study(
    study: &Study,
    out: &Path,
    opts: &RunOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<StudyOutcome, StudyError> {
    let started = Instant::now();
    if opts.workers == 0 {
        return err("workers = 0: must be ≥ 1");
    }
    let mut done = open_dir(study, out, opts.resume)?;
    let resumed = done.len();
    let total = study.n_cases();
    let pending: Vec<usize> = (0..total).filter(|id| !done.contains_key(id)).collect();
    let next = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let mut failures = Vec::new();
    let (tx, rx) = mpsc::channel::<(usize, Result<CaseRecord, String>)>();
    let workers = opts.workers.min(pending.len()).max(1);
    progress(done.len(), total);
    std::thread::scope(|scope| {
        for _ in 0..workers {
            let tx = tx.clone();
            let (next, stop, pending) = (&next, &stop, &pending);
            scope.spawn(move || loop {
                if stop.load(Ordering::Relaxed) {
                    break;
                }
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some(&id) = pending.get(k) else { break };
                let r = run_and_write_case(study, out, id);
                if tx.send((id, r)).is_err() {
                    break;
                }
            });
        }
        drop(tx);
        let mut last_csv = Instant::now();
        for (id, r) in rx {
            match r {
                Ok(rec) => {
                    done.insert(id, rec);
                }
                Err(e) => failures.push((id, e)),
            }
            progress(done.len(), total);
            if last_csv.elapsed().as_secs_f64() >= 1.0 {
                let recs: Vec<&CaseRecord> = done.values().collect();
                if write_cases_csv(study, &recs, &out.join("cases.csv")).is_err() {
                    stop.store(true, Ordering::Relaxed);
                }
                last_csv = Instant::now();
            }
        }
    });
    failures.sort_by_key(|f| f.0);
    let records = finish_study(study, out)?;
    Ok(StudyOutcome {
        ran: records.len().saturating_sub(resumed),
        records,
        resumed,
        failures,
        wall_time_s: started.elapsed().as_secs_f64(),
    })
}

/// Runs `f(0) … f(n − 1)` on up to `workers` threads, each taking the next index as it comes
/// free (the sweep's scheduling), and returns the results in index order.
pub fn parallel_map<T: Send>(n: usize, workers: usize, f: &(dyn Fn(usize) -> T + Sync)) -> Vec<T> {
    let next = AtomicUsize::new(0);
    let (tx, rx) = mpsc::channel::<(usize, T)>();
    std::thread::scope(|scope| {
        for _ in 0..workers.clamp(1, n.max(1)) {
            let (tx, next) = (tx.clone(), &next);
            scope.spawn(move || loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                if k >= n || tx.send((k, f(k))).is_err() {
                    break;
                }
            });
        }
    });
    drop(tx);
    let mut out: Vec<(usize, T)> = rx.into_iter().collect();
    out.sort_by_key(|r| r.0);
    out.into_iter().map(|r| r.1).collect()
}

fn remove_stale_temporaries(dir: &Path) {
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with('.') && name.ends_with(".tmp") {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

/// Runs case `id` and writes its files; the error is the case's message.
fn run_and_write_case(study: &Study, out: &Path, id: usize) -> Result<CaseRecord, String> {
    let case = study.case(id);
    let (rec, run) = run_case(study, &case).map_err(|e| e.to_string())?;
    if study.keep_histories {
        let dir = out.join("cases").join(format!("case-{id:06}"));
        std::fs::create_dir_all(&dir)
            .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
        let tmp = dir.join(format!(".history.csv.{}.tmp", std::process::id()));
        crate::output::write_run_history(&tmp, &run)
            .map_err(|e| format!("cannot write {}: {e}", tmp.display()))?;
        let dst = dir.join("history.csv");
        std::fs::rename(&tmp, &dst).map_err(|e| format!("cannot write {}: {e}", dst.display()))?;
    }
    write_case(study, out, &rec).map_err(|e| e.0)?;
    Ok(rec)
}

/// Runs one case in-process, exactly as `railtrack run` runs its scenario at its speed.
///
/// # Errors
/// The scenario's refusal or the run's error, with the case.
pub fn run_case(study: &Study, case: &Case) -> Result<(CaseRecord, SpeedRun), StudyError> {
    let s = study.scenario(case)?;
    let speed = s.run.speeds_kmh[0];
    let run = run_speed(&s, speed, &mut |_, _| {})
        .map_err(|e| StudyError(format!("case {} ({}): {e}", case.id, study.describe(case))))?;
    let rec = CaseRecord {
        format: CASE_FORMAT.to_string(),
        case_id: case.id,
        study_fingerprint: study.fingerprint(),
        sets: study.case_sets(case),
        summary: run.summary.clone(),
    };
    Ok((rec, run))
}

/// The scalar `summary.json` quantities in `cases.csv` order (then the per-wheel maxima,
/// then `steps` and `wall_time_s`).
pub const SUMMARY_QUANTITIES: [&str; 11] = [
    "speed_kmh",
    "static_wheel_load_n",
    "max_rail_displacement_m",
    "max_rail_velocity_m_s",
    "max_rail_acceleration_m_s2",
    "max_contact_force_n",
    "min_contact_force_n",
    "loss_of_contact_s",
    "max_pad_force_n",
    "max_ballast_force_n",
    "max_rail_moment_n_m",
];

/// The `summary.json` quantities of a track with a bridge, in `cases.csv` after `wall_time_s`
/// when a case has them (blank in a case without them).
pub const BRIDGE_QUANTITIES: [&str; 7] = [
    "max_bridge_disp_m",
    "max_abs_bridge_acc_m_s2",
    "max_abs_bridge_acc_all_m_s2",
    "max_abs_bridge_acc_all_x_m",
    "max_abs_body_acc_m_s2",
    "max_ballast_force_all_n",
    "max_ballast_force_all_x_m",
];

/// A scalar quantity of a summary by its `summary.json` name (NaN for an unknown name, or one
/// the run has not).
#[must_use]
pub fn quantity(s: &RunSummary, name: &str) -> f64 {
    let opt = |v: Option<f64>| v.unwrap_or(f64::NAN);
    match name {
        "max_bridge_disp_m" => opt(s.max_bridge_disp_m),
        "max_abs_bridge_acc_m_s2" => opt(s.max_abs_bridge_acc_m_s2),
        "max_abs_bridge_acc_all_m_s2" => opt(s.max_abs_bridge_acc_all_m_s2),
        "max_abs_bridge_acc_all_x_m" => opt(s.max_abs_bridge_acc_all_x_m),
        "max_abs_body_acc_m_s2" => opt(s.max_abs_body_acc_m_s2),
        "max_ballast_force_all_n" => opt(s.max_ballast_force_all_n),
        "max_ballast_force_all_x_m" => opt(s.max_ballast_force_all_x_m),
        "speed_kmh" => s.speed_kmh,
        "static_wheel_load_n" => s.static_wheel_load_n,
        "max_rail_displacement_m" => s.max_rail_displacement_m,
        "max_rail_velocity_m_s" => s.max_rail_velocity_m_s,
        "max_rail_acceleration_m_s2" => s.max_rail_acceleration_m_s2,
        "max_contact_force_n" => s.max_contact_force_n,
        "min_contact_force_n" => s.min_contact_force_n,
        "loss_of_contact_s" => s.loss_of_contact_s,
        "max_pad_force_n" => s.max_pad_force_n,
        "max_ballast_force_n" => s.max_ballast_force_n,
        "max_rail_moment_n_m" => s.max_rail_moment_n_m,
        "steps" => s.steps as f64,
        "wall_time_s" => s.wall_time_s,
        _ => f64::NAN,
    }
}

/// A number in its shortest round-trip text: plain for moderate magnitudes, with an exponent
/// below 1e-4 and from 1e15 on.
fn num(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || x.is_nan() || (1e-4..1e15).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The quantities of each rail's peaks in a summary ([`crate::sim::RailPeaks`]).
const RAIL_QUANTITIES: [&str; 4] = [
    "max_contact_force_n",
    "max_rail_disp_contact_m",
    "max_abs_rail_lat_disp_contact_m",
    "max_abs_rail_roll_contact_rad",
];

/// Quantity `name` of one rail's peaks (`None`: not on this track).
fn rail_quantity(p: &crate::sim::RailPeaks, name: &str) -> Option<f64> {
    match name {
        "max_contact_force_n" => Some(p.max_contact_force_n),
        "max_rail_disp_contact_m" => Some(p.max_rail_disp_contact_m),
        "max_abs_rail_lat_disp_contact_m" => p.max_abs_rail_lat_disp_contact_m,
        "max_abs_rail_roll_contact_rad" => p.max_abs_rail_roll_contact_rad,
        _ => None,
    }
}

/// The rail columns of `cases.csv`: `(k, quantity)` for every rail position `k` and quantity
/// that some case has.
fn rail_columns(records: &[&CaseRecord]) -> Vec<(usize, &'static str)> {
    let n = records
        .iter()
        .map(|r| r.summary.rails.len())
        .max()
        .unwrap_or(0);
    (0..n)
        .flat_map(|k| RAIL_QUANTITIES.iter().map(move |&f| (k, f)))
        .filter(|&(k, f)| {
            records.iter().any(|r| {
                r.summary
                    .rails
                    .get(k)
                    .and_then(|p| rail_quantity(p, f))
                    .is_some()
            })
        })
        .collect()
}

/// Writes `cases.csv` atomically: `case_id`, one column per axis (named by its key), the
/// [`SUMMARY_QUANTITIES`], `max_contact_force_per_wheel_n[j]` for every wheel, `steps` and
/// `wall_time_s`, the bridge quantities of a track with a bridge, and `rails[k].<quantity>` of
/// each rail's peaks; numbers in their shortest round-trip form.
///
/// # Errors
/// I/O errors, with the path.
pub fn write_cases_csv(
    study: &Study,
    records: &[&CaseRecord],
    path: &Path,
) -> Result<(), StudyError> {
    let wheels = records
        .iter()
        .map(|r| r.summary.max_contact_force_per_wheel_n.len())
        .max()
        .unwrap_or(0);
    let mut head: Vec<String> = vec!["case_id".into()];
    head.extend(study.axes.iter().map(|a| csv_field(&a.key)));
    head.extend(SUMMARY_QUANTITIES.iter().map(|q| (*q).to_string()));
    head.extend((0..wheels).map(|j| format!("max_contact_force_per_wheel_n[{j}]")));
    head.push("steps".into());
    head.push("wall_time_s".into());
    let extra: Vec<&str> = BRIDGE_QUANTITIES
        .iter()
        .copied()
        .filter(|q| records.iter().any(|r| quantity(&r.summary, q).is_finite()))
        .collect();
    head.extend(extra.iter().map(|q| (*q).to_string()));
    let rails = rail_columns(records);
    head.extend(rails.iter().map(|(k, f)| format!("rails[{k}].{f}")));
    let mut text = head.join(",");
    text.push('\n');
    for r in records {
        let case = study.case(r.case_id);
        let mut row: Vec<String> = vec![r.case_id.to_string()];
        row.extend(case.values.iter().map(|v| csv_field(&axis_text(v))));
        row.extend(
            SUMMARY_QUANTITIES
                .iter()
                .map(|q| num(quantity(&r.summary, q))),
        );
        let w = &r.summary.max_contact_force_per_wheel_n;
        row.extend((0..wheels).map(|j| w.get(j).map_or_else(String::new, |&v| num(v))));
        row.push(r.summary.steps.to_string());
        row.push(num(r.summary.wall_time_s));
        for q in &extra {
            let v = quantity(&r.summary, q);
            row.push(if v.is_finite() { num(v) } else { String::new() });
        }
        for &(k, f) in &rails {
            let v = r.summary.rails.get(k).and_then(|p| rail_quantity(p, f));
            row.push(v.map_or_else(String::new, num));
        }
        text.push_str(&row.join(","));
        text.push('\n');
    }
    write_atomic(path, text.as_bytes())
}
