//! Finite elements of the track: Hermite cubic beam elements for the rail, lumped sleepers, pad
//! and ballast spring–dampers, and the assembly of `M`, `C`, `K` as band matrices.
//!
//! Degrees of freedom are ordered node by node along the track: `w_k, θ_k` of rail node `k`,
//! followed by the sleeper displacement `z_s` if a sleeper sits under that node. With this order
//! the half-bandwidth is 4 for any number of elements per bay, so factorization and solves cost
//! `O(n)`.

use crate::linalg::matrix::BandMatrix;
use crate::scenario::model::{RailElement, Track};
use crate::track::deck::DeckLayout;

/// Half-bandwidth of the assembled track matrices (see the module docs).
pub const HALF_BANDWIDTH: usize = 4;

/// Element stiffness matrix of a Hermite beam element, N/m (DOFs `w₁, θ₁, w₂, θ₂`).
///
/// `K_e = EI/l³ [[12, 6l, −12, 6l], [6l, 4l², −6l, 2l²], [−12, −6l, 12, −6l], [6l, 2l², −6l, 4l²]]`
#[must_use]
pub fn hermite_stiffness(ei_nm2: f64, l_m: f64) -> [[f64; 4]; 4] {
    let c = ei_nm2 / (l_m * l_m * l_m);
    let l = l_m;
    [
        [12.0 * c, 6.0 * l * c, -12.0 * c, 6.0 * l * c],
        [6.0 * l * c, 4.0 * l * l * c, -6.0 * l * c, 2.0 * l * l * c],
        [-12.0 * c, -6.0 * l * c, 12.0 * c, -6.0 * l * c],
        [6.0 * l * c, 2.0 * l * l * c, -6.0 * l * c, 4.0 * l * l * c],
    ]
}

/// Consistent mass matrix of a Hermite beam element, kg.
///
/// `M_e = m l/420 [[156, 22l, 54, −13l], [22l, 4l², 13l, −3l²], [54, 13l, 156, −22l],
/// [−13l, −3l², −22l, 4l²]]`
#[must_use]
pub fn hermite_mass(m_kg_m: f64, l_m: f64) -> [[f64; 4]; 4] {
    let c = m_kg_m * l_m / 420.0;
    let l = l_m;
    [
        [156.0 * c, 22.0 * l * c, 54.0 * c, -13.0 * l * c],
        [
            22.0 * l * c,
            4.0 * l * l * c,
            13.0 * l * c,
            -3.0 * l * l * c,
        ],
        [54.0 * c, 13.0 * l * c, 156.0 * c, -22.0 * l * c],
        [
            -13.0 * l * c,
            -3.0 * l * l * c,
            -22.0 * l * c,
            4.0 * l * l * c,
        ],
    ]
}

/// Hermite shape functions `N(ξ)` at `ξ = s/l ∈ [0, 1]` of an element of length `l`:
/// `w(s) = N₁ w₁ + N₂ θ₁ + N₃ w₂ + N₄ θ₂`.
#[must_use]
pub fn hermite_shape(xi: f64, l_m: f64) -> [f64; 4] {
    let (x2, x3) = (xi * xi, xi * xi * xi);
    [
        1.0 - 3.0 * x2 + 2.0 * x3,
        l_m * (xi - 2.0 * x2 + x3),
        3.0 * x2 - 2.0 * x3,
        l_m * (x3 - x2),
    ]
}

/// Second derivatives `d²N/dx²` of the Hermite shape functions at `ξ` of an element of length
/// `l`, 1/m (for `w`) and 1/m·m (for `θ`): `w''(x) = Σ N_k'' u_k`.
#[must_use]
pub fn hermite_curvature(xi: f64, l_m: f64) -> [f64; 4] {
    let l2 = l_m * l_m;
    [
        (-6.0 + 12.0 * xi) / l2,
        (-4.0 + 6.0 * xi) / l_m,
        (6.0 - 12.0 * xi) / l2,
        (6.0 * xi - 2.0) / l_m,
    ]
}

/// A linear functional of the rail DOFs over at most two elements (e.g. the bending moment at
/// a point, averaged over the two elements that meet at a node).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RailFunctional {
    /// Global DOF indices.
    pub dofs: [usize; 8],
    /// Weights (zero where unused).
    pub weights: [f64; 8],
}

impl RailFunctional {
    /// `Σ weight_k u[dof_k]`.
    #[inline]
    #[must_use]
    pub fn apply(&self, u: &[f64]) -> f64 {
        self.dofs
            .iter()
            .zip(&self.weights)
            .map(|(&d, &w)| w * u[d])
            .sum()
    }
}

/// Shear parameter `Φ = 12 EI / (κ G A l²)` of a Timoshenko element of length `l` (0 for
/// Euler–Bernoulli).
#[must_use]
pub fn shear_parameter(ei_nm2: f64, kga_n: f64, l_m: f64) -> f64 {
    12.0 * ei_nm2 / (kga_n * l_m * l_m)
}

/// Element stiffness of the Timoshenko beam element with interdependent interpolation
/// (exact in statics: cubic `w`, quadratic rotation `ψ` tied to it), N/m, DOFs `w₁, ψ₁, w₂, ψ₂`:
///
/// `K_e = EI/((1 + Φ) l³) [[12, 6l, −12, 6l], [6l, (4 + Φ)l², −6l, (2 − Φ)l²], [−12, −6l, 12, −6l],
/// [6l, (2 − Φ)l², −6l, (4 + Φ)l²]]` (Friedman & Kosmatka 1993); Φ = 0 is [`hermite_stiffness`].
#[must_use]
pub fn timoshenko_stiffness(ei_nm2: f64, phi: f64, l_m: f64) -> [[f64; 4]; 4] {
    let c = ei_nm2 / ((1.0 + phi) * l_m * l_m * l_m);
    let l = l_m;
    let (a, b) = ((4.0 + phi) * l * l * c, (2.0 - phi) * l * l * c);
    [
        [12.0 * c, 6.0 * l * c, -12.0 * c, 6.0 * l * c],
        [6.0 * l * c, a, -6.0 * l * c, b],
        [-12.0 * c, -6.0 * l * c, 12.0 * c, -6.0 * l * c],
        [6.0 * l * c, b, -6.0 * l * c, a],
    ]
}

