//! The settle file (`railtrack settle SETTLE.toml`): the track, the traffic and the law.
//!
//! ```toml
//! name = "abutment"
//! scenario = "../scenarios/bridge_transition.toml"  # relative to this file; absent: paper2016
//! [set]                                             # overrides of the scenario, as in a study
//! "solver.duration_s" = 1.2
//!
//! [[traffic]]
//! name = "passenger"
//! set = { "vehicle.kind" = "half-car", "run.speeds_kmh" = [200] }
//! passes_per_day = 120          # or axles_per_day
//!
//! [settlement]
//! law = "varandas"              # "varandas" | "li-selig" | "sato"
//! days = 7300                   # 20 years
//! cycle_days = 10               # the track is updated every 10 days
//! zone = [20.0, 60.0]           # the sleepers that settle, m
//! feedback = true               # false: the initial track's forces throughout (open loop)
//! outside = "follow"            # the track beyond the zone settles as its end sleepers
//! max_increment_m = 2e-4        # a cycle that would settle more is shortened
//! profile_days = [0, 365, 3650, 7300]
//! [settlement.varandas]         # the law's parameters (every one has a default)
//! alpha = 0.6
//! ```

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::law::{Law, LiSelig, PowerSum, Sato, Varandas};
use crate::scenario::Scenario;

/// A refused or unreadable settle file, or a failed run: the message names the file and key.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct SettleError(pub String);

fn err<T>(msg: impl Into<String>) -> Result<T, SettleError> {
    Err(SettleError(msg.into()))
}

/// How often a train runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Frequency {
    /// Axles per day (the train's passes are this over its axle count).
    AxlesPerDay(f64),
    /// Passes of the whole train per day.
    PassesPerDay(f64),
}

/// One train of the traffic (`[[traffic]]`).
#[derive(Debug, Clone, PartialEq)]
pub struct Traffic {
    /// Its name in outputs (`traffic[k]` without one).
    pub name: String,
    /// Its overrides of the base scenario, `KEY=VALUE`.
    pub sets: Vec<String>,
    /// How often it runs.
    pub frequency: Frequency,
    /// The scenario it runs (the base, its `[set]` and the train's overrides).
    pub scenario: Scenario,
}

/// The `[settlement]` table.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// The law, with its parameters.
    pub law: Law,
    /// The law's name as the file gives it.
    pub law_name: String,
    /// Days of traffic.
    pub days: f64,
    /// Days between two updates of the track.
    pub cycle_days: f64,
    /// The stretch whose sleepers settle, m.
    pub zone_m: (f64, f64),
    /// Whether each cycle runs on the settled track (`false`: the forces of the initial track
    /// throughout, as a post-processing of one run per train).
    pub feedback: bool,
    /// The days whose settlement profile `settlement_profile.png` draws.
    pub profile_days: Vec<f64>,
    /// What the track beyond the zone does (`settlement.outside`).
    pub outside: Outside,
    /// The largest settlement increment of one cycle, m (`settlement.max_increment_m`): a
    /// cycle whose traffic would settle a sleeper by more is shortened until it does not (the
    /// first passes over a fresh track settle it fastest).
    pub max_increment_m: f64,
}

/// Default of `settlement.max_increment_m`, m: the 0.2 mm after which ROSE's accumulation
/// model of Nasrollahi et al. runs the dynamics again.
pub const MAX_INCREMENT_M: f64 = 2e-4;

/// What the track beyond the zone's ends does (`settlement.outside`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Outside {
    /// `"follow"` (default): the sleepers beyond each end settle as the zone's end sleeper
    /// does, up to a bridge deck or the track's end, so that the zone's ends make no step.
    Follow,
    /// `"fixed"`: they do not settle (a step forms at each end of the zone).
    Fixed,
}

/// A parsed and checked settle file.
#[derive(Debug, Clone, PartialEq)]
pub struct Settle {
    /// The file's name in messages.
    pub source: String,
    /// `name` (the file's stem without one).
    pub name: String,
    /// The trains.
    pub traffic: Vec<Traffic>,
    /// `[settlement]`.
    pub settings: Settings,
    /// Sleepers that settle: indices on the line.
    pub sleepers: std::ops::Range<usize>,
    /// Sleeper spacing, m.
    pub spacing_m: f64,
    /// A hash of everything the results depend on (the texts of the settle and scenario
    /// files): a `--resume` into a directory of another settlement is refused.
    pub fingerprint: u64,
}

