//! Every key of a resolved scenario with its value, unit, the rule validation checks it by and
//! where its default comes from (`railtrack scenario keys`).
//!
//! The values are the scenario's own ([`Scenario::to_toml`]); the rules are those that
//! [`Scenario::validate`] applies to this scenario (recorded while it runs, so the list says
//! what the code checks, not a copy of it); the sources are the comments of the embedded
//! `paper2016` file above each of its keys, and for the built-in defaults of keys that file
//! does not set, the reference or guide chapter that gives them.

use super::{Scenario, PAPER2016_TOML};

/// One key of a scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct KeyInfo {
    /// Dotted key, e.g. `track.rail.youngs_modulus_pa` (`track.bridge[0].start_m` in arrays).
    pub key: String,
    /// Its value in the scenario, as TOML.
    pub value: String,
    /// Unit, from the key's suffix (empty for numbers without one and for text).
    pub unit: &'static str,
    /// The rule validation checks it by in this scenario (empty: none of its own, or only
    /// together with other keys).
    pub allowed: String,
    /// Where its default comes from.
    pub source: String,
}

/// Units by key suffix, longest first.
const UNITS: [(&str, &str); 24] = [
    ("_n_m_rad", "N·m/rad"),
    ("_nm_s_rad", "N·m·s/rad"),
    ("_ns_m2", "N·s/m²"),
    ("_n_m2", "N/m²"),
    ("_kg_m2", "kg·m²"),
    ("_kg_m", "kg/m"),
    ("_ns_m", "N·s/m"),
    ("_nm2", "N·m²"),
    ("_m_s2", "m/s²"),
    ("_n_m", "N/m"),
    ("_m_s", "m/s"),
    ("_kmh", "km/h"),
    ("_rad", "rad"),
    ("_m4", "m⁴"),
    ("_m3", "m³"),
    ("_m2", "m²"),
    ("_pa", "Pa"),
    ("_hz", "Hz"),
    ("_kg", "kg"),
    ("_us", "µs"),
    ("_ms", "ms"),
    ("_n", "N"),
    ("_s", "s"),
    ("_m", "m"),
];

/// The unit of a key from its name's suffix.
#[must_use]
pub fn unit_of(key: &str) -> &'static str {
    let name = key.rsplit('.').next().unwrap_or(key);
    UNITS
        .iter()
        .find(|(suffix, _)| name.ends_with(suffix))
        .map_or("", |(_, u)| u)
}

/// The sources of built-in defaults that the `paper2016` file does not set, by key prefix
/// (first match).
const BUILT_IN_SOURCES: [(&str, &str); 12] = [
    (
        "track.rail.lateral_",
        "60 kg/m rail: Zhai, Wang & Cai, Vehicle System Dynamics 47 (2009) 1349–1376 (guide: Static analysis, The 3-D track)",
    ),
    (
        "track.rail.torsion_",
        "60 kg/m rail: Zhai, Wang & Cai, Vehicle System Dynamics 47 (2009) 1349–1376 (guide: Static analysis, The 3-D track)",
    ),
    (
        "track.rail.polar_",
        "60 kg/m rail: Zhai, Wang & Cai, Vehicle System Dynamics 47 (2009) 1349–1376 (guide: Static analysis, The 3-D track)",
    ),
    (
        "track.rail.shear_centre",
        "60 kg/m rail: Zhai, Wang & Cai, Vehicle System Dynamics 47 (2009) 1349–1376 (guide: Static analysis, The 3-D track)",
    ),
    (
        "track.rail.head_height",
        "60 kg/m rail: Zhai, Wang & Cai, Vehicle System Dynamics 47 (2009) 1349–1376 (guide: Static analysis, The 3-D track)",
    ),
    (
        "track.pad.roll_",
        "fixed default: the default vertical pad spread over the 150 mm rail foot, k b²/12 (guide: Static analysis, The 3-D track)",
    ),
    (
        "track.pad.lateral_",
        "ballasted track: Zhai, Wang & Cai, Vehicle System Dynamics 47 (2009) 1349–1376 (guide: Static analysis, The 3-D track)",
    ),
    (
        "track.ballast.lateral_",
        "ballasted track: Zhai, Wang & Cai, Vehicle System Dynamics 47 (2009) 1349–1376 (guide: Static analysis, The 3-D track)",
    ),
    (
        "track.slab.",
        "CRTS slab: Zeng et al., Shock and Vibration 2014, 304219, Table 2 (guide: Bridges and slab track)",
    ),
    (
        "track.bridge",
        "no default: the deck's data (guide: Bridges and slab track)",
    ),
    (
        "vehicle.",
        "built-in default (guide: Vehicles)",
    ),
    (
        "irregularity.",
        "built-in default (guide: Rail irregularities)",
    ),
];

