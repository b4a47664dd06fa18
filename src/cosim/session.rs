//! The server's state machine, independent of the transport: one [`Request`] in, one
//! [`Response`] out. The track side of every request is computed by the typed
//! [`TrackSession`]; this module only checks the protocol (version, kind, ownership, sequence,
//! flags) and converts the wire messages to and from the typed step. Every request is
//! validated completely before anything changes, so a refused request leaves the state exactly
//! as it was.

use super::protocol::{
    contact_model, coupling, flags, kind, status, wait, Request, Response, MAX_WHEELS,
    PROTOCOL_VERSION,
};
use super::wire::{wheel_step, write_answer, write_probes};
use crate::contact::ContactLaw;
use crate::scenario::model::Num;
use crate::scenario::Scenario;
use crate::track::{
    Coupling, SessionSetup, StepError, StepErrorKind, StepInput, TrackSession,
    TrackSessionSnapshot, WheelSetup, WheelStep,
};
use crate::track::{TrackError, TrackState};

/// What the server loop does after a request.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Keep serving.
    Continue,
    /// The client asked to shut down (after the response is sent).
    Shutdown,
}

/// A refused request: status code and text.
#[derive(Debug, Clone, PartialEq)]
struct Refusal(i32, String);

type Check<T> = Result<T, Refusal>;

fn refuse<T>(code: i32, text: String) -> Check<T> {
    Err(Refusal(code, text))
}

impl From<StepError> for Refusal {
    fn from(e: StepError) -> Self {
        let code = match e.kind {
            StepErrorKind::NotStarted => status::NOT_CONNECTED,
            StepErrorKind::InvalidValue => status::INVALID_VALUE,
            StepErrorKind::WheelCount => status::WHEEL_COUNT,
            StepErrorKind::OffTrack => status::OFF_TRACK,
            StepErrorKind::ContactFailed => status::CONTACT_FAILED,
            StepErrorKind::State => status::CHECKPOINT_FAILED,
        };
        Refusal(code, e.message)
    }
}

/// The dynamic state of a [`Session`] ([`Session::snapshot`]).
#[derive(Debug, Clone, PartialEq)]
pub struct SessionSnapshot {
    connected: bool,
    owner: Option<u128>,
    client_wait: u32,
    lateral: bool,
    track: TrackSessionSnapshot,
}

/// The co-simulation session of one server: a [`TrackSession`], the client that owns it, and
/// the wire buffers of the conversion.
#[derive(Debug, Clone)]
pub struct Session {
    track: TrackSession,
    server_wait: u32,
    scenario_contact: crate::scenario::model::Contact,
    connected: bool,
    /// The client that owns the session (its transport identity).
    owner: Option<u128>,
    instance: String,
    client_wait: u32,
    /// The session was opened with [`flags::LATERAL`] (a 3-D track's lateral session).
    lateral: bool,
    setup: Vec<WheelSetup>,
    next_x: Vec<f64>,
    steps: Vec<WheelStep>,
}

impl Session {
    /// A server session for the track of `scenario` (the vehicle lives in the client), with
    /// room for [`MAX_WHEELS`] wheels; `server_wait` is reported in every answer ([`wait`]).
    /// On a 3-D track (`track.model = "3d"`) a client opens a lateral session with
    /// [`flags::LATERAL`], or a vertical one without it (lateral forces and offsets zero).
    ///
    /// # Errors
    /// A probe off the track, a rail profile that cannot be read, or a singular effective
    /// stiffness.
    pub fn new(scenario: &Scenario, server_wait: u32) -> Result<Self, TrackError> {
        Ok(Self {
            track: TrackSession::new(scenario, MAX_WHEELS)?,
            server_wait,
            scenario_contact: scenario.contact.clone(),
            connected: false,
            owner: None,
            instance: String::new(),
            client_wait: wait::BUSY,
            lateral: false,
            setup: Vec::with_capacity(MAX_WHEELS),
            next_x: Vec::with_capacity(MAX_WHEELS),
            steps: Vec::with_capacity(MAX_WHEELS),
        })
    }

    /// Whether a handshake has been accepted.
    #[must_use]
    pub fn is_connected(&self) -> bool {
        self.connected
    }

    /// How the connected client waits ([`wait`]).
    #[must_use]
    pub fn client_wait(&self) -> u32 {
        self.client_wait
    }