/// Consistent mass of the interdependent-interpolation Timoshenko element: translational
/// inertia `ρA` (kg/m) and rotary inertia `ρI` (kg·m), kg (Friedman & Kosmatka 1993); with
/// Φ = 0 and `ρI = 0` it is [`hermite_mass`].
#[must_use]
pub fn timoshenko_mass(rho_a: f64, rho_i: f64, phi: f64, l_m: f64) -> [[f64; 4]; 4] {
    let l = l_m;
    let p = phi;
    let s2 = (1.0 + p) * (1.0 + p);
    let ca = rho_a * l / (210.0 * s2);
    let t11 = (70.0 * p * p + 147.0 * p + 78.0) * ca;
    let t12 = (35.0 * p * p + 77.0 * p + 44.0) * l / 4.0 * ca;
    let t13 = (35.0 * p * p + 63.0 * p + 27.0) * ca;
    let t14 = (35.0 * p * p + 63.0 * p + 26.0) * l / 4.0 * ca;
    let t22 = (7.0 * p * p + 14.0 * p + 8.0) * l * l / 4.0 * ca;
    let t24 = (7.0 * p * p + 14.0 * p + 6.0) * l * l / 4.0 * ca;
    let ta = [
        [t11, t12, t13, -t14],
        [t12, t22, t14, -t24],
        [t13, t14, t11, -t12],
        [-t14, -t24, -t12, t22],
    ];
    let ci = rho_i / (30.0 * s2 * l);
    let r1 = 36.0 * ci;
    let r2 = -(15.0 * p - 3.0) * l * ci;
    let r3 = (10.0 * p * p + 5.0 * p + 4.0) * l * l * ci;
    let r4 = (5.0 * p * p - 5.0 * p - 1.0) * l * l * ci;
    let tr = [
        [r1, r2, -r1, r2],
        [r2, r3, -r2, r4],
        [-r1, -r2, r1, -r2],
        [r2, r4, -r2, r3],
    ];
    let mut m = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            m[i][j] = ta[i][j] + tr[i][j];
        }
    }
    m
}

/// Displacement shape functions of the interdependent-interpolation element at `ξ ∈ [0, 1]`
/// (Φ = 0: the Hermite functions): `w(s) = N₁ w₁ + N₂ ψ₁ + N₃ w₂ + N₄ ψ₂`.
#[must_use]
pub fn timoshenko_shape(xi: f64, l_m: f64, phi: f64) -> [f64; 4] {
    if phi == 0.0 {
        return hermite_shape(xi, l_m);
    }
    let (x2, x3) = (xi * xi, xi * xi * xi);
    let s = 1.0 + phi;
    [
        (1.0 - 3.0 * x2 + 2.0 * x3 + phi * (1.0 - xi)) / s,
        l_m * (xi - 2.0 * x2 + x3 + phi * (xi - x2) / 2.0) / s,
        (3.0 * x2 - 2.0 * x3 + phi * xi) / s,
        l_m * (x3 - x2 - phi * (xi - x2) / 2.0) / s,
    ]
}

/// Derivatives `dψ/dx` of the rotation shape functions of the interdependent-interpolation
/// element at `ξ` (Φ = 0: `w''` of the Hermite functions): the moment is `M = −EI Σ ψ_k' u_k`.
#[must_use]
pub fn timoshenko_curvature(xi: f64, l_m: f64, phi: f64) -> [f64; 4] {
    if phi == 0.0 {
        return hermite_curvature(xi, l_m);
    }
    let s = 1.0 + phi;
    let l2 = l_m * l_m;
    [
        6.0 * (2.0 * xi - 1.0) / (s * l2),
        (-4.0 + 6.0 * xi - phi) / (s * l_m),
        -6.0 * (2.0 * xi - 1.0) / (s * l2),
        (-2.0 + 6.0 * xi + phi) / (s * l_m),
    ]
}

/// Whether the load vector of `(dofs_b, weights_b)` is that of `(dofs_a, weights_a)` (`1.0`)
/// or its negative (`-1.0`), bit for bit: then its solve is the other's, exactly (two wheels of
/// a wheelset at one position load each part of a two-rail track with the same vector).
#[must_use]
pub fn twin_sign<const N: usize>(
    dofs_a: &[usize; N],
    weights_a: &[f64; N],
    dofs_b: &[usize; N],
    weights_b: &[f64; N],
) -> Option<f64> {
    if dofs_a != dofs_b {
        return None;
    }
    if weights_a == weights_b {
        Some(1.0)
    } else if weights_a.iter().zip(weights_b).all(|(a, b)| *a == -*b) {
        Some(-1.0)
    } else {
        None
    }
}

/// Copies `sign · y[from]` into `y[to]` over `extent` (columns of length `n` of `y`): the
/// solve of a twin load point ([`twin_sign`]).
pub fn copy_twin(
    y: &mut [f64],
    n: usize,
    from: usize,
    to: usize,
    extent: (usize, usize),
    sign: f64,
) {
    let (s, e) = extent;
    let (a, b) = if from < to {
        let (lo, hi) = y.split_at_mut(to * n);
        (&lo[from * n + s..from * n + e], &mut hi[s..e])
    } else {
        let (lo, hi) = y.split_at_mut(from * n);
        (&hi[s..e], &mut lo[to * n + s..to * n + e])
    };
    if sign == 1.0 {
        b.copy_from_slice(a);
    } else {
        for (x, &v) in b.iter_mut().zip(a) {
            *x = -v;
        }
    }
}

/// Where a point of the rail sits in the mesh: the four DOFs of its element and their weights.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RailPoint {
    /// Global DOF indices `w₁, θ₁, w₂, θ₂` of the element.
    pub dofs: [usize; 4],
    /// Shape-function values `N(x)` at the point.
    pub weights: [f64; 4],
}

impl RailPoint {
    /// `N(x)ᵀ u`: interpolated rail value (displacement, velocity or acceleration).
    #[inline]
    #[must_use]
    pub fn interpolate(&self, u: &[f64]) -> f64 {
        self.dofs
            .iter()
            .zip(&self.weights)
            .map(|(&d, &n)| n * u[d])
            .sum()
    }

    /// Lowest DOF index touched (the first non-zero of `N`).
    #[inline]
    #[must_use]
    pub fn first_dof(&self) -> usize {
        self.dofs[0]
    }
}