const TOP_KEYS: [&str; 5] = ["name", "scenario", "set", "traffic", "settlement"];
const SETTLEMENT_KEYS: [&str; 11] = [
    "law",
    "max_increment_m",
    "outside",
    "days",
    "cycle_days",
    "zone",
    "feedback",
    "profile_days",
    "varandas",
    "li_selig",
    "sato",
];

/// Most cycles a settlement runs (`days / cycle_days`).
pub const MAX_CYCLES: f64 = 100_000.0;

/// Everything a settlement is built from, as text: the settle file (its overrides applied)
/// and its scenario file. It serializes (JSON), so a cluster worker builds the same settlement
/// without reading a file ([`Settle::from_source`]).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SettleSource {
    /// The settle file's TOML text.
    pub text: String,
    /// Its name in messages (the path given).
    pub source: String,
    /// The file's stem (the settlement's name without `name`).
    pub stem: String,
    /// The scenario file's text (`None`: paper2016).
    pub scenario_text: Option<String>,
    /// Its name in messages.
    pub scenario_name: String,
}

impl SettleSource {
    /// Reads a settle file with `KEY=VALUE` overrides of its own keys (dotted, e.g.
    /// `settlement.feedback=false`; the value is TOML), and the scenario it names (relative to
    /// the file's folder).
    ///
    /// # Errors
    /// A file that cannot be read, or an override that is not `KEY=VALUE` with a TOML value.
    pub fn read(path: &Path, sets: &[String]) -> Result<Self, SettleError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| SettleError(format!("cannot read {}: {e}", path.display())))?;
        let source = path.display().to_string();
        let text = with_overrides(&text, &source, sets)?;
        let stem = path
            .file_stem()
            .map_or_else(|| "settle".into(), |s| s.to_string_lossy().into_owned());
        Self::from_toml(
            &text,
            &source,
            &stem,
            path.parent().unwrap_or(Path::new(".")),
        )
    }

    /// The source of a settle file given as text; its `scenario` is read from `base_dir`.
    ///
    /// # Errors
    /// A text that is not TOML, or a scenario that cannot be read.
    pub fn from_toml(
        text: &str,
        source: &str,
        stem: &str,
        base_dir: &Path,
    ) -> Result<Self, SettleError> {
        let table: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| SettleError(format!("{source}: {}", e.message())))?;
        let (scenario_text, scenario_name) = read_scenario(&table, source, base_dir)?;
        Ok(Self {
            text: text.to_string(),
            source: source.to_string(),
            stem: stem.to_string(),
            scenario_text,
            scenario_name,
        })
    }
}

impl Settle {
    /// Reads a settle file and the scenario it names (relative to the file's folder).
    ///
    /// # Errors
    /// A file that cannot be read, or anything [`Self::from_source`] refuses.
    pub fn load(path: &Path) -> Result<Self, SettleError> {
        Self::load_with(path, &[])
    }

    /// As [`Self::load`], with `KEY=VALUE` overrides of the settle file's own keys
    /// ([`SettleSource::read`]).
    ///
    /// # Errors
    /// As [`Self::load`], and a malformed override.
    pub fn load_with(path: &Path, sets: &[String]) -> Result<Self, SettleError> {
        Self::from_source(&SettleSource::read(path, sets)?)
    }

    /// Parses and checks a settle file from its text; a relative `scenario` is read from
    /// `base_dir`.
    ///
    /// # Errors
    /// As [`Self::from_source`].
    pub fn from_toml(
        text: &str,
        source: &str,
        stem: &str,
        base_dir: &Path,
    ) -> Result<Self, SettleError> {
        Self::from_source(&SettleSource::from_toml(text, source, stem, base_dir)?)
    }