    /// Current step index.
    #[must_use]
    pub fn step_index(&self) -> i64 {
        self.track.step_index()
    }

    /// The committed track state (two rails: the symmetric part, then the antisymmetric one).
    #[must_use]
    pub fn track_state(&self) -> TrackState {
        self.track.track_state()
    }

    /// The typed track side of the session.
    #[must_use]
    pub fn track_session(&self) -> &TrackSession {
        &self.track
    }

    /// Forgets the client (e.g. after it died); a new handshake starts a new session.
    pub fn disconnect(&mut self) {
        self.connected = false;
        self.owner = None;
        self.track.stop();
    }

    /// The instance name used in messages (`railtrack serve --instance`).
    pub fn set_instance_name(&mut self, name: &str) {
        self.instance = name.to_string();
    }

    /// The client that owns the session, if one is connected.
    #[must_use]
    pub fn owner(&self) -> Option<u128> {
        self.owner.filter(|_| self.connected)
    }

    /// Handles one request of an anonymous client (one client only: no ownership checks
    /// between clients), writing the complete answer into `out`.
    pub fn handle(&mut self, req: &Request, out: &mut Response) -> Outcome {
        self.handle_from(0, req, out)
    }

    /// Handles one request from client `client` (its transport identity). A live session
    /// belongs to the client whose handshake opened it: another client's handshake is refused
    /// with `BUSY`, its other requests (but PING) with `NOT_OWNER`; the owner's SHUTDOWN or
    /// RELEASE, or its death ([`Self::disconnect`]), frees the session.
    pub fn handle_from(&mut self, client: u128, req: &Request, out: &mut Response) -> Outcome {
        self.begin_answer(req, out);
        let mut outcome = Outcome::Continue;
        let result = if req.header.version == PROTOCOL_VERSION {
            self.dispatch(client, req, out, &mut outcome)
        } else {
            refuse(status::VERSION_MISMATCH, version_text(req.header.version))
        };
        if let Err(Refusal(code, text)) = result {
            self.write_refusal(out, code, &text);
        }
        outcome
    }

    /// Answers a request of a client the server does not admit (it already serves as many
    /// clients as it may, `railtrack serve --max-clients`): `BUSY` with `text`; nothing
    /// changes.
    pub fn refuse_client(&self, req: &Request, out: &mut Response, text: &str) {
        self.begin_answer(req, out);
        self.write_refusal(out, status::BUSY, text);
    }

    fn write_refusal(&self, out: &mut Response, code: i32, text: &str) {
        let step_index = self.track.step_index();
        out.header.status = code;
        out.header.step_index = step_index;
        out.header.time_s = step_index as f64 * self.track.dt_s();
        out.n_wheels = 0;
        out.n_probes = 0;
        out.set_message(text);
    }

    /// The parts of every answer: the request's header, this track's scheme and sizes.
    fn begin_answer(&self, req: &Request, out: &mut Response) {
        let step_index = self.track.step_index();
        out.header = req.header;
        out.header.version = PROTOCOL_VERSION;
        out.header.flags = 0;
        out.header.status = status::OK;
        out.header.step_index = step_index;
        out.header.time_s = step_index as f64 * self.track.dt_s();
        let scheme = self.track.integrator();
        out.dt_s = self.track.dt_s();
        out.theta = scheme.theta;
        out.beta = scheme.beta;
        out.gamma = scheme.gamma;
        out.alpha_m = scheme.alpha_m;
        out.alpha_f = scheme.alpha_f;
        out.integrator = scheme.code();
        out.track_length_m = self.track.track().length_m();
        out.n_dof = self.track.track().n_dof() as u32;
        out.wait = self.server_wait;
        out.n_wheels = 0;
        out.n_probes = 0;
        out.message[0] = 0;
    }