/// The deflection at `x` of a beam element of length `h` clamped at both ends under a unit force
/// at `xi` (both measured from its first node, in `[0, h]`), in the force's direction, m/N: the
/// element's own ("bubble") response, which the nodal solution plus this adds up to the exact
/// field inside an element that carries point forces (the track's supports act at nodes). `ei`
/// is the bending stiffness (N·m²), `shear_flexibility` `1/κGA` (1/N; 0 for Euler–Bernoulli).
/// Euler–Bernoulli at the force: `a³ b³ / (3 EI h³)`; a shear beam alone: `a b / (κGA h)`.
#[must_use]
pub fn clamped_deflection(ei: f64, shear_flexibility: f64, h: f64, x: f64, xi: f64) -> f64 {
    // The left end's shear force V₀ and moment M₀ from the right end's clamping (rotation and
    // deflection zero there), the force at `xi`: m(x) = M₀ + V₀ x − ⟨x − ξ⟩,
    // ψ = ∫ m / EI, w = ∫ ψ − ∫ v / κGA with v = V₀ − H(x − ξ).
    let b = h - xi;
    let f = shear_flexibility;
    let v0 = ((b * b * h / 4.0 - b * b * b / 6.0) / ei + b * f) / (h * h * h / (12.0 * ei) + h * f);
    let m0 = (b * b - v0 * h * h) / (2.0 * h);
    let r = (x - xi).max(0.0);
    let w = (m0 * x * x / 2.0 + v0 * x * x * x / 6.0 - r * r * r / 6.0) / ei - (v0 * x - r) * f;
    -w
}

/// The twist at `x` of a torsion element of length `h` clamped at both ends under a unit torque
/// at `xi` (both from its first node), rad/(N·m): `(h − ξ) x / (GK h)` before the torque,
/// `ξ (h − x) / (GK h)` after it (St Venant torsion, `gk` = `G K` in N·m²).
#[must_use]
pub fn clamped_twist(gk: f64, h: f64, x: f64, xi: f64) -> f64 {
    if x <= xi {
        (h - xi) * x / (gk * h)
    } else {
        xi * (h - x) / (gk * h)
    }
}

/// The rail elements' own ("bubble") response to the point loads inside them: added to the
/// interpolated nodal solution, it gives the exact static field at any point of the mesh
/// ([`clamped_deflection`], [`clamped_twist`]; the supports act at the nodes, so an element
/// between two nodes is a clamped beam under the loads it carries). Loads in another element
/// add nothing. The rail's sections are uniform: one value for every element.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RailBubble {
    /// Bending stiffness in the plane of the loads, N·m².
    ei: f64,
    /// `1/κGA`, 1/N (0 for Euler–Bernoulli elements).
    shear_flexibility: f64,
    /// Torsional stiffness `G K`, N·m² (the lateral–torsional mesh; 0: not used).
    gk: f64,
    /// Element length, m.
    h: f64,
    /// Mesh length, m.
    length_m: f64,
    /// Number of elements.
    n_elements: usize,
}

impl RailBubble {
    /// The vertical bending elements of `track`'s rail on the mesh `dofs`.
    #[must_use]
    pub fn vertical(track: &Track, dofs: &DofMap) -> Self {
        Self {
            ei: track.rail.bending_stiffness_nm2(),
            shear_flexibility: shear_flexibility(track),
            gk: 0.0,
            h: dofs.element_length_m,
            length_m: dofs.length_m(),
            n_elements: dofs.n_elements(),
        }
    }

    /// The lateral bending and torsion elements of `track`'s rail on a mesh of `n_elements`
    /// elements of `element_length_m` over `length_m`.
    #[must_use]
    pub fn lateral(track: &Track, element_length_m: f64, length_m: f64, n_elements: usize) -> Self {
        Self {
            ei: track.rail.lateral_bending_stiffness_nm2(),
            shear_flexibility: shear_flexibility(track),
            gk: track.rail.torsional_stiffness_nm2(),
            h: element_length_m,
            length_m,
            n_elements,
        }
    }

    /// The element holding `x_m` (m from the mesh's start) and the distance from its first node,
    /// m; `None` off the mesh.
    #[inline]
    #[must_use]
    pub fn element(&self, x_m: f64) -> Option<(usize, f64)> {
        if self.n_elements == 0 {
            return None;
        }
        element_at(x_m, self.length_m, self.h, self.n_elements).map(|(e, xi)| (e, xi * self.h))
    }

    /// Deflection at `x_m` per unit force at `at_m`, m/N (0 unless both lie in one element).
    #[inline]
    #[must_use]
    pub fn deflection(&self, x_m: f64, at_m: f64) -> f64 {
        self.pair(x_m, at_m)
            .map_or(0.0, |(x, xi)| self.clamped(x, xi))
    }

    /// Two points in one element: their distances from its first node, m (`None` for points in
    /// two elements or off the mesh).
    #[inline]
    #[must_use]
    pub fn pair(&self, x_m: f64, at_m: f64) -> Option<(f64, f64)> {
        if (x_m - at_m).abs() > self.h {
            return None;
        }
        match (self.element(x_m), self.element(at_m)) {
            (Some((e, x)), Some((f, xi))) if e == f => Some((x, xi)),
            _ => None,
        }
    }

    /// Deflection at `x_m` per unit force at `at_m`, both m from the first node of one element
    /// ([`Self::element`]), m/N.
    #[inline]
    #[must_use]
    pub fn clamped(&self, x_m: f64, at_m: f64) -> f64 {
        clamped_deflection(self.ei, self.shear_flexibility, self.h, x_m, at_m)
    }

    /// Twist at `x_m` per unit torque at `at_m`, both m from the first node of one element,
    /// rad/(N·m).
    #[inline]
    #[must_use]
    pub fn clamped_twist(&self, x_m: f64, at_m: f64) -> f64 {
        clamped_twist(self.gk, self.h, x_m, at_m)
    }

    /// Twist at `x_m` per unit torque at `at_m`, rad/(N·m) (0 unless both lie in one element,
    /// and on a mesh without torsion).
    #[inline]
    #[must_use]
    pub fn twist(&self, x_m: f64, at_m: f64) -> f64 {
        if self.gk <= 0.0 {
            return 0.0;
        }
        self.pair(x_m, at_m)
            .map_or(0.0, |(x, xi)| self.clamped_twist(x, xi))
    }

