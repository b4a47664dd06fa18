//! Statistics of a study: one group per combination of the axes other than the seed, and per
//! quantity the mean, the sample standard deviation, the extremes and percentiles over the
//! group's cases.

use super::{axis_json, quantity, CaseRecord, Study, SEED_KEY};

/// The quantities of `statistics.json` (`summary.json` names).
pub const STAT_QUANTITIES: [&str; 9] = [
    "max_contact_force_n",
    "min_contact_force_n",
    "loss_of_contact_s",
    "max_rail_displacement_m",
    "max_rail_velocity_m_s",
    "max_rail_acceleration_m_s2",
    "max_pad_force_n",
    "max_ballast_force_n",
    "max_rail_moment_n_m",
];

/// Statistics of one quantity over a group's cases.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuantityStats {
    /// Arithmetic mean.
    pub mean: f64,
    /// Sample standard deviation (divisor n − 1); NaN (JSON null) for one case.
    pub std: f64,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// 5th percentile.
    pub p05: f64,
    /// Median.
    pub p50: f64,
    /// 95th percentile.
    pub p95: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.85th percentile: the statistical limit of vehicle acceptance (EN 14363 takes the
    /// 99.85 % value of a force). With fewer than 667 cases it lies between the two largest
    /// values (no extrapolation).
    pub p99_85: f64,
}

/// Percentile `p` (0 ≤ p ≤ 1) of ascending `sorted` values by linear interpolation between
/// order statistics at rank `(n − 1)·p` (Hyndman & Fan's definition 7, numpy's default).
/// NaN for no values.
#[must_use]
pub fn percentile(sorted: &[f64], p: f64) -> f64 {
    let n = sorted.len();
    if n == 0 {
        return f64::NAN;
    }
    let h = (n - 1) as f64 * p.clamp(0.0, 1.0);
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(n - 1);
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

impl QuantityStats {
    /// Statistics of `values` (NaN values are left out; all NaN for none left).
    #[must_use]
    pub fn of(values: &[f64]) -> Self {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| !x.is_nan()).collect();
        v.sort_by(f64::total_cmp);
        let n = v.len();
        let mean = if n == 0 {
            f64::NAN
        } else {
            v.iter().sum::<f64>() / n as f64
        };
        let std = if n < 2 {
            f64::NAN
        } else {
            (v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1) as f64).sqrt()
        };
        Self {
            mean,
            std,
            min: v.first().copied().unwrap_or(f64::NAN),
            max: v.last().copied().unwrap_or(f64::NAN),
            p05: percentile(&v, 0.05),
            p50: percentile(&v, 0.5),
            p95: percentile(&v, 0.95),
            p99: percentile(&v, 0.99),
            p99_85: percentile(&v, 0.9985),
        }
    }

    fn to_json(self) -> serde_json::Value {
        let num = |x: f64| {
            serde_json::Number::from_f64(x)
                .map_or(serde_json::Value::Null, serde_json::Value::Number)
        };
        serde_json::json!({
            "mean": num(self.mean),
            "std": num(self.std),
            "min": num(self.min),
            "max": num(self.max),
            "p05": num(self.p05),
            "p50": num(self.p50),
            "p95": num(self.p95),
            "p99": num(self.p99),
            "p99_85": num(self.p99_85),
        })
    }
}

/// One group: the cases that share the values of every axis but the seed.
#[derive(Debug, Clone, PartialEq)]
pub struct Group {
    /// The group's axis values (key, value), the seed axis left out, in axis order.
    pub axes: Vec<(String, toml::Value)>,
    /// The group's cases, by index.
    pub case_ids: Vec<usize>,
    /// Per [`STAT_QUANTITIES`] entry, its statistics.
    pub quantities: Vec<(String, QuantityStats)>,
}

/// The groups of a study, in order of their first case.
#[derive(Debug, Clone, PartialEq)]
pub struct Statistics {
    /// Groups.
    pub groups: Vec<Group>,
}

impl Statistics {
    /// `statistics.json`: `{"groups": [{"axes": {KEY: VALUE}, "n": N, QUANTITY: {"mean",
    /// "std", "min", "max", "p05", "p50", "p95", "p99", "p99_85"}, …}, …]}`.
    #[must_use]
    pub fn to_json(&self) -> serde_json::Value {
        let groups: Vec<serde_json::Value> = self
            .groups
            .iter()
            .map(|g| {
                let mut m = serde_json::Map::new();
                let axes: serde_json::Map<String, serde_json::Value> = g
                    .axes
                    .iter()
                    .map(|(k, v)| (k.clone(), axis_json(v)))
                    .collect();
                m.insert("axes".into(), serde_json::Value::Object(axes));
                m.insert("n".into(), serde_json::Value::from(g.case_ids.len()));
                for (q, s) in &g.quantities {
                    m.insert(q.clone(), s.to_json());
                }
                serde_json::Value::Object(m)
            })
            .collect();
        serde_json::json!({ "groups": groups })
    }
}

/// Groups the finished cases over the seed axis and takes the statistics of every
/// [`STAT_QUANTITIES`] entry in each group.
#[must_use]
pub fn statistics(study: &Study, records: &[&CaseRecord]) -> Statistics {
    let keep: Vec<usize> = (0..study.axes.len())
        .filter(|&i| study.axes[i].key != SEED_KEY)
        .collect();
    let mut groups: Vec<Group> = Vec::new();
    let mut members: Vec<Vec<&CaseRecord>> = Vec::new();
    for r in records {
        let case = study.case(r.case_id);
        let axes: Vec<(String, toml::Value)> = keep
            .iter()
            .map(|&i| (study.axes[i].key.clone(), case.values[i].clone()))
            .collect();
        if let Some(k) = groups.iter().position(|g| g.axes == axes) {
            groups[k].case_ids.push(r.case_id);
            members[k].push(r);
        } else {
            groups.push(Group {
                axes,
                case_ids: vec![r.case_id],
                quantities: Vec::new(),
            });
            members.push(vec![r]);
        }
    }
    for (g, m) in groups.iter_mut().zip(&members) {
        g.quantities = STAT_QUANTITIES
            .iter()
            .map(|q| {
                let v: Vec<f64> = m.iter().map(|r| quantity(&r.summary, q)).collect();
                ((*q).to_string(), QuantityStats::of(&v))
            })
            .collect();
    }
    Statistics { groups }
}