    fn dispatch(
        &mut self,
        client: u128,
        req: &Request,
        out: &mut Response,
        outcome: &mut Outcome,
    ) -> Check<()> {
        let foreign = self.connected && self.owner.is_some_and(|o| o != client);
        match req.header.kind {
            kind::PING => Ok(()),
            k if foreign && k != kind::PING => Err(self.foreign_refusal(k)),
            // Before a handshake only HANDSHAKE and PING are served: an idle server cannot be
            // stopped or released by a process that never opened a session.
            kind::RELEASE => {
                self.require_connected()?;
                self.disconnect();
                Ok(())
            }
            kind::SHUTDOWN => {
                self.require_connected()?;
                self.disconnect();
                *outcome = Outcome::Shutdown;
                Ok(())
            }
            kind::HANDSHAKE => {
                self.handshake(req, out)?;
                self.owner = Some(client);
                Ok(())
            }
            kind::STEP => self.step(req, out),
            kind::RESET => {
                self.require_connected()?;
                let o = self.track.reset()?;
                write_probes(o, out, self.lateral);
                out.header.step_index = 0;
                out.header.time_s = 0.0;
                Ok(())
            }
            kind::CHECKPOINT => self.checkpoint(req),
            kind::RESTORE => self.restore(req, out),
            k => refuse(
                status::UNKNOWN_KIND,
                format!("header.kind = {k}: expected 1 (handshake) … 8 (release)"),
            ),
        }
    }

    fn foreign_refusal(&self, k: u32) -> Refusal {
        let name = if self.instance.is_empty() {
            String::new()
        } else {
            format!(" {:?}", self.instance)
        };
        if k == kind::HANDSHAKE {
            Refusal(
                status::BUSY,
                format!(
                    "instance{name} is busy: another client owns its session (at step {}); retry \
                     once it releases it (the session of an owner that exited is free within \
                     0.5 s), or start another instance (railtrack serve --instance OTHER)",
                    self.track.step_index()
                ),
            )
        } else {
            Refusal(
                status::NOT_OWNER,
                format!(
                    "header.kind = {k}: the session of instance{name} belongs to another client; \
                     send a handshake once it is free"
                ),
            )
        }
    }

    /// The contact law of a handshake.
    fn handshake_law(&self, req: &Request) -> Check<ContactLaw> {
        let p = req.contact_parameter;
        if !(p.is_finite() && p >= 0.0) {
            return refuse(
                status::INVALID_VALUE,
                format!(
                    "contact_parameter = {}: must be finite and ≥ 0 (0 = the scenario's)",
                    Num(p)
                ),
            );
        }
        let c = &self.scenario_contact;
        Ok(match req.contact_model {
            contact_model::SCENARIO => ContactLaw::from_params(c),
            contact_model::LINEAR => ContactLaw::Linear {
                stiffness_n_m: if p > 0.0 { p } else { c.linear_stiffness_n_m },
            },
            contact_model::HERTZ => ContactLaw::Hertz {
                g: if p > 0.0 { p } else { c.hertz_g },
            },
            m => {
                return refuse(
                    status::INVALID_VALUE,
                    format!("contact_model = {m}: expected 0 (scenario), 1 (linear) or 2 (hertz)"),
                )
            }
        })
    }

    /// The protocol's checks of a handshake (the typed start checks the wheels).
    fn check_handshake(&self, req: &Request) -> Check<Coupling> {
        let n = req.n_wheels as usize;
        if !(1..=MAX_WHEELS).contains(&n) {
            return refuse(
                status::WHEEL_COUNT,
                format!("n_wheels = {n}: must be in 1..={MAX_WHEELS}"),
            );
        }
        let dt = self.track.dt_s();
        if !(req.dt_s.is_finite() && (req.dt_s - dt).abs() <= 1e-12 * dt) {
            return refuse(
                status::DT_MISMATCH,
                format!(
                    "dt_s = {}: the server integrates with solver.dt_s = {dt} s (start it with \
                     --set solver.dt_s=… to change)",
                    Num(req.dt_s)
                ),
            );
        }
        let coupling = match req.coupling {
            coupling::DISPLACEMENT => Coupling::Displacement,
            coupling::FORCE => Coupling::Force,
            c => {
                return refuse(
                    status::INVALID_VALUE,
                    format!("coupling = {c}: expected 1 (displacement) or 2 (force)"),
                )
            }
        };
        if req.wait > wait::BLOCK {
            return refuse(
                status::INVALID_VALUE,
                format!("wait = {}: expected 0, 1 or 2", req.wait),
            );
        }
        if req.header.flags & !(flags::PREPARE_NEXT | flags::LATERAL) != 0 {
            return refuse(
                status::INVALID_VALUE,
                format!(
                    "header.flags = {:#x}: a handshake takes only PREPARE_NEXT (2) and LATERAL (4)",
                    req.header.flags
                ),
            );
        }
        if req.header.flags & flags::LATERAL != 0 && !self.track.track().is_3d() {
            return refuse(
                status::INVALID_VALUE,
                "header.flags has LATERAL (4): this server's track is vertical (track.model = \
                 \"vertical\"); serve a scenario with track.model = \"3d\" for lateral forces"
                    .to_string(),
            );
        }
        for (j, w) in req.wheels[..n].iter().enumerate() {
            if w.reserved != 0 {
                return refuse(
                    status::INVALID_VALUE,
                    format!("wheels[{j}].reserved = {}: must be 0", w.reserved),
                );
            }
            if w.rail > u32::from(u8::MAX) {
                return refuse(
                    status::INVALID_VALUE,
                    format!(
                        "wheels[{j}].rail = {}: this track has {} rail(s)",
                        w.rail,
                        self.track.track().n_rails()
                    ),
                );
            }
        }
        Ok(coupling)
    }