    /// The deflection at `x_m` under forces `load_n` (N) at `load_x_m` (m), m.
    #[must_use]
    pub fn deflection_under(&self, x_m: f64, load_x_m: &[f64], load_n: &[f64]) -> f64 {
        load_x_m
            .iter()
            .zip(load_n)
            .map(|(&xi, &f)| f * self.deflection(x_m, xi))
            .sum()
    }
}

/// `1/κGA` of the rail's elements, 1/N (0 for Euler–Bernoulli).
fn shear_flexibility(track: &Track) -> f64 {
    match track.rail.element {
        RailElement::EulerBernoulli => 0.0,
        RailElement::Timoshenko => 1.0 / track.rail.shear_stiffness_n(),
    }
}

/// The element of a uniform mesh of `n_elements` elements of `element_length_m` over
/// `[0, length_m]` that holds `x_m`, and the local coordinate `ξ ∈ [0, 1]` there (the last
/// element holds the end); `None` outside the mesh.
#[must_use]
pub fn element_at(
    x_m: f64,
    length_m: f64,
    element_length_m: f64,
    n_elements: usize,
) -> Option<(usize, f64)> {
    if !(0.0..=length_m).contains(&x_m) {
        return None;
    }
    let le = element_length_m;
    let e = ((x_m / le).floor() as usize).min(n_elements - 1);
    Some((e, ((x_m - e as f64 * le) / le).clamp(0.0, 1.0)))
}

/// The DOF numbering of a track mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct DofMap {
    /// Index of `w` of each rail node (`θ` is the next index).
    pub rail_w: Vec<usize>,
    /// Index of each sleeper's displacement.
    pub sleeper: Vec<usize>,
    /// Elements per bay.
    pub elements_per_bay: usize,
    /// Element length, m.
    pub element_length_m: f64,
    /// Sleeper spacing, m.
    pub sleeper_spacing_m: f64,
    /// Total number of DOFs.
    pub n_dof: usize,
    /// Shear parameter Φ of the rail elements (0: Euler–Bernoulli), which selects the shape
    /// functions.
    pub shear_phi: f64,
    /// The bridge decks' nodes and their DOFs (empty without a bridge).
    pub decks: DeckLayout,
    /// Half-bandwidth of the assembled matrices ([`HALF_BANDWIDTH`] without a bridge or a
    /// slab).
    pub half_bandwidth: usize,
    /// Slab track: the rotation DOF of the slab at each fastener (right after its displacement,
    /// which takes the place of the sleeper's in [`Self::sleeper`]); empty on ballasted track.
    pub slab_rot: Vec<usize>,
}

impl DofMap {
    /// The numbering for `bays` bays of `elements_per_bay` elements each.
    #[must_use]
    pub fn new(bays: usize, elements_per_bay: usize, sleeper_spacing_m: f64) -> Self {
        let n_nodes = bays * elements_per_bay + 1;
        let mut rail_w = Vec::with_capacity(n_nodes);
        let mut sleeper = Vec::with_capacity(bays + 1);
        let mut next = 0;
        for k in 0..n_nodes {
            rail_w.push(next);
            next += 2;
            if k % elements_per_bay == 0 {
                sleeper.push(next);
                next += 1;
            }
        }
        Self {
            rail_w,
            sleeper,
            elements_per_bay,
            element_length_m: sleeper_spacing_m / elements_per_bay as f64,
            sleeper_spacing_m,
            n_dof: next,
            shear_phi: 0.0,
            decks: DeckLayout::default(),
            half_bandwidth: HALF_BANDWIDTH,
            slab_rot: Vec::new(),
        }
    }

    /// The numbering of a slab track of `bays` bays: `w, θ` of every rail node, and at every
    /// fastener the slab's displacement and rotation after the rail node's. The half-bandwidth
    /// is `2 · elements_per_bay + 3` (a slab element reaches over one bay).
    #[must_use]
    pub fn with_slab(bays: usize, elements_per_bay: usize, sleeper_spacing_m: f64) -> Self {
        let mut d = Self::new(bays, elements_per_bay, sleeper_spacing_m);
        let mut next = 0;
        d.slab_rot.clear();
        for k in 0..d.rail_w.len() {
            d.rail_w[k] = next;
            next += 2;
            if k % elements_per_bay == 0 {
                d.sleeper[k / elements_per_bay] = next;
                d.slab_rot.push(next + 1);
                next += 2;
            }
        }
        d.n_dof = next;
        d.half_bandwidth = 2 * elements_per_bay + 3;
        d
    }

    /// DOFs of one bay under a deck: the bay's own and the deck node's two (the period of a
    /// deck's rows).
    #[must_use]
    pub fn deck_bay_dofs(&self) -> usize {
        self.bay_dofs() + 2
    }

    /// DOFs of one bay (the period of a uniform track's numbering).
    #[must_use]
    pub fn bay_dofs(&self) -> usize {
        2 * self.elements_per_bay + if self.slab_rot.is_empty() { 1 } else { 2 }
    }

    /// Slab track: the slab under `x` (its element between two fasteners: DOFs and Hermite
    /// weights); `None` on ballasted track or off the track.
    #[must_use]
    pub fn locate_slab(&self, x_m: f64) -> Option<RailPoint> {
        if self.slab_rot.is_empty() {
            return None;
        }
        let bays = self.sleeper.len() - 1;
        let sp = self.sleeper_spacing_m;
        let (e, xi) = element_at(x_m, self.length_m(), sp, bays)?;
        Some(RailPoint {
            dofs: [
                self.sleeper[e],
                self.slab_rot[e],
                self.sleeper[e + 1],
                self.slab_rot[e + 1],
            ],
            weights: hermite_shape(xi, sp),
        })
    }

    /// The numbering of `bays` bays with the decks of `decks` ([`crate::track::deck`]): in order
    /// along the track, a deck node between two rail nodes before the next one, a deck node at
    /// a sleeper right after it.
    #[must_use]
    pub fn with_decks(
        bays: usize,
        elements_per_bay: usize,
        sleeper_spacing_m: f64,
        decks: DeckLayout,
    ) -> Self {
        Self::numbered(bays, elements_per_bay, sleeper_spacing_m, decks, false)
    }

