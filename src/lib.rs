//! # railtrack — railway track dynamics
//!
//! An Euler–Bernoulli rail on discrete sleepers (pad and ballast spring–dampers), a 2-DOF
//! vehicle, a wheel–rail contact spring (linear or Hertz, with loss of contact) and a wheel-flat
//! irregularity, integrated with Wilson-θ or Newmark. The model is that of Atashafrazeh &
//! Shirmohammadi (2016) after Lei (2001, 2008) and Zhai & Sun (1994).
//!
//! ## Equations (downward positive, compressive force positive, SI units)
//!
//! ```text
//! track   M ü + C u̇ + K u = Σ_j N(x_j) Q_j              (Hermite rail + sleepers, fem)
//!         C = α M_rail + β K_rail + C_pad + C_ballast
//! vehicle m_s z̈_s + c_s (ż_s − ż_u) + k_s (z_s − z_u) = m_s g
//!         m_u z̈_u + c_s (ż_u − ż_s) + k_s (z_u − z_s) = m_u g − Q
//! contact δ = z_u − w_r(x) − r(x),   Q = k_H δ  or  Q = (δ/G)^{3/2}  for δ > 0, else 0
//! flat    r(y) = ½ D [1 − cos(2π y / L)],  D = L²/(16 R)
//! ```
//!
//! The effective stiffness of the implicit step is factorized once; within a step the rail
//! displacement under every wheel is affine in the contact forces, so the contact law is solved
//! exactly by Newton in as many unknowns as there are wheels ([`solver::track`]); [`sim`]
//! holds the one coupled step (vehicle, irregularities, contact, track) that every run uses.
//!
//! ## Co-simulation
//! [`cosim`] serves the track over iceoryx2 shared memory to an external vehicle simulator, one
//! fixed-size message per time step each way, with the rail compliance `w = w_free + H Q` in
//! every answer so that the client can solve the coupled contact exactly
//! (`interfaces/PROTOCOL.md`, `interfaces/railtrack_cosim.h`). [`mod@bench`] measures the solver,
//! the transport against socket baselines, and the whole run.
//!
//! ## Quick example
//! ```
//! use railtrack::{scenario::Scenario, simulation::run_speed};
//! let mut s = Scenario::paper2016();
//! s.solver.duration_s = 0.01; // a short piece of the paper's run
//! let run = run_speed(&s, 300.0, &mut |_, _| {}).unwrap();
//! assert_eq!(run.summary.steps, 100);
//! assert!((run.history[0].contact_force_n - s.vehicle.static_wheel_load_n()).abs() < 1e-6);
//! ```

#![allow(clippy::needless_range_loop)] // index loops read like the equations

pub mod analysis;
pub mod bench;
pub mod codec;
pub mod contact;
pub mod cosim;
pub mod fem;
pub mod ffi;
pub mod integrate;
pub mod irregularity;
pub mod linalg;
pub mod model;
pub mod output;
pub mod scenario;
pub mod sim;
pub mod solver;
pub mod stats;
pub mod track;
pub mod vehicle;
