//! Settlement laws: the permanent settlement of the ballast (and the soil under it) at one
//! sleeper from the load cycles it carries, one cycle per axle passage with the peak ballast
//! force of that passage as its amplitude.
//!
//! - **Varandas** (Varandas, Hölscher & Silva 2014, *Settlement of ballasted track under
//!   traffic loading: application to transition zones*, Proc. IMechE Part F 228(3); its
//!   parameters are the defaults ROSE uses): the settlement of cycle `n` of amplitude `F̄ₙ` is
//!   `uₙ = γ/M ∫₀^F̄ₙ F^α (1/(h(F) + 1))^β dF`, with `h(F)` the number of earlier cycles of
//!   amplitude ≥ `F` and `M = F₀^{α+1}/(α+1) Σ_{n=1}^{N₀} n^{−β}` (so that `N₀` cycles of `F₀`
//!   settle `γ`). The sum over cycles does not depend on their order: with `C(F)` the number
//!   of all cycles of amplitude ≥ `F`, `S = γ/M ∫₀^∞ F^α Z(C(F)) dF`, `Z(c) = Σ_{n=1}^{c} n^{−β}`.
//!   The cycles are kept as a histogram of force classes ([`VarandasHistogram`]), each class at
//!   the largest amplitude it has seen, and `S` is that integral, exact on the histogram.
//! - **Li & Selig** (Li & Selig 1996, *Cumulative plastic deformation for fine-grained subgrade
//!   soils*, J. Geotech. Eng. 122(12); variable loading after Punetha, Nimbalkar & Khabbaz
//!   2020, the soil classes as ROSE has them): the plastic strain of a layer after `N` cycles
//!   of deviator ratio `r = σ_d/σ_s` is `ε_p = a r^m N^b` (in %). A change of load continues
//!   from the equivalent number of cycles `N_eq = (ε_p / (a r^m))^{1/b}` at the new ratio
//!   (strain hardening). The deviator ratio at mid-layer is the largest shear stress under a
//!   strip of width `B` carrying `F/(B L)` (Flamant's strip solution, its maximum under the
//!   strip's centre: `τ = p sin ψ / π`, `ψ = 2 atan(B / 2z)`), over the Mohr–Coulomb strength
//!   `σ'_v0 tan φ + c` at mid-layer (for φ = 0 the ratio of deviator stress to compressive
//!   strength that Li & Selig use).
//! - **Sato** (Sato 1995, *Japanese studies on deterioration of ballasted track*, Vehicle
//!   System Dynamics 24 sup1): `S(N) = γ (1 − e^{−αN}) + βN` after `N` axles, with constant
//!   coefficients as ROSE implements it; it does not depend on the forces.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Varandas' law: its parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Varandas {
    /// α, the force exponent (0.6).
    #[serde(default = "varandas_alpha")]
    pub alpha: f64,
    /// β, the decay with the number of cycles (0.82).
    #[serde(default = "varandas_beta")]
    pub beta: f64,
    /// γ, the settlement after `N₀` cycles of `F₀`, m (10 mm).
    #[serde(default = "varandas_gamma")]
    pub gamma_m: f64,
    /// N₀, the reference number of cycles (10⁶).
    #[serde(default = "varandas_n0")]
    pub n0: f64,
    /// F₀, the reference amplitude, N (50 kN).
    #[serde(default = "varandas_f0")]
    pub f0_n: f64,
    /// Width of the force classes of the histogram, N (100 N): the cycles of one class count at
    /// the largest amplitude the class has seen.
    #[serde(default = "varandas_class")]
    pub class_width_n: f64,
}

fn varandas_alpha() -> f64 {
    0.6
}
fn varandas_beta() -> f64 {
    0.82
}
fn varandas_gamma() -> f64 {
    0.01
}
fn varandas_n0() -> f64 {
    1e6
}
fn varandas_f0() -> f64 {
    50e3
}
fn varandas_class() -> f64 {
    100.0
}

impl Default for Varandas {
    fn default() -> Self {
        Self {
            alpha: varandas_alpha(),
            beta: varandas_beta(),
            gamma_m: varandas_gamma(),
            n0: varandas_n0(),
            f0_n: varandas_f0(),
            class_width_n: varandas_class(),
        }
    }
}

/// `Z(c) = Σ_{n=1}^{c} n^{−β}` for real `c ≥ 0` (linear between the integers), to round-off:
/// the first terms summed, the rest by Euler–Maclaurin to the sixth derivative.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PowerSum {
    beta: f64,
    /// `Σ_{n=1}^{K−1} n^{−β}` and the Euler–Maclaurin terms at `K` taken away.
    constant: f64,
}

/// Where the Euler–Maclaurin tail starts: its first neglected term is below 1e-16 of `Z`.
const POWER_SUM_DIRECT: usize = 32;