    fn handshake(&mut self, req: &Request, out: &mut Response) -> Check<()> {
        let coupling = self.check_handshake(req)?;
        let law = self.handshake_law(req)?;
        let n = req.n_wheels as usize;
        let prepare = req.header.flags & flags::PREPARE_NEXT != 0;
        let lateral = req.header.flags & flags::LATERAL != 0;
        self.setup.clear();
        self.next_x.clear();
        for w in &req.wheels[..n] {
            let (y, e) = if lateral {
                (w.lateral_force_n, w.contact_offset_m)
            } else {
                (0.0, 0.0)
            };
            self.setup.push(WheelSetup {
                x_m: w.x_end_m,
                static_load_n: w.static_load_n,
                radius_m: w.radius_m,
                rail: w.rail as u8,
                lateral_force_n: y,
                contact_offset_m: e,
            });
            self.next_x.push(w.next_x_m);
        }
        let setup = SessionSetup {
            wheels: &self.setup,
            coupling,
            law: Some(law),
            next_x_m: prepare.then_some(&self.next_x[..]),
        };
        let o = self.track.start(&setup)?;
        write_answer(o, out, lateral);
        out.header.step_index = 0;
        out.header.time_s = 0.0;
        self.connected = true;
        self.client_wait = req.wait;
        self.lateral = lateral;
        Ok(())
    }

    fn require_connected(&self) -> Check<()> {
        if self.connected {
            Ok(())
        } else {
            refuse(
                status::NOT_CONNECTED,
                "no session: send a handshake (kind 1) first".to_string(),
            )
        }
    }

    /// A step: the protocol's checks, the typed step, the answer.
    fn step(&mut self, req: &Request, out: &mut Response) -> Check<()> {
        self.require_connected()?;
        let h = &req.header;
        let (k, dt) = (self.track.step_index(), self.track.dt_s());
        if h.step_index != k {
            return refuse(
                status::OUT_OF_SEQUENCE,
                format!(
                    "header.step_index = {}: the server is at step {k} (steps go from k to k + 1)",
                    h.step_index
                ),
            );
        }
        let t = k as f64 * dt;
        if !(h.time_s.is_finite() && (h.time_s - t).abs() <= 1e-9 * dt.max(t.abs())) {
            return refuse(
                status::DT_MISMATCH,
                format!(
                    "header.time_s = {}: step {k} is at {t} s with Δt = {dt} s",
                    Num(h.time_s)
                ),
            );
        }
        let n = self.track.n_wheels();
        if req.n_wheels as usize != n {
            return refuse(
                status::WHEEL_COUNT,
                format!("n_wheels = {}: the handshake fixed {n}", req.n_wheels),
            );
        }
        if h.flags & !(flags::TENTATIVE | flags::PREPARE_NEXT | flags::LATERAL) != 0 {
            return refuse(
                status::INVALID_VALUE,
                format!("header.flags = {:#x}: unknown bits", h.flags),
            );
        }
        let lateral = h.flags & flags::LATERAL != 0;
        if lateral != self.lateral {
            return refuse(
                status::INVALID_VALUE,
                format!(
                    "header.flags = {:#x}: the session was opened {} LATERAL (4), and each of \
                     its steps is sent {} it",
                    h.flags,
                    if self.lateral { "with" } else { "without" },
                    if self.lateral { "with" } else { "without" },
                ),
            );
        }
        self.steps.clear();
        self.steps.extend(req.wheels[..n].iter().map(wheel_step));
        let input = StepInput {
            wheels: &self.steps,
            tentative: h.flags & flags::TENTATIVE != 0,
            prepare_next: h.flags & flags::PREPARE_NEXT != 0,
        };
        let o = self.track.step(&input)?;
        write_answer(o, out, lateral);
        out.header.step_index = o.step_index;
        out.header.time_s = o.step_index as f64 * dt;
        Ok(())
    }