    /// Parses and checks a settlement from its texts (no file is read). Every train's
    /// scenario is built and validated here, with the zone settled.
    ///
    /// # Errors
    /// The key, its value and what is allowed.
    pub fn from_source(src: &SettleSource) -> Result<Self, SettleError> {
        let source = src.source.as_str();
        let table: toml::Table = src
            .text
            .parse()
            .map_err(|e: toml::de::Error| SettleError(format!("{source}: {}", e.message())))?;
        unknown_keys(&table, &TOP_KEYS, source, "")?;
        let name = match table.get("name") {
            None => src.stem.clone(),
            Some(toml::Value::String(s)) => s.clone(),
            Some(v) => return err(format!("{source}: name = {v}: must be a string")),
        };
        let (scenario_text, scenario_name) = (src.scenario_text.clone(), src.scenario_name.clone());
        let text = src.text.as_str();
        let mut base_sets = Vec::new();
        match table.get("set") {
            None => {}
            Some(toml::Value::Table(t)) => crate::study::flatten_sets(t, "", &mut base_sets),
            Some(v) => {
                return err(format!(
                    "{source}: set = {v}: must be a table of scenario keys"
                ))
            }
        }
        let settings = parse_settings(&table, source)?;
        let traffic = parse_traffic(
            &table,
            source,
            scenario_text.as_deref(),
            &scenario_name,
            &base_sets,
        )?;
        let base = &traffic[0].scenario;
        let sleepers = zone_sleepers(base, &settings, source)?;
        for t in &traffic {
            check_train(t, &sleepers, source)?;
        }
        let fingerprint = fnv1a(&[text, scenario_text.as_deref().unwrap_or("paper2016")]);
        Ok(Self {
            source: source.to_string(),
            name,
            spacing_m: base.track.sleeper_spacing_m,
            traffic,
            settings,
            sleepers,
            fingerprint,
        })
    }

    /// The most cycles the settlement runs with cycles of `cycle_days` (more when the
    /// increment limit shortens some).
    #[must_use]
    pub fn n_cycles(&self) -> usize {
        (self.settings.days / self.settings.cycle_days - 1e-9).ceil() as usize
    }

    /// Position of zone sleeper `k` (its index in [`Self::sleepers`]), m.
    #[must_use]
    pub fn x_m(&self, k: usize) -> f64 {
        (self.sleepers.start + k) as f64 * self.spacing_m
    }

    /// Train `t`'s scenario on the track settled by `settlement_m` (one value per zone sleeper).
    ///
    /// # Errors
    /// A settlement the scenario refuses (it cannot be: the zone was checked).
    pub fn scenario_with(&self, t: usize, settlement_m: &[f64]) -> Result<Scenario, SettleError> {
        let mut s = self.traffic[t].scenario.clone();
        s.track.settlement_m = self.line_settlement(&s, settlement_m);
        s.validate()
            .map_err(|e| SettleError(format!("{}: traffic[{t}]: {e}", self.source)))?;
        Ok(s)
    }
}

impl Settle {
    /// The settlement of every sleeper of the line from the zone's (`settlement.outside`).
    pub(crate) fn line_settlement(&self, s: &Scenario, zone_m: &[f64]) -> Vec<f64> {
        let n = s.track.bays() + 1;
        let mut v = vec![0.0; n];
        v[self.sleepers.clone()].copy_from_slice(zone_m);
        if self.settings.outside == Outside::Follow {
            let sp = s.track.sleeper_spacing_m;
            let on_deck = |i: usize| {
                let x = i as f64 * sp;
                s.track
                    .bridges
                    .iter()
                    .any(|b| b.start_m <= x && x <= b.end_m())
            };
            let (first, last) = (zone_m[0], zone_m[zone_m.len() - 1]);
            for i in (0..self.sleepers.start).rev() {
                if on_deck(i) {
                    break;
                }
                v[i] = first;
            }
            for (i, item) in v.iter_mut().enumerate().skip(self.sleepers.end) {
                if on_deck(i) {
                    break;
                }
                *item = last;
            }
        }
        v
    }
}

/// The settle file's text with `KEY=VALUE` overrides of its keys applied.
fn with_overrides(text: &str, source: &str, sets: &[String]) -> Result<String, SettleError> {
    if sets.is_empty() {
        return Ok(text.to_string());
    }
    let mut table: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| SettleError(format!("{source}: {}", e.message())))?;
    for s in sets {
        let Some((key, value)) = s.split_once('=') else {
            return err(format!(
                "--set {s}: must be KEY=VALUE, e.g. settlement.feedback=false"
            ));
        };
        let parsed: toml::Table =
            format!("v = {value}")
                .parse()
                .map_err(|e: toml::de::Error| {
                    SettleError(format!("--set {s}: the value is not TOML: {}", e.message()))
                })?;
        let v = parsed
            .get("v")
            .cloned()
            .unwrap_or(toml::Value::Boolean(false));
        let parts: Vec<&str> = key.trim().split('.').collect();
        let mut t = &mut table;
        for p in &parts[..parts.len() - 1] {
            let entry = t
                .entry((*p).to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            let Some(inner) = entry.as_table_mut() else {
                return err(format!("--set {s}: `{p}` is not a table"));
            };
            t = inner;
        }
        t.insert(parts[parts.len() - 1].to_string(), v);
    }
    Ok(toml::to_string(&table).unwrap_or_default())
}

