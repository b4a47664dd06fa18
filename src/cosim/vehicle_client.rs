//! An external 2-DOF vehicle (the seed's, integrated with the server's scheme) driving a
//! co-simulation server through any [`Exchange`]: the body of `examples/vehicle_2dof.rs`, of
//! `railtrack cosim-demo` and of the co-simulation tests.
//!
//! Time points: the server's integrator collocates at `t + θΔt` (θ from the handshake), so the
//! client evaluates its own contact inputs there — wheel position `x_c`, flat depth `r(x_c)`, and
//! the wheel's free displacement and compliance from its own step. The history rows are at
//! `t + Δt`, with the contact force evaluated on the reported wheel and rail displacements,
//! exactly like the in-process run.

use thiserror::Error;

use super::protocol::{coupling, flags, kind, status, Request, Response, PROTOCOL_VERSION};
use crate::contact::{ContactLaw, ContactNotConverged, ContactSolver};
use crate::model::WheelFlatProfile;
use crate::scenario::Scenario;
use crate::simulation::HistoryRow;
use crate::solver::{integrator_for, VehicleStepper};

/// How the vehicle couples to the track.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VehicleCoupling {
    /// One exchange per step: each answer carries the compliance of the next step, the client
    /// solves the coupled contact itself and sends the force (force coupling, `PREPARE_NEXT`).
    Exact,
    /// Two exchanges per step: a tentative step returns this step's compliance, then the client
    /// commits with the solved force.
    Iterations,
    /// One exchange per step, displacement coupling: the client predicts its wheel displacement
    /// with the previous step's force and the server solves the contact (explicit, first order).
    Explicit,
}

impl VehicleCoupling {
    /// Name used on the command line and in `cosim.json`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Exact => "exact",
            Self::Iterations => "iterations",
            Self::Explicit => "explicit",
        }
    }

    /// Parses [`Self::name`].
    #[must_use]
    pub fn from_name(s: &str) -> Option<Self> {
        match s {
            "exact" => Some(Self::Exact),
            "iterations" => Some(Self::Iterations),
            "explicit" => Some(Self::Explicit),
            _ => None,
        }
    }
}

/// Sends one request and waits for its answer.
pub trait Exchange {
    /// Error of the transport.
    type Error: std::error::Error + Send + Sync + 'static;
    /// One round trip.
    ///
    /// # Errors
    /// Transport failures (timeouts, a vanished server).
    fn exchange(&mut self, request: &Request) -> Result<&Response, Self::Error>;
}