    /// The numbering of a slab track of `bays` bays over the decks of `decks`: as
    /// [`Self::with_decks`], with the slab's rotation right after its displacement at every
    /// fastener (as [`Self::with_slab`]); the deck nodes under the fasteners carry the mortar.
    #[must_use]
    pub fn with_slab_and_decks(
        bays: usize,
        elements_per_bay: usize,
        sleeper_spacing_m: f64,
        decks: DeckLayout,
    ) -> Self {
        if decks.is_empty() {
            return Self::with_slab(bays, elements_per_bay, sleeper_spacing_m);
        }
        Self::numbered(bays, elements_per_bay, sleeper_spacing_m, decks, true)
    }

    /// The numbering along the track with decks, and the slab's rotations when `slab`.
    fn numbered(
        bays: usize,
        elements_per_bay: usize,
        sleeper_spacing_m: f64,
        mut decks: DeckLayout,
        slab: bool,
    ) -> Self {
        let mut d = Self::new(bays, elements_per_bay, sleeper_spacing_m);
        if decks.is_empty() {
            return d;
        }
        d.slab_rot.clear();
        let tol = crate::scenario::bridge::SUPPORT_TOLERANCE_M;
        let order = decks.order_along();
        let mut p = 0;
        let mut next = 0;
        let le = d.element_length_m;
        for k in 0..d.rail_w.len() {
            let x = k as f64 * le;
            while p < order.len() && decks.nodes[order[p]].x_m < x - tol {
                next = decks.number(order[p], next);
                p += 1;
            }
            d.rail_w[k] = next;
            next += 2;
            if k % elements_per_bay == 0 {
                d.sleeper[k / elements_per_bay] = next;
                next += 1;
                if slab {
                    d.slab_rot.push(next);
                    next += 1;
                }
            }
            while p < order.len() && decks.nodes[order[p]].x_m <= x + tol {
                next = decks.number(order[p], next);
                p += 1;
            }
        }
        while p < order.len() {
            next = decks.number(order[p], next);
            p += 1;
        }
        d.n_dof = next;
        d.decks = decks;
        d.half_bandwidth = d.coupling_width();
        d
    }

    /// The largest distance between two coupled DOFs: rail elements, pads, ballast on a deck,
    /// deck elements.
    fn coupling_width(&self) -> usize {
        let mut b = 0;
        for e in 0..self.n_elements() {
            b = b.max(self.rail_w[e + 1] + 1 - self.rail_w[e]);
        }
        for (i, &s) in self.sleeper.iter().enumerate() {
            b = b.max(s - self.rail_w[i * self.elements_per_bay]);
            if let Some(w) = self.sleeper_deck_dof(i) {
                b = b.max(w.abs_diff(s));
            }
        }
        for beam in &self.decks.beams {
            for e in beam.nodes.windows(2) {
                let (a, c) = (&self.decks.nodes[e[0]], &self.decks.nodes[e[1]]);
                let lo = a.w.unwrap_or(a.theta).min(c.w.unwrap_or(c.theta));
                b = b.max(a.theta.max(c.theta) - lo);
            }
        }
        // A slab's elements, and its mortar over a deck: the slab element's DOFs with those of
        // the deck elements under it.
        for i in 0..self.slab_rot.len().saturating_sub(1) {
            let (mut lo, mut hi) = (self.sleeper[i], self.slab_rot[i + 1]);
            for (x, _) in self.slab_mortar_points(i) {
                if let Some(pt) = self.locate_deck(x) {
                    for dof in pt.dofs {
                        lo = lo.min(dof);
                        hi = hi.max(dof);
                    }
                }
            }
            b = b.max(hi - lo);
        }
        b.max(HALF_BANDWIDTH)
    }