impl PowerSum {
    /// For the exponent `β ≥ 0`.
    #[must_use]
    pub fn new(beta: f64) -> Self {
        let k = POWER_SUM_DIRECT as f64;
        let head: f64 = (1..POWER_SUM_DIRECT)
            .map(|n| (n as f64).powf(-beta))
            .sum::<f64>();
        // Σ_{n=K}^{N} f(n) = I(N) − I(K) + (f(K) + f(N))/2 + T(N) − T(K), with the antiderivative
        // I and the Bernoulli terms T; `constant` holds everything at K.
        let constant = head - Self::integral(beta, k) + 0.5 * k.powf(-beta) - Self::tail(beta, k);
        Self { beta, constant }
    }

    fn integral(beta: f64, x: f64) -> f64 {
        if (beta - 1.0).abs() < 1e-15 {
            x.ln()
        } else {
            x.powf(1.0 - beta) / (1.0 - beta)
        }
    }

    /// `Σ_j B_{2j}/(2j)! f^{(2j−1)}(x)` for `f = x^{−β}`, j = 1, 2, 3.
    fn tail(beta: f64, x: f64) -> f64 {
        let b = beta;
        let f1 = -b * x.powf(-b - 1.0);
        let f3 = -b * (b + 1.0) * (b + 2.0) * x.powf(-b - 3.0);
        let f5 = -b * (b + 1.0) * (b + 2.0) * (b + 3.0) * (b + 4.0) * x.powf(-b - 5.0);
        f1 / 12.0 - f3 / 720.0 + f5 / 30240.0
    }

    /// `Z(c)`.
    #[must_use]
    pub fn at(&self, c: f64) -> f64 {
        if c <= 0.0 {
            return 0.0;
        }
        let n = c.floor();
        let frac = c - n;
        let whole = if n < POWER_SUM_DIRECT as f64 {
            (1..=n as usize)
                .map(|i| (i as f64).powf(-self.beta))
                .sum::<f64>()
        } else {
            self.constant
                + Self::integral(self.beta, n)
                + 0.5 * n.powf(-self.beta)
                + Self::tail(self.beta, n)
        };
        whole + frac * (n + 1.0).powf(-self.beta)
    }
}

/// The load cycles one sleeper has carried under Varandas' law: cycles per force class, each
/// class at the largest amplitude it has seen (N).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct VarandasHistogram {
    /// Class index → (cycles, largest amplitude, N).
    pub classes: BTreeMap<i64, (f64, f64)>,
}

impl Varandas {
    /// `Z(N₀)`, `M`'s sum.
    fn reference(&self, z: &PowerSum) -> f64 {
        z.at(self.n0)
    }

    /// Adds `cycles` load cycles of amplitude `force_n` (a non-positive amplitude loads
    /// nothing).
    pub fn add(&self, h: &mut VarandasHistogram, force_n: f64, cycles: f64) {
        if force_n <= 0.0 || cycles <= 0.0 {
            return;
        }
        let class = (force_n / self.class_width_n).floor() as i64;
        let e = h.classes.entry(class).or_insert((0.0, force_n));
        e.0 += cycles;
        e.1 = e.1.max(force_n);
    }

    /// The settlement of the histogram, m: `γ Σ_k [(F_k/F₀)^{α+1} − (F_{k−1}/F₀)^{α+1}]
    /// Z(C_k) / Z(N₀)`, the classes in increasing amplitude and `C_k` the cycles of class `k`
    /// and above.
    #[must_use]
    pub fn settlement_m(&self, h: &VarandasHistogram, z: &PowerSum) -> f64 {
        let mut above: f64 = h.classes.values().map(|c| c.0).sum();
        let mut prev = 0.0;
        let mut s = 0.0;
        let e = self.alpha + 1.0;
        for &(cycles, f) in h.classes.values() {
            let w = (f / self.f0_n).powf(e);
            s += (w - prev) * z.at(above);
            prev = w;
            above -= cycles;
        }
        self.gamma_m * s / self.reference(z)
    }
}

/// A soil class of Li & Selig (1996), as ROSE names them, with its `a` (%), `b`, `m`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SoilClass {
    /// Granular (ballast, sub-ballast, gravel): no plastic strain in this law.
    Other,
    /// Sand (ML row of the table).
    Sand,
    /// Silt, low plasticity (ML).
    Silt,
    /// Plastic silt (MH).
    SiltPlastic,
    /// Clay of low plasticity (CL).
    ClayLow,
    /// Clay of high plasticity (CH).
    ClayHigh,
}

impl SoilClass {
    /// `(a, b, m)` of Li & Selig's Table (a in %).
    #[must_use]
    pub fn parameters(self) -> (f64, f64, f64) {
        match self {
            Self::Other => (0.0, 0.0, 0.0),
            Self::Sand | Self::Silt => (0.64, 0.10, 1.7),
            Self::SiltPlastic => (0.84, 0.13, 2.0),
            Self::ClayLow => (1.1, 0.16, 2.0),
            Self::ClayHigh => (1.2, 0.18, 2.4),
        }
    }
}

/// One soil layer under the sleepers (`[[settlement.li_selig.layers]]`), from the top.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Layer {
    /// Its class.
    pub soil: SoilClass,
    /// Thickness, m.
    pub thickness_m: f64,
    /// Unit weight, N/m³.
    pub unit_weight_n_m3: f64,
    /// Friction angle, degrees.
    pub friction_angle_deg: f64,
    /// Cohesion, Pa.
    #[serde(default)]
    pub cohesion_pa: f64,
}