fn unknown_keys(
    t: &toml::Table,
    allowed: &[&str],
    source: &str,
    prefix: &str,
) -> Result<(), SettleError> {
    for k in t.keys() {
        if !allowed.contains(&k.as_str()) {
            return err(format!(
                "{source}: unknown key `{prefix}{k}`; allowed here: {}",
                allowed.join(", ")
            ));
        }
    }
    Ok(())
}

fn read_scenario(
    table: &toml::Table,
    source: &str,
    base_dir: &Path,
) -> Result<(Option<String>, String), SettleError> {
    match table.get("scenario") {
        None => Ok((None, "paper2016".into())),
        Some(toml::Value::String(s)) if !s.is_empty() => {
            let p = Path::new(s);
            let p = if p.is_relative() {
                base_dir.join(p)
            } else {
                p.to_path_buf()
            };
            let text = std::fs::read_to_string(&p).map_err(|e| {
                SettleError(format!(
                    "{source}: scenario = {s:?}: cannot read {}: {e}",
                    p.display()
                ))
            })?;
            Ok((Some(text), p.display().to_string()))
        }
        Some(v) => err(format!(
            "{source}: scenario = {v}: must be the path of a scenario file (a string)"
        )),
    }
}

fn number(
    t: &toml::Table,
    key: &str,
    source: &str,
    prefix: &str,
) -> Result<Option<f64>, SettleError> {
    match t.get(key) {
        None => Ok(None),
        Some(toml::Value::Float(f)) => Ok(Some(*f)),
        Some(toml::Value::Integer(i)) => Ok(Some(*i as f64)),
        Some(v) => err(format!("{source}: {prefix}{key} = {v}: must be a number")),
    }
}

fn parse_settings(table: &toml::Table, source: &str) -> Result<Settings, SettleError> {
    let Some(toml::Value::Table(s)) = table.get("settlement") else {
        return err(format!(
            "{source}: needs a [settlement] table (law, days, cycle_days, zone)"
        ));
    };
    unknown_keys(s, &SETTLEMENT_KEYS, source, "settlement.")?;
    let p = "settlement.";
    let days = number(s, "days", source, p)?.ok_or_else(|| {
        SettleError(format!(
            "{source}: settlement.days is missing (days of traffic, > 0)"
        ))
    })?;
    if !(days.is_finite() && days > 0.0) {
        return err(format!("{source}: settlement.days = {days}: must be > 0"));
    }
    let cycle_days = number(s, "cycle_days", source, p)?.unwrap_or(10.0);
    if !(cycle_days.is_finite() && cycle_days > 0.0 && cycle_days <= days) {
        return err(format!(
            "{source}: settlement.cycle_days = {cycle_days}: must be > 0 and ≤ settlement.days = {days}"
        ));
    }
    if days / cycle_days > MAX_CYCLES {
        return err(format!(
            "{source}: settlement.cycle_days = {cycle_days}: gives {} cycles over {days} days; at most {MAX_CYCLES}",
            (days / cycle_days).ceil()
        ));
    }
    let zone_m = parse_zone(s, source)?;
    let feedback = match s.get("feedback") {
        None => true,
        Some(toml::Value::Boolean(b)) => *b,
        Some(v) => {
            return err(format!(
                "{source}: settlement.feedback = {v}: must be true or false"
            ))
        }
    };
    let profile_days = parse_profile_days(s, days, source)?;
    let (law, law_name) = parse_law(s, source)?;
    let outside = match s.get("outside") {
        None => Outside::Follow,
        Some(toml::Value::String(v)) if v == "follow" => Outside::Follow,
        Some(toml::Value::String(v)) if v == "fixed" => Outside::Fixed,
        Some(v) => {
            return err(format!(
                "{source}: settlement.outside = {v}: must be \"follow\" or \"fixed\""
            ))
        }
    };
    let max_increment_m = number(s, "max_increment_m", source, p)?.unwrap_or(MAX_INCREMENT_M);
    in_range(
        source,
        "settlement.max_increment_m",
        max_increment_m,
        1e-6,
        1e-2,
        "m per cycle",
    )?;
    Ok(Settings {
        law,
        law_name,
        days,
        cycle_days,
        zone_m,
        feedback,
        profile_days,
        outside,
        max_increment_m,
    })
}