    /// The quadrature points of the mortar under slab element `i` (between fasteners `i` and
    /// `i + 1`): 4-point Gauss–Legendre on each piece between the deck nodes and deck ends inside
    /// it (exact for the products of two cubics on each piece), as `(x, weight)` with weights in
    /// metres.
    #[must_use]
    pub fn slab_mortar_points(&self, i: usize) -> Vec<(f64, f64)> {
        const G: [(f64, f64); 4] = [
            (-0.861_136_311_594_052_6, 0.347_854_845_137_453_9),
            (-0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
            (0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
            (0.861_136_311_594_052_6, 0.347_854_845_137_453_9),
        ];
        let sp = self.sleeper_spacing_m;
        let (a, b) = (i as f64 * sp, (i + 1) as f64 * sp);
        let tol = crate::scenario::bridge::SUPPORT_TOLERANCE_M;
        let mut cuts: Vec<f64> = vec![a, b];
        cuts.extend(
            self.decks
                .nodes
                .iter()
                .map(|n| n.x_m)
                .filter(|&x| x > a + tol && x < b - tol),
        );
        cuts.sort_by(f64::total_cmp);
        cuts.dedup_by(|p, q| (*p - *q).abs() <= tol);
        let mut out = Vec::with_capacity(4 * (cuts.len() - 1));
        for w in cuts.windows(2) {
            let (mid, half) = (0.5 * (w[0] + w[1]), 0.5 * (w[1] - w[0]));
            out.extend(G.iter().map(|&(g, wt)| (mid + half * g, half * wt)));
        }
        out
    }

    /// The displacement DOF of the deck under sleeper `i` (`None`: the ground, or a rigid
    /// support).
    #[must_use]
    pub fn sleeper_deck_dof(&self, i: usize) -> Option<usize> {
        self.decks
            .sleeper_node
            .get(i)
            .copied()
            .flatten()
            .and_then(|n| self.decks.nodes[n].w)
    }

    /// The deck under `x` (the first deck beam that holds it): its element's DOFs
    /// `w₁, θ₁, w₂, θ₂` and Hermite weights (weight 0 for the displacement of a rigid support);
    /// `None` off the decks.
    #[must_use]
    pub fn locate_deck(&self, x_m: f64) -> Option<RailPoint> {
        let (b, e, xi, l) = self.decks.element_at(x_m)?;
        let beam = &self.decks.beams[b];
        let (a, c) = (
            &self.decks.nodes[beam.nodes[e]],
            &self.decks.nodes[beam.nodes[e + 1]],
        );
        let mut weights = hermite_shape(xi, l);
        if a.w.is_none() {
            weights[0] = 0.0;
        }
        if c.w.is_none() {
            weights[2] = 0.0;
        }
        Some(RailPoint {
            dofs: [
                a.w.unwrap_or(a.theta),
                a.theta,
                c.w.unwrap_or(c.theta),
                c.theta,
            ],
            weights,
        })
    }

    /// Number of rail elements.
    #[must_use]
    pub fn n_elements(&self) -> usize {
        self.rail_w.len() - 1
    }

    /// Rail length covered by the mesh, m.
    #[must_use]
    pub fn length_m(&self) -> f64 {
        // bays × spacing, as `Track::modelled_length_m` (elements × element length can round
        // below the last sleeper's position).
        (self.sleeper.len() - 1) as f64 * self.sleeper_spacing_m
    }

    /// The element under `x` and its shape functions, or `None` outside `[0, length]`.
    #[must_use]
    pub fn locate(&self, x_m: f64) -> Option<RailPoint> {
        let le = self.element_length_m;
        let (e, xi) = element_at(x_m, self.length_m(), le, self.n_elements())?;
        let (a, b) = (self.rail_w[e], self.rail_w[e + 1]);
        Some(RailPoint {
            dofs: [a, a + 1, b, b + 1],
            weights: timoshenko_shape(xi, le, self.shear_phi),
        })
    }

    /// The rail bending moment `M = −EI w''(x)` at `x` as a functional of the DOFs (N·m,
    /// sagging positive: with `w` downward positive a sag has `w'' < 0`). At a node, the mean of
    /// the two elements meeting there (in statics both are exact and equal: a Hermite element
    /// without load inside it reproduces the cubic exactly). `None` outside `[0, length]`.
    #[must_use]
    pub fn bending_moment_at(&self, x_m: f64, ei_nm2: f64) -> Option<RailFunctional> {
        let len = self.length_m();
        if !(0.0..=len).contains(&x_m) {
            return None;
        }
        let le = self.element_length_m;
        let ne = self.n_elements();
        let s = x_m / le;
        let node = s.round();
        let mut out = RailFunctional {
            dofs: [0; 8],
            weights: [0.0; 8],
        };
        let mut put = |slot: usize, e: usize, xi: f64, share: f64| {
            let (a, b) = (self.rail_w[e], self.rail_w[e + 1]);
            let c = timoshenko_curvature(xi, le, self.shear_phi);
            for (k, d) in [a, a + 1, b, b + 1].into_iter().enumerate() {
                out.dofs[slot + k] = d;
                out.weights[slot + k] = -ei_nm2 * c[k] * share;
            }
        };
        if (s - node).abs() < 1e-9 {
            let k = node as usize;
            match (k > 0, k < ne) {
                (true, true) => {
                    put(0, k - 1, 1.0, 0.5);
                    put(4, k, 0.0, 0.5);
                }
                (true, false) => put(0, k - 1, 1.0, 1.0),
                _ => put(0, k, 0.0, 1.0),
            }
        } else {
            let e = (s.floor() as usize).min(ne - 1);
            put(0, e, (s - e as f64).clamp(0.0, 1.0), 1.0);
        }
        Some(out)
    }

    /// Index of the sleeper nearest to `x`.
    #[must_use]
    pub fn nearest_sleeper(&self, x_m: f64) -> usize {
        let i = (x_m / self.sleeper_spacing_m).round().max(0.0) as usize;
        i.min(self.sleeper.len() - 1)
    }
}

/// Assembled track matrices (built once).
#[derive(Debug, Clone)]
pub struct TrackMatrices {
    /// DOF numbering.
    pub dofs: DofMap,
    /// Mass matrix `M`, kg.
    pub mass: BandMatrix,
    /// Damping matrix `C = α M_rail + β K_rail + C_pad + C_ballast`, N·s/m.
    pub damping: BandMatrix,
    /// Stiffness matrix `K = K_rail + K_pad + K_ballast`, N/m.
    pub stiffness: BandMatrix,
}

/// Assembles `M`, `C`, `K` of a track (with its bridge decks, [`crate::track::deck`]).
#[must_use]
pub fn assemble(track: &Track) -> TrackMatrices {
    let mut dofs = if track.is_slab() {
        DofMap::with_slab_and_decks(
            track.bays(),
            track.elements_per_bay,
            track.sleeper_spacing_m,
            DeckLayout::new(track, track.bays() + 1),
        )
    } else {
        let decks = DeckLayout::new(track, track.bays() + 1);
        DofMap::with_decks(
            track.bays(),
            track.elements_per_bay,
            track.sleeper_spacing_m,
            decks,
        )
    };
    let n = dofs.n_dof;
    let b = dofs.half_bandwidth;
    let le = dofs.element_length_m;
    let r = &track.rail;
    let ei = r.bending_stiffness_nm2();
    let (ke, me) = match r.element {
        RailElement::EulerBernoulli => (
            hermite_stiffness(ei, le),
            hermite_mass(r.mass_per_length_kg_m, le),
        ),
        RailElement::Timoshenko => {
            let phi = shear_parameter(ei, r.shear_stiffness_n(), le);
            dofs.shear_phi = phi;
            (
                timoshenko_stiffness(ei, phi, le),
                timoshenko_mass(r.mass_per_length_kg_m, r.rotary_inertia_kg_m(), phi, le),
            )
        }
    };
    let (alpha, beta) = (track.rail.rayleigh_alpha, track.rail.rayleigh_beta);
    let mut mass = BandMatrix::zeros(n, b);
    let mut damping = BandMatrix::zeros(n, b);
    let mut stiffness = BandMatrix::zeros(n, b);
    for e in 0..dofs.n_elements() {
        let (a, c) = (dofs.rail_w[e], dofs.rail_w[e + 1]);
        let idx = [a, a + 1, c, c + 1];
        for (r, &i) in idx.iter().enumerate() {
            for (s, &j) in idx.iter().enumerate() {
                mass.add(i, j, me[r][s]);
                stiffness.add(i, j, ke[r][s]);
                damping.add(i, j, alpha * me[r][s] + beta * ke[r][s]);
            }
        }
    }
    assemble_supports(track, &dofs, &mut mass, &mut damping, &mut stiffness);
    assemble_decks(&dofs, &mut mass, &mut damping, &mut stiffness);
    if let Some(slab) = track.slab.as_ref().filter(|_| track.is_slab()) {
        assemble_slab(&dofs, slab, &mut mass, &mut damping, &mut stiffness);
    }
    TrackMatrices {
        dofs,
        mass,
        damping,
        stiffness,
    }
}

/// Adds the pads, the sleepers' masses and their ballast (to the ground or the deck under them;
/// a slab's mortar is added by `assemble_slab`).
fn assemble_supports(
    track: &Track,
    dofs: &DofMap,
    mass: &mut BandMatrix,
    damping: &mut BandMatrix,
    stiffness: &mut BandMatrix,
) {
    for (i, &s) in dofs.sleeper.iter().enumerate() {
        let sup = track.support(i);
        let (kp, cp) = (sup.pad_stiffness_n_m, sup.pad_damping_ns_m);
        let (kb, cb) = (sup.ballast_stiffness_n_m, sup.ballast_damping_ns_m);
        let w = dofs.rail_w[i * dofs.elements_per_bay];
        for (m, k) in [(&mut *stiffness, kp), (&mut *damping, cp)] {
            m.add(w, w, k);
            m.add(s, s, k);
            m.add(w, s, -k);
            m.add(s, w, -k);
        }
        // A hanging sleeper's ballast is unilateral: it acts as a support force solved with the
        // contact (`track::system::HangingSupport`), not as a matrix entry (so is a settled one
        // that may hang: `Support::is_unilateral`). A slab rests on its
        // mortar layer instead (`assemble_slab`).
        if !sup.is_unilateral() && !track.is_slab() {
            stiffness.add(s, s, kb);
            damping.add(s, s, cb);
            if let Some(y) = dofs.sleeper_deck_dof(i) {
                for (m, k) in [(&mut *stiffness, kb), (&mut *damping, cb)] {
                    m.add(y, y, k);
                    m.add(s, y, -k);
                    m.add(y, s, -k);
                }
            }
        }
        mass.add(s, s, sup.sleeper_mass_kg);
    }
}

/// Adds the deck beams (Hermite elements between their nodes, Rayleigh damping of each deck)
/// and their bearing springs.
fn assemble_decks(
    dofs: &DofMap,
    mass: &mut BandMatrix,
    damping: &mut BandMatrix,
    stiffness: &mut BandMatrix,
) {
    let d = &dofs.decks;
    for beam in &d.beams {
        for e in beam.nodes.windows(2) {
            let (a, c) = (&d.nodes[e[0]], &d.nodes[e[1]]);
            let l = c.x_m - a.x_m;
            let ke = hermite_stiffness(beam.ei_nm2, l);
            let me = hermite_mass(beam.mass_kg_m, l);
            let idx = [a.w, Some(a.theta), c.w, Some(c.theta)];
            for (r, i) in idx.iter().enumerate() {
                let Some(i) = *i else { continue };
                for (s, j) in idx.iter().enumerate() {
                    let Some(j) = *j else { continue };
                    mass.add(i, j, me[r][s]);
                    stiffness.add(i, j, ke[r][s]);
                    damping.add(i, j, beam.alpha * me[r][s] + beam.beta * ke[r][s]);
                }
            }
        }
        if let Some(k) = beam.bearing_n_m {
            for &n in &beam.nodes {
                if let (true, Some(w)) = (d.nodes[n].support, d.nodes[n].w) {
                    stiffness.add(w, w, k);
                }
            }
        }
    }
}

/// Adds the slab of a slab track: a Hermite element between every two fasteners (one rail's
/// half of the slab) on the mortar layer's consistent foundation `k ∫ N Nᵀ dx` (the form of the
/// consistent mass, with `k` for the mass per length), damped alike. At a panel joint (midway
/// in the bay after every `fasteners_per_panel` fasteners, counted from the track's start) the
/// bay has no element, and each panel end takes the mortar under its half bay as a spring
/// `k s/2` (and a damper) of its own; a remainder of one fastener at the track's end joins the
/// panel before it.
fn assemble_slab(
    dofs: &DofMap,
    slab: &crate::scenario::bridge::Slab,
    mass: &mut BandMatrix,
    damping: &mut BandMatrix,
    stiffness: &mut BandMatrix,
) {
    let share = 0.5;
    let sp = dofs.sleeper_spacing_m;
    let ke = hermite_stiffness(share * slab.bending_stiffness_nm2(), sp);
    let me = hermite_mass(share * slab.mass_per_length_kg_m, sp);
    let kf = hermite_mass(share * slab.mortar_stiffness_n_m2, sp);
    let cf = hermite_mass(share * slab.mortar_damping_ns_m2, sp);
    let panel = slab.fasteners_per_panel(sp);
    let nodes = dofs.sleeper.len();
    for i in 0..nodes - 1 {
        let (a, b) = (dofs.sleeper[i], dofs.sleeper[i + 1]);
        // A joint after every panel; the last panel keeps at least one element (a shorter
        // remainder joins the panel before it).
        if panel.is_some_and(|n| (i + 1) % n == 0 && i + 2 < nodes) {
            for (w, x) in [(a, i as f64 * sp), (b, (i + 1) as f64 * sp)] {
                let (k, c) = (
                    share * slab.mortar_stiffness_n_m2 * sp / 2.0,
                    share * slab.mortar_damping_ns_m2 * sp / 2.0,
                );
                match dofs.locate_deck(x) {
                    None => {
                        stiffness.add(w, w, k);
                        damping.add(w, w, c);
                    }
                    Some(d) => {
                        let s = ([w, w, w, w], [1.0, 0.0, 0.0, 0.0]);
                        let one = [(x, 1.0)];
                        mortar_pair(&s, &d, &one, k, c, stiffness, damping);
                    }
                }
            }
            continue;
        }
        let idx = [a, dofs.slab_rot[i], b, dofs.slab_rot[i + 1]];
        let points = if dofs.decks.is_empty() {
            Vec::new()
        } else {
            dofs.slab_mortar_points(i)
        };
        let over_deck = points.iter().any(|(x, _)| dofs.locate_deck(*x).is_some());
        for (r, &p) in idx.iter().enumerate() {
            for (c, &q) in idx.iter().enumerate() {
                mass.add(p, q, me[r][c]);
                if over_deck {
                    stiffness.add(p, q, ke[r][c]);
                } else {
                    stiffness.add(p, q, ke[r][c] + kf[r][c]);
                    damping.add(p, q, cf[r][c]);
                }
            }
        }
        if over_deck {
            slab_mortar_over_deck(dofs, i, &idx, &points, share, slab, stiffness, damping);
        }
    }
}

/// The mortar under slab element `i` where a deck is under part or all of it: at each
/// quadrature point `k ∫ (N_s u_s − N_d u_d)²` with the deck's Hermite functions `N_d` there,
/// and `k ∫ (N_s u_s)²` where the ground is; damped alike.
#[allow(clippy::too_many_arguments)]
fn slab_mortar_over_deck(
    dofs: &DofMap,
    i: usize,
    idx: &[usize; 4],
    points: &[(f64, f64)],
    share: f64,
    slab: &crate::scenario::bridge::Slab,
    stiffness: &mut BandMatrix,
    damping: &mut BandMatrix,
) {
    let sp = dofs.sleeper_spacing_m;
    let (k, c) = (
        share * slab.mortar_stiffness_n_m2,
        share * slab.mortar_damping_ns_m2,
    );
    let x0 = i as f64 * sp;
    for &(x, wt) in points {
        let s = (*idx, hermite_shape((x - x0) / sp, sp));
        match dofs.locate_deck(x) {
            Some(d) => mortar_pair(&s, &d, &[(x, wt)], k, c, stiffness, damping),
            None => {
                for r in 0..4 {
                    for q in 0..4 {
                        let v = wt * s.1[r] * s.1[q];
                        stiffness.add(s.0[r], s.0[q], k * v);
                        damping.add(s.0[r], s.0[q], c * v);
                    }
                }
            }
        }
    }
}

/// A spring layer `k` (damper `c`) between a slab point `s` (DOFs, weights) and a deck point
/// `d`, times each weight of `points`: `k (N_s u_s − N_d u_d)²`.
fn mortar_pair(
    s: &([usize; 4], [f64; 4]),
    d: &RailPoint,
    points: &[(f64, f64)],
    k: f64,
    c: f64,
    stiffness: &mut BandMatrix,
    damping: &mut BandMatrix,
) {
    let mut dofs = [0usize; 8];
    let mut n = [0.0; 8];
    dofs[..4].copy_from_slice(&s.0);
    n[..4].copy_from_slice(&s.1);
    dofs[4..].copy_from_slice(&d.dofs);
    for (t, w) in n[4..].iter_mut().zip(d.weights) {
        *t = -w;
    }
    for &(_, wt) in points {
        for r in 0..8 {
            if n[r] == 0.0 {
                continue;
            }
            for q in 0..8 {
                if n[q] == 0.0 {
                    continue;
                }
                let v = wt * n[r] * n[q];
                stiffness.add(dofs[r], dofs[q], k * v);
                damping.add(dofs[r], dofs[q], c * v);
            }
        }
    }
}

/// Moves the rows of a state vector `v` by `d` towards its start (`k > 0`: a moving window
/// moved ahead by `k` bays of `d / |k|` DOFs) or its end (`k < 0`); the rows that come in are
/// zero (at rest).
pub fn shift_rows(v: &mut [f64], k: i64, d: usize) {
    let n = v.len();
    if d >= n {
        v.fill(0.0);
    } else if k > 0 {
        v.copy_within(d.., 0);
        v[n - d..].fill(0.0);
    } else {
        v.copy_within(..n - d, d);
        v[..d].fill(0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_clamped_deflection_has_its_closed_forms_and_is_symmetric() {
        let (ei, h) = (6.4e6, 0.3);
        for a in [0.01, 0.07, 0.15, 0.22, 0.29] {
            let b = h - a;
            let eb = clamped_deflection(ei, 0.0, h, a, a);
            let exact = a.powi(3) * b.powi(3) / (3.0 * ei * h.powi(3));
            assert!((eb - exact).abs() <= 1e-12 * exact, "{eb:e} vs {exact:e}");
            // A shear beam alone (bending made rigid): a b / (κGA h).
            let kga = 2.0e8;
            let s = clamped_deflection(1e30, 1.0 / kga, h, a, a);
            let shear = a * b / (kga * h);
            assert!((s - shear).abs() <= 1e-9 * shear, "{s:e} vs {shear:e}");
            // Maxwell–Betti: the deflection at x under a force at ξ is that at ξ under x.
            for x in [0.02, 0.11, 0.2, 0.27] {
                let (g1, g2) = (
                    clamped_deflection(ei, 1.0 / kga, h, x, a),
                    clamped_deflection(ei, 1.0 / kga, h, a, x),
                );
                assert!(
                    (g1 - g2).abs() <= 1e-12 * g1.abs().max(1e-30),
                    "{g1:e} {g2:e}"
                );
            }
            // Clamped ends.
            assert!(clamped_deflection(ei, 1.0 / kga, h, 0.0, a).abs() < 1e-30);
            assert!(clamped_deflection(ei, 1.0 / kga, h, h, a).abs() < 1e-18);
        }
    }

    #[test]
    fn shape_functions_interpolate_nodes_and_partition_unity() {
        let l = 0.3;
        let n0 = hermite_shape(0.0, l);
        let n1 = hermite_shape(1.0, l);
        assert_eq!(n0, [1.0, 0.0, 0.0, 0.0]);
        assert!((n1[2] - 1.0).abs() < 1e-15 && n1[0].abs() < 1e-15);
        for xi in [0.1, 0.37, 0.8] {
            let n = hermite_shape(xi, l);
            assert!((n[0] + n[2] - 1.0).abs() < 1e-14);
        }
    }

    #[test]
    fn bandwidth_is_four_for_any_mesh_density() {
        for epb in 1..=5 {
            let d = DofMap::new(7, epb, 0.6);
            // Largest distance between coupled DOFs: element (w, θ) pairs and pad links.
            let mut worst = 0;
            for e in 0..d.n_elements() {
                worst = worst.max(d.rail_w[e + 1] + 1 - d.rail_w[e]);
            }
            for (i, &s) in d.sleeper.iter().enumerate() {
                worst = worst.max(s - d.rail_w[i * epb]);
            }
            assert!(worst <= HALF_BANDWIDTH, "epb {epb}: {worst}");
        }
    }
}