/// Li & Selig's law: the layers and the loaded area of one sleeper.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LiSelig {
    /// Width of the strip that carries a sleeper's ballast force, m (along the sleeper's
    /// share across the track: ROSE's `width_stress`).
    pub width_m: f64,
    /// Its length, m (ROSE's `length_stress`).
    pub length_m: f64,
    /// Layers from the sleeper's base down.
    pub layers: Vec<Layer>,
}

/// The plastic strain of every layer of one sleeper (in %).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LiSeligStrain {
    /// One per layer, %.
    pub strain_percent: Vec<f64>,
}

impl LiSelig {
    /// Mid-depth (m), effective overburden at mid-layer (Pa) of every layer.
    fn layer_depths(&self) -> Vec<(f64, f64)> {
        let mut top = 0.0;
        let mut weight = 0.0;
        self.layers
            .iter()
            .map(|l| {
                let mid = top + 0.5 * l.thickness_m;
                let sigma = weight + 0.5 * l.thickness_m * l.unit_weight_n_m3;
                top += l.thickness_m;
                weight += l.thickness_m * l.unit_weight_n_m3;
                (mid, sigma)
            })
            .collect()
    }

    /// The deviator ratio of each layer under a ballast force `force_n` (N).
    #[must_use]
    pub fn ratios(&self, force_n: f64) -> Vec<f64> {
        let p = force_n.max(0.0) / (self.width_m * self.length_m);
        self.layer_depths()
            .into_iter()
            .zip(&self.layers)
            .map(|((z, sv), l)| {
                let psi = 2.0 * (0.5 * self.width_m / z).atan();
                let tau = p * psi.sin() / std::f64::consts::PI;
                let strength = sv * l.friction_angle_deg.to_radians().tan() + l.cohesion_pa;
                tau / strength
            })
            .collect()
    }

    /// Adds `cycles` cycles of the ballast force `force_n` (N) to the strains `e`.
    pub fn add(&self, e: &mut LiSeligStrain, force_n: f64, cycles: f64) {
        e.strain_percent.resize(self.layers.len(), 0.0);
        if force_n <= 0.0 || cycles <= 0.0 {
            return;
        }
        for ((eps, l), r) in e
            .strain_percent
            .iter_mut()
            .zip(&self.layers)
            .zip(self.ratios(force_n))
        {
            let (a, b, m) = l.soil.parameters();
            if a == 0.0 {
                continue;
            }
            let k = a * r.powf(m);
            let n_eq = if *eps > 0.0 {
                (*eps / k).powf(1.0 / b)
            } else {
                0.0
            };
            *eps = eps.max(k * (n_eq + cycles).powf(b));
        }
    }

    /// The settlement, m: `Σ ε_p/100 · thickness`.
    #[must_use]
    pub fn settlement_m(&self, e: &LiSeligStrain) -> f64 {
        e.strain_percent
            .iter()
            .zip(&self.layers)
            .map(|(eps, l)| 0.01 * eps * l.thickness_m)
            .sum()
    }
}

/// Sato's law: its coefficients.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sato {
    /// α, per axle.
    pub alpha: f64,
    /// β, m per axle.
    pub beta_m: f64,
    /// γ, m.
    pub gamma_m: f64,
}

impl Sato {
    /// The settlement after `axles` axles, m.
    #[must_use]
    pub fn settlement_m(&self, axles: f64) -> f64 {
        self.gamma_m * (1.0 - (-self.alpha * axles).exp()) + self.beta_m * axles
    }
}

/// A law with the state it keeps per sleeper.
#[derive(Debug, Clone, PartialEq)]
pub enum Law {
    /// Varandas.
    Varandas(Varandas, PowerSum),
    /// Li & Selig.
    LiSelig(LiSelig),
    /// Sato.
    Sato(Sato),
}

/// What one sleeper has carried, in the form its law needs.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SleeperLoad {
    /// Varandas: the force classes.
    #[serde(default)]
    pub histogram: VarandasHistogram,
    /// Li & Selig: the layers' strains.
    #[serde(default)]
    pub strain: LiSeligStrain,
    /// Every axle that has passed, loaded or not.
    #[serde(default)]
    pub axles: f64,
}

impl Law {
    /// Adds `cycles` axle passages of peak ballast force `force_n` (N) to `load`.
    pub fn add(&self, load: &mut SleeperLoad, force_n: f64, cycles: f64) {
        load.axles += cycles;
        match self {
            Self::Varandas(v, _) => v.add(&mut load.histogram, force_n, cycles),
            Self::LiSelig(l) => l.add(&mut load.strain, force_n, cycles),
            Self::Sato(_) => {}
        }
    }

    /// The settlement of what `load` holds, m.
    #[must_use]
    pub fn settlement_m(&self, load: &SleeperLoad) -> f64 {
        match self {
            Self::Varandas(v, z) => v.settlement_m(&load.histogram, z),
            Self::LiSelig(l) => l.settlement_m(&load.strain),
            Self::Sato(s) => s.settlement_m(load.axles),
        }
    }
}
