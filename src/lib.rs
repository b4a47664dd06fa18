//! # railtrack — railway track dynamics
//!
//! A rail on discrete sleepers — Euler–Bernoulli or Timoshenko elements, one rail or two rails
//! on rigid sleepers with heave and roll, pad and ballast spring–dampers, zones of other
//! supports and hanging sleepers, a moving window along lines of any length — coupled to linear
//! vehicles (the seed's 2-DOF vehicle, half cars, full cars, trains, or user matrices) through a
//! wheel–rail contact law (linear or Hertz, with loss of contact). Irregularities: wheel flats,
//! random rail profiles from German, FRA and Chinese HSR spectra, measured profiles, joints and
//! corrugation. Integrated with Wilson-θ, Newmark, HHT-α or generalized-α (Chung–Hulbert, or
//! Arnold–Brüls as in Exudyn). The model of the seed is that of
//! Atashafrazeh & Shirmohammadi (2016) after Lei (2001, 2008) and Zhai & Sun (1994).
//!
//! ## Equations (downward positive, compressive force positive, SI units)
//!
//! ```text
//! track   M ü + C u̇ + K u = Σ_j N(x_j) Q_j              (rail + sleepers, fem)
//!         C = α M_rail + β K_rail + C_pad + C_ballast
//! vehicle M_v z̈ + C_v ż + K_v z = f_g − Σ_j e_j Q_j      (any linear vehicle; the seed's 2-DOF)
//! contact δ = z_w − w_r(x) − r(x),   Q = k_H δ  or  Q = (δ/G)^{3/2}  for δ > 0, else 0
//! flat    r(y) = ½ D [1 − cos(2π y / L)],  D = L²/(16 R)
//! ```
//!
//! The effective stiffness of the implicit step is factorized once; within a step the rail
//! displacement under every wheel is affine in the contact forces (`w = w_free + H Q`), so the
//! contact law is solved exactly by Newton in as many unknowns as there are wheels
//! ([`track::system`]). [`track::TrackSession`] is the one typed track-side step that every
//! adapter calls — the in-process run, the server, the C ABI, the FMU and the Python package;
//! [`sim`] holds the one coupled step (vehicle, irregularities, contact, track side).
//!
//! ## Co-simulation and plug-ins
//! [`cosim`] serves the track over iceoryx2 shared memory (or zenoh across hosts) to an external
//! vehicle simulator, one message per time step each way, with the rail compliance in every
//! answer so that the client solves the coupled contact exactly (`interfaces/PROTOCOL.md`,
//! `interfaces/railtrack_cosim.h`). [`ffi`] holds the C ABI (`interfaces/railtrack.h`), the
//! FMI 3.0 / 2.0 FMU and the safe handle the Python package uses. `bench` (feature `bench`) measures the
//! solver, the transport against socket baselines, and the whole run.
//!
//! ## Quick example
//! ```
//! use railtrack::{scenario::Scenario, sim::run_speed};
//! let mut s = Scenario::paper2016();
//! s.solver.duration_s = 0.01; // a short piece of the paper's run
//! let run = run_speed(&s, 300.0, &mut |_, _| {}).unwrap();
//! assert_eq!(run.summary.steps, 100);
//! assert!((run.history[0].contact_force_n - s.vehicle.static_wheel_load_n()).abs() < 1e-6);
//! ```

#![allow(clippy::needless_range_loop)] // index loops read like the equations

pub mod analysis;
#[cfg(feature = "bench")]
pub mod bench;
pub mod codec;
pub mod contact;
pub mod cosim;
pub mod ffi;
pub mod integrate;
pub mod linalg;
pub mod output;
pub mod scenario;
pub mod settle;
pub mod sim;
pub mod stats;
pub mod study;
pub mod track;