    fn checkpoint(&mut self, req: &Request) -> Check<()> {
        self.require_connected()?;
        let path = req.path_str();
        if path.is_empty() {
            return refuse(status::INVALID_VALUE, "path: empty".to_string());
        }
        let bytes = self
            .track
            .checkpoint_bytes()
            .map_err(|e| Refusal(status::CHECKPOINT_FAILED, e))?;
        std::fs::write(path, bytes)
            .map_err(|e| Refusal(status::CHECKPOINT_FAILED, format!("path = {path}: {e}")))?;
        Ok(())
    }

    fn restore(&mut self, req: &Request, out: &mut Response) -> Check<()> {
        self.require_connected()?;
        let path = req.path_str();
        let bytes = std::fs::read(path)
            .map_err(|e| Refusal(status::CHECKPOINT_FAILED, format!("path = {path}: {e}")))?;
        self.track
            .restore_bytes(&bytes)
            .map_err(|e| Refusal(status::CHECKPOINT_FAILED, format!("path = {path}: {e}")))?;
        let k = self.track.step_index();
        out.header.step_index = k;
        out.header.time_s = k as f64 * self.track.dt_s();
        write_probes(self.track.output(), out, self.lateral);
        Ok(())
    }

    /// The session's dynamic state in memory (what [`Self::checkpoint_bytes`] holds, without
    /// the track data): cheap to take and to restore, for hosts that roll steps back (FMU
    /// states).
    #[must_use]
    pub fn snapshot(&self) -> SessionSnapshot {
        SessionSnapshot {
            connected: self.connected,
            owner: self.owner,
            client_wait: self.client_wait,
            lateral: self.lateral,
            track: self.track.snapshot(),
        }
    }

    /// Copies a snapshot of this session back in (into `self`'s buffers: no allocation when
    /// the sizes agree).
    ///
    /// # Errors
    /// A snapshot of another track (other sizes); nothing changes then.
    pub fn restore_snapshot(&mut self, s: &SessionSnapshot) -> Result<(), String> {
        self.track
            .restore_snapshot(&s.track)
            .map_err(|e| e.to_string())?;
        self.connected = s.connected;
        self.owner = s.owner;
        self.client_wait = s.client_wait;
        self.lateral = s.lateral;
        Ok(())
    }

    /// The session's complete state as bytes (the in-memory form of a checkpoint, for
    /// embedding hosts: C ABI, FMU state get/set).
    ///
    /// # Errors
    /// The encoder failed.
    pub fn checkpoint_bytes(&self) -> Result<Vec<u8>, String> {
        self.track.checkpoint_bytes()
    }

    /// Restores a state written by [`Self::checkpoint_bytes`] (or a checkpoint file). The
    /// checkpoint must belong to this track (the same track data, Δt and integrator); it brings
    /// its own wheels, coupling, contact laws, warm start and probes. Nothing changes when it is
    /// refused.
    ///
    /// # Errors
    /// Bytes that do not decode, or a checkpoint of another track, step or integrator.
    pub fn restore_bytes(&mut self, bytes: &[u8]) -> Result<(), String> {
        self.track.restore_bytes(bytes)?;
        self.connected = true;
        Ok(())
    }
}

/// The text of a VERSION_MISMATCH.
pub(crate) fn version_text(version: u32) -> String {
    format!(
        "header.version = {version}: this server speaks protocol {PROTOCOL_VERSION} (messages \
         sized to the session on the railtrack/<instance>/v3/ services, the integrator in the \
         handshake answer); rebuild the client against interfaces/railtrack_cosim.h of this \
         release"
    )
}