/// Where the default of `key` comes from: the comment above it in the `paper2016` file, else
/// [`BUILT_IN_SOURCES`], else the guide's chapter on scenario keys.
fn source_of(key: &str, comments: &[(String, String)]) -> String {
    if let Some((_, c)) = comments.iter().find(|(k, _)| k == key) {
        return format!("paper2016: {c}");
    }
    BUILT_IN_SOURCES
        .iter()
        .find(|(prefix, _)| key.starts_with(prefix))
        .map_or_else(
            || "built-in default (guide: Command line and scenario keys)".to_string(),
            |(_, s)| (*s).to_string(),
        )
}

/// The comment block directly above each key of a TOML text, joined into one line.
fn key_comments(text: &str) -> Vec<(String, String)> {
    let (mut table, mut block) = (String::new(), Vec::<&str>::new());
    let mut out = Vec::new();
    for line in text.lines().map(str::trim) {
        if let Some(c) = line.strip_prefix('#') {
            block.push(c.trim());
        } else if line.starts_with('[') {
            table = line.trim_matches(['[', ']']).to_string();
            block.clear();
        } else if let Some((k, _)) = line.split_once('=') {
            if !block.is_empty() {
                let key = if table.is_empty() {
                    k.trim().to_string()
                } else {
                    format!("{table}.{}", k.trim())
                };
                out.push((key, block.join(" ")));
            }
            block.clear();
        } else {
            block.clear();
        }
    }
    out
}

/// `key` without the index of an array of tables (`track.bridge[0].start_m` →
/// `track.bridge.start_m`).
fn without_index(key: &str) -> String {
    let mut out = String::with_capacity(key.len());
    let mut skipping = false;
    for c in key.chars() {
        match c {
            '[' => skipping = true,
            ']' => skipping = false,
            c if !skipping => out.push(c),
            _ => {}
        }
    }
    out
}

/// Every leaf of a TOML table as `(dotted key, value)`, arrays of tables by index.
fn leaves(prefix: &str, t: &toml::Table, out: &mut Vec<(String, toml::Value)>) {
    for (k, v) in t {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(sub) => leaves(&key, sub, out),
            toml::Value::Array(a) if a.iter().all(toml::Value::is_table) && !a.is_empty() => {
                for (i, e) in a.iter().enumerate() {
                    if let toml::Value::Table(sub) = e {
                        leaves(&format!("{key}[{i}]"), sub, out);
                    }
                }
            }
            _ => out.push((key, v.clone())),
        }
    }
}

impl Scenario {
    /// Every key of this scenario with its value, unit, rule and source.
    #[must_use]
    pub fn keys(&self) -> Vec<KeyInfo> {
        let table: toml::Table = toml::from_str(&self.to_toml()).unwrap_or_default();
        let mut flat = Vec::new();
        leaves("", &table, &mut flat);
        let rules = self.checked_rules();
        let comments = key_comments(PAPER2016_TOML);
        flat.into_iter()
            .map(|(key, v)| {
                let mut allowed: Vec<&str> = Vec::new();
                for (_, r) in rules.iter().filter(|(k, _)| *k == key) {
                    if !allowed.contains(&r.as_str()) {
                        allowed.push(r);
                    }
                }
                KeyInfo {
                    unit: if v.is_str() { "" } else { unit_of(&key) },
                    allowed: allowed.join("; "),
                    source: source_of(&without_index(&key), &comments),
                    value: v.to_string(),
                    key,
                }
            })
            .collect()
    }
}