fn parse_zone(s: &toml::Table, source: &str) -> Result<(f64, f64), SettleError> {
    let zone_m = match s.get("zone") {
        Some(toml::Value::Array(a)) if a.len() == 2 => {
            let f = |v: &toml::Value| v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
            match (f(&a[0]), f(&a[1])) {
                (Some(a), Some(b)) => (a, b),
                _ => {
                    return err(format!(
                        "{source}: settlement.zone = {a:?}: must be [from_m, to_m]"
                    ))
                }
            }
        }
        Some(v) => {
            return err(format!(
                "{source}: settlement.zone = {v}: must be [from_m, to_m]"
            ))
        }
        None => {
            return err(format!(
                "{source}: settlement.zone is missing: [from_m, to_m], the sleepers that settle"
            ))
        }
    };
    Ok(zone_m)
}

fn parse_profile_days(s: &toml::Table, days: f64, source: &str) -> Result<Vec<f64>, SettleError> {
    match s.get("profile_days") {
        None => Ok([0.0, 0.1, 0.25, 0.5, 1.0]
            .iter()
            .map(|f| f * days)
            .collect()),
        Some(toml::Value::Array(a)) if !a.is_empty() => a
            .iter()
            .map(|v| {
                let d = v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
                match d {
                    Some(d) if (0.0..=days).contains(&d) => Ok(d),
                    _ => err(format!(
                        "{source}: settlement.profile_days: {v}: every day must be in [0, {days}]"
                    )),
                }
            })
            .collect(),
        Some(v) => err(format!(
            "{source}: settlement.profile_days = {v}: must be a list of days"
        )),
    }
}

/// Checks that `value` of `key` is in `[lo, hi]`; `why` says what the range stands for.
fn in_range(
    source: &str,
    key: &str,
    value: f64,
    lo: f64,
    hi: f64,
    why: &str,
) -> Result<(), SettleError> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(())
    } else {
        err(format!(
            "{source}: {key} = {value}: must be in [{lo}, {hi}] ({why})"
        ))
    }
}

fn parse_law(s: &toml::Table, source: &str) -> Result<(Law, String), SettleError> {
    let name = match s.get("law") {
        Some(toml::Value::String(n)) => n.clone(),
        Some(v) => {
            return err(format!(
                "{source}: settlement.law = {v}: must be \"varandas\", \"li-selig\" or \"sato\""
            ))
        }
        None => {
            return err(format!(
                "{source}: settlement.law is missing: \"varandas\", \"li-selig\" or \"sato\""
            ))
        }
    };
    let table = |k: &str| {
        s.get(k)
            .cloned()
            .unwrap_or(toml::Value::Table(toml::Table::new()))
    };
    for (k, law) in [
        ("varandas", "varandas"),
        ("li_selig", "li-selig"),
        ("sato", "sato"),
    ] {
        if s.contains_key(k) && name != law {
            return err(format!(
                "{source}: [settlement.{k}] is given but settlement.law = {name:?}"
            ));
        }
    }
    let law = match name.as_str() {
        "varandas" => {
            let v: Varandas = table("varandas").try_into().map_err(|e: toml::de::Error| {
                SettleError(format!("{source}: settlement.varandas: {}", e.message()))
            })?;
            check_varandas(&v, source)?;
            Law::Varandas(v, PowerSum::new(v.beta))
        }
        "li-selig" => {
            if !s.contains_key("li_selig") {
                return err(format!("{source}: settlement.law = \"li-selig\" needs [settlement.li_selig] with width_m, length_m and [[settlement.li_selig.layers]]"));
            }
            let l: LiSelig = table("li_selig").try_into().map_err(|e: toml::de::Error| {
                SettleError(format!("{source}: settlement.li_selig: {}", e.message()))
            })?;
            check_li_selig(&l, source)?;
            Law::LiSelig(l)
        }
        "sato" => {
            if !s.contains_key("sato") {
                return err(format!("{source}: settlement.law = \"sato\" needs [settlement.sato] with alpha, beta_m and gamma_m (the coefficients of a measured track: the law has no general values)"));
            }
            let v: Sato = table("sato").try_into().map_err(|e: toml::de::Error| {
                SettleError(format!("{source}: settlement.sato: {}", e.message()))
            })?;
            in_range(
                source,
                "settlement.sato.alpha",
                v.alpha,
                0.0,
                1.0,
                "per axle",
            )?;
            in_range(
                source,
                "settlement.sato.beta_m",
                v.beta_m,
                0.0,
                1e-6,
                "m per axle",
            )?;
            in_range(source, "settlement.sato.gamma_m", v.gamma_m, 0.0, 0.1, "m")?;
            Law::Sato(v)
        }
        other => {
            return err(format!(
            "{source}: settlement.law = {other:?}: must be \"varandas\", \"li-selig\" or \"sato\""
        ))
        }
    };
    Ok((law, name))
}