/// Errors of a vehicle run.
#[derive(Debug, Error)]
pub enum VehicleError {
    /// The transport failed.
    #[error("transport: {0}")]
    Transport(Box<dyn std::error::Error + Send + Sync>),
    /// The server refused a request.
    #[error("server refused {what} (status {status}): {message}")]
    Refused {
        /// Which request.
        what: String,
        /// Status code.
        status: i32,
        /// Server's text.
        message: String,
    },
    /// The client's contact solve failed.
    #[error(transparent)]
    Contact(#[from] ContactNotConverged),
}

/// Result of a vehicle run.
#[derive(Debug, Clone)]
pub struct VehicleRun {
    /// One row per step, including `t = 0`, with the columns of `railtrack run`.
    pub history: Vec<HistoryRow>,
    /// Round trips made.
    pub exchanges: usize,
}

fn check(what: &str, r: &Response) -> Result<(), VehicleError> {
    if r.header.status == status::OK {
        Ok(())
    } else {
        Err(VehicleError::Refused {
            what: what.to_string(),
            status: r.header.status,
            message: r.message_str().to_string(),
        })
    }
}

/// Runs the scenario's built-in vehicle at `speed_kmh` as an external client for
/// `solver.duration_s` (or until the wheel would leave the track).
///
/// # Errors
/// Transport failures, refusals, or a contact solve that did not converge.
pub fn run_vehicle_2dof<E: Exchange>(
    link: &mut E,
    scenario: &Scenario,
    speed_kmh: f64,
    mode: VehicleCoupling,
) -> Result<VehicleRun, VehicleError> {
    let tr = |e: E::Error| VehicleError::Transport(Box::new(e));
    let dt = scenario.solver.dt_s;
    let integ = integrator_for(scenario.solver.integrator, scenario.solver.theta);
    let coeffs = integ.coefficients(dt);
    let theta = coeffs.collocation;
    let mut vehicle = VehicleStepper::new(&scenario.vehicle, coeffs);
    let law = ContactLaw::from_params(&scenario.contact);
    let laws = [law];
    let flat = WheelFlatProfile::new(
        scenario.irregularity.wheel_flat.length_m,
        scenario.vehicle.wheel_radius_m,
        scenario.flat_impact_x_m(),
    );
    let v = speed_kmh / 3.6;
    let x0 = scenario.run.start_x_m;
    let x_at = |t: f64| x0 + v * t;
    let p = scenario.vehicle.static_wheel_load_n();
    let total = (scenario.solver.duration_s / dt).round() as usize;
    let mut contact = ContactSolver::new(1);
    let mut exchanges = 0;

    let mut req = Request::default();
    req.header.kind = kind::HANDSHAKE;
    req.header.flags = if mode == VehicleCoupling::Exact {
        flags::PREPARE_NEXT
    } else {
        0
    };
    req.dt_s = dt;
    req.n_wheels = 1;
    req.coupling = if mode == VehicleCoupling::Explicit {
        coupling::DISPLACEMENT
    } else {
        coupling::FORCE
    };
    req.contact_model = super::protocol::contact_model::SCENARIO;
    req.wheels[0].x_end_m = x0;
    req.wheels[0].static_load_n = p;
    req.wheels[0].radius_m = scenario.vehicle.wheel_radius_m;
    req.wheels[0].next_x_m = x_at(theta * dt);
    let r = link.exchange(&req).map_err(tr)?;
    exchanges += 1;
    check("handshake", r)?;
    if (r.theta - theta).abs() > 1e-15 {
        return Err(VehicleError::Refused {
            what: "handshake".into(),
            status: status::INVALID_VALUE,
            message: format!(
                "server collocates at θ = {}, this vehicle integrates with θ = {theta}: use the same scenario on both sides",
                r.theta
            ),
        });
    }
    let len = r.track_length_m;
    let w0 = r.wheels[0].rail_disp_m;
    let mut wheel = vehicle.static_state(w0 + flat.depth_at(x0) + law.penetration(p));
    let mut next_w_free = r.wheels[0].next_w_free_m;
    let mut next_h = r.next_compliance[0];
    let row = |t: f64, z: f64, r: &Response| {
        let x = x_at(t);
        let w = r.wheels[0].rail_disp_m;
        let irr = flat.depth_at(x);
        let pr = &r.probes[0];
        HistoryRow {
            t_s: t,
            wheel_x_m: x,
            contact_force_n: law.force(z - w - irr),
            wheel_disp_m: z,
            rail_disp_contact_m: w,
            rail_disp_probe_m: pr.rail_disp_m,
            rail_vel_probe_m_s: pr.rail_vel_m_s,
            rail_acc_probe_m_s2: pr.rail_acc_m_s2,
            sleeper_disp_probe_m: pr.sleeper_disp_m,
            irregularity_m: irr,
        }
    };
    let mut history = Vec::with_capacity(total + 1);
    history.push(row(0.0, wheel.u[1], r));
    let mut q_c = p;
    req.header.kind = kind::STEP;
    req.n_wheels = 1;
    for k in 0..total {
        let t = k as f64 * dt;
        let x_c = x_at(t + theta * dt);
        if !(0.0..=len).contains(&x_c) {
            break;
        }
        req.header.step_index = k as i64;
        req.header.time_s = t;
        req.header.sequence += 1;
        let w = &mut req.wheels[0];
        w.x_m = x_c;
        let t1 = (k + 1) as f64 * dt; // as the in-process run counts time
        w.x_end_m = x_at(t1);
        let (z_free, h_v) = vehicle.begin(&wheel);
        let r_c = flat.depth_at(x_c);
        match mode {
            VehicleCoupling::Exact | VehicleCoupling::Iterations => {
                if mode == VehicleCoupling::Iterations {
                    // Tentative step with no force: this step's free rail response and compliance.
                    req.header.flags = flags::TENTATIVE;
                    req.wheels[0].force_n = 0.0;
                    let r = link.exchange(&req).map_err(tr)?;
                    exchanges += 1;
                    check("tentative step", r)?;
                    next_w_free = r.wheels[0].w_free_m;
                    next_h = r.compliance[0];
                }
                let d = z_free - next_w_free - r_c;
                let a = next_h + h_v;
                let mut q = [q_c];
                contact.solve(&laws, &[d], &[a], &mut q)?;
                q_c = q[0];
                let w = &mut req.wheels[0];
                w.force_n = q_c;
                w.next_x_m = x_at(t1 + theta * dt);
                let prepare = mode == VehicleCoupling::Exact && w.next_x_m <= len && k + 1 < total;
                req.header.flags = if prepare { flags::PREPARE_NEXT } else { 0 };
            }
            VehicleCoupling::Explicit => {
                let w = &mut req.wheels[0];
                w.disp_m = z_free - h_v * q_c;
                w.irregularity_m = r_c;
                req.header.flags = 0;
            }
        }
        let r = link.exchange(&req).map_err(tr)?;
        exchanges += 1;
        check("step", r)?;
        if mode == VehicleCoupling::Explicit {
            q_c = r.wheels[0].contact_force_n;
        }
        wheel = vehicle.finish(&wheel, q_c);
        next_w_free = r.wheels[0].next_w_free_m;
        next_h = r.next_compliance[0];
        history.push(row(t1, wheel.u[1], r));
    }
    Ok(VehicleRun { history, exchanges })
}

/// An [`Exchange`] that calls a [`super::Session`] directly (no transport): for tests and as a
/// reference for what the transport adds.
#[derive(Debug)]
pub struct DirectLink {
    /// The server side.
    pub session: super::Session,
    response: Response,
}

impl DirectLink {
    /// Wraps a session.
    #[must_use]
    pub fn new(session: super::Session) -> Self {
        Self {
            session,
            response: Response::default(),
        }
    }
}

/// Never produced: a direct call cannot fail in transport.
#[derive(Debug, Error)]
#[error("unreachable")]
pub struct NoTransportError;

impl Exchange for DirectLink {
    type Error = NoTransportError;
    fn exchange(&mut self, request: &Request) -> Result<&Response, NoTransportError> {
        debug_assert_eq!(request.header.version, PROTOCOL_VERSION);
        self.session.handle(request, &mut self.response);
        Ok(&self.response)
    }
}

/// Wraps an [`Exchange`] and records the duration of every round trip in an HDR histogram
/// (ns, 3 significant digits; recording does not allocate).
#[derive(Debug)]
pub struct TimedLink<E> {
    /// The wrapped link.
    pub inner: E,
    /// Round-trip times, ns.
    pub histogram: hdrhistogram::Histogram<u64>,
}

impl<E> TimedLink<E> {
    /// Wraps `inner`.
    #[must_use]
    pub fn new(inner: E) -> Self {
        Self {
            inner,
            histogram: crate::bench::histogram(),
        }
    }

    /// `(p50, p99, max)` of the recorded round trips, µs.
    #[must_use]
    pub fn percentiles_us(&self) -> (f64, f64, f64) {
        let h = &self.histogram;
        if h.is_empty() {
            return (0.0, 0.0, 0.0);
        }
        let q = |p: f64| h.value_at_quantile(p) as f64 / 1e3;
        (q(0.5), q(0.99), h.max() as f64 / 1e3)
    }
}

impl<E: Exchange> Exchange for TimedLink<E> {
    type Error = E::Error;
    fn exchange(&mut self, request: &Request) -> Result<&Response, E::Error> {
        let t = std::time::Instant::now();
        let r = self.inner.exchange(request);
        let _ = self
            .histogram
            .record((t.elapsed().as_nanos() as u64).max(1));
        r
    }
}