fn check_varandas(v: &Varandas, source: &str) -> Result<(), SettleError> {
    let k = |f: &str| format!("settlement.varandas.{f}");
    in_range(
        source,
        &k("alpha"),
        v.alpha,
        0.0,
        3.0,
        "the force exponent: 0.6 in Varandas 2014",
    )?;
    in_range(
        source,
        &k("beta"),
        v.beta,
        0.0,
        1.0,
        "the decay with the number of cycles: 0.82 in Varandas 2014",
    )?;
    in_range(
        source,
        &k("gamma_m"),
        v.gamma_m,
        1e-6,
        1.0,
        "the settlement of the reference test, m: 0.01 in Varandas 2014",
    )?;
    in_range(
        source,
        &k("n0"),
        v.n0,
        1.0,
        1e9,
        "the reference test's cycles: 10⁶",
    )?;
    in_range(
        source,
        &k("f0_n"),
        v.f0_n,
        1.0,
        1e7,
        "the reference test's amplitude, N: 50 kN",
    )?;
    in_range(
        source,
        &k("class_width_n"),
        v.class_width_n,
        1e-3,
        v.f0_n,
        "N, at most f0_n",
    )
}

fn check_li_selig(l: &LiSelig, source: &str) -> Result<(), SettleError> {
    let p = "settlement.li_selig";
    in_range(source, &format!("{p}.width_m"), l.width_m, 1e-3, 10.0, "m")?;
    in_range(
        source,
        &format!("{p}.length_m"),
        l.length_m,
        1e-3,
        10.0,
        "m",
    )?;
    if l.layers.is_empty() {
        return err(format!(
            "{source}: {p}.layers: needs at least one [[{p}.layers]]"
        ));
    }
    for (i, y) in l.layers.iter().enumerate() {
        let k = |f: &str| format!("{p}.layers[{i}].{f}");
        in_range(source, &k("thickness_m"), y.thickness_m, 1e-3, 100.0, "m")?;
        in_range(
            source,
            &k("unit_weight_n_m3"),
            y.unit_weight_n_m3,
            1e3,
            3e4,
            "N/m³",
        )?;
        in_range(
            source,
            &k("friction_angle_deg"),
            y.friction_angle_deg,
            0.0,
            60.0,
            "degrees",
        )?;
        in_range(source, &k("cohesion_pa"), y.cohesion_pa, 0.0, 1e7, "Pa")?;
        if y.friction_angle_deg == 0.0 && y.cohesion_pa == 0.0 {
            return err(format!(
                "{source}: {}: friction_angle_deg = 0 and cohesion_pa = 0 leave the layer no strength",
                k("soil")
            ));
        }
    }
    Ok(())
}

fn parse_traffic(
    table: &toml::Table,
    source: &str,
    scenario_text: Option<&str>,
    scenario_name: &str,
    base_sets: &[String],
) -> Result<Vec<Traffic>, SettleError> {
    let Some(toml::Value::Array(list)) = table.get("traffic") else {
        return err(format!(
            "{source}: needs at least one [[traffic]] (set = {{…}}, axles_per_day or passes_per_day)"
        ));
    };
    if list.is_empty() {
        return err(format!("{source}: needs at least one [[traffic]]"));
    }
    let mut out = Vec::new();
    for (k, v) in list.iter().enumerate() {
        let Some(t) = v.as_table() else {
            return err(format!("{source}: traffic[{k}] must be a table"));
        };
        let pre = format!("traffic[{k}].");
        unknown_keys(
            t,
            &["name", "set", "axles_per_day", "passes_per_day"],
            source,
            &pre,
        )?;
        let name = match t.get("name") {
            None => format!("traffic[{k}]"),
            Some(toml::Value::String(s)) => s.clone(),
            Some(v) => return err(format!("{source}: {pre}name = {v}: must be a string")),
        };
        let mut sets = Vec::new();
        match t.get("set") {
            None => {}
            Some(toml::Value::Table(s)) => crate::study::flatten_sets(s, "", &mut sets),
            Some(v) => {
                return err(format!(
                    "{source}: {pre}set = {v}: must be a table of scenario keys"
                ))
            }
        }
        if let Some(s) = sets.iter().find(|s| s.starts_with("track.")) {
            return err(format!(
                "{source}: {pre}set: {s}: a train cannot change the track (every train runs on the same settling track); set track keys in the scenario or the top-level [set]"
            ));
        }
        let frequency = match (
            number(t, "axles_per_day", source, &pre)?,
            number(t, "passes_per_day", source, &pre)?,
        ) {
            (Some(a), None) => Frequency::AxlesPerDay(a),
            (None, Some(p)) => Frequency::PassesPerDay(p),
            _ => {
                return err(format!(
                    "{source}: {pre}: give exactly one of axles_per_day and passes_per_day"
                ))
            }
        };
        let (Frequency::AxlesPerDay(f) | Frequency::PassesPerDay(f)) = frequency;
        if !(f.is_finite() && f > 0.0 && f <= 1e6) {
            return err(format!(
                "{source}: {pre}axles_per_day / passes_per_day = {f}: must be in (0, 10⁶]"
            ));
        }
        let mut all = base_sets.to_vec();
        all.extend(sets.iter().cloned());
        let scenario = Scenario::from_toml_layers(scenario_text, scenario_name, &all)
            .map_err(|e| SettleError(format!("{source}: {pre}set: {e}")))?;
        if scenario.run.speeds_kmh.len() != 1 {
            return err(format!(
                "{source}: {pre}: run.speeds_kmh = {:?}: a train runs at one speed (set \"run.speeds_kmh\" = [v])",
                scenario.run.speeds_kmh
            ));
        }
        out.push(Traffic {
            name,
            sets,
            frequency,
            scenario,
        });
    }
    Ok(out)
}

/// The sleepers of the zone, and a zone on the track, off the decks, on a track that can settle.
fn zone_sleepers(
    s: &Scenario,
    settings: &Settings,
    source: &str,
) -> Result<std::ops::Range<usize>, SettleError> {
    let (a, b) = settings.zone_m;
    let len = s.track.modelled_length_m();
    if !(a.is_finite() && b.is_finite() && 0.0 <= a && a < b && b <= len) {
        return err(format!(
            "{source}: settlement.zone = [{a}, {b}]: must lie on the track, 0 ≤ from_m < to_m ≤ {len} m"
        ));
    }
    for (i, d) in s.track.bridges.iter().enumerate() {
        if a <= d.end_m() && d.start_m <= b {
            return err(format!(
                "{source}: settlement.zone = [{a}, {b}]: overlaps the deck track.bridge[{i}] = [{}, {}] m, whose ballast rests on the deck; end the zone at the abutment",
                d.start_m,
                d.end_m()
            ));
        }
    }
    let sp = s.track.sleeper_spacing_m;
    let first = (a / sp - 1e-9).ceil() as usize;
    let last = (b / sp + 1e-9).floor() as usize;
    if last < first {
        return err(format!(
            "{source}: settlement.zone = [{a}, {b}]: holds no sleeper (spacing {sp} m)"
        ));
    }
    Ok(first..last + 1)
}

/// A train runs on a track that can settle, with the zone settled.
fn check_train(
    t: &Traffic,
    zone: &std::ops::Range<usize>,
    source: &str,
) -> Result<(), SettleError> {
    let mut s = t.scenario.clone();
    let mut v = vec![0.0; zone.end];
    v[zone.clone()].fill(1e-3);
    s.track.settlement_m = v;
    s.validate().map_err(|e| {
        SettleError(format!(
            "{source}: {}: this scenario cannot settle: {e}",
            t.name
        ))
    })
}

/// FNV-1a over the texts.
fn fnv1a(parts: &[&str]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in parts {
        for b in p.bytes().chain(std::iter::once(0)) {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}
