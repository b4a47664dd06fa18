//! `railtrack serve`: the session behind the iceoryx2 ports, with client-liveness checks.

use std::time::{Duration, Instant};

use super::link::open_server;
use super::protocol::{self, Request, Response};
use super::session::{Outcome, Session};
use super::transport::{TransportConfig, TransportError, WaitMode};
use crate::scenario::Scenario;

/// Server settings.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    /// Instance name: the services are `railtrack/<instance>/…`.
    pub instance: String,
    /// How the server waits for requests.
    pub wait: WaitMode,
    /// How long the owner of the session may be silent before the server checks whether it
    /// is still alive (and runs iceoryx2's dead-node cleanup): 200 ms. The check runs on its
    /// own clock, whatever other clients send, so a killed or exited owner's session is free
    /// within about twice this.
    pub liveness_check: Duration,
    /// The transport (default iceoryx2).
    pub transport: TransportConfig,
}

impl ServeOptions {
    /// Server of `instance` with the adaptive hybrid wait ([`WaitMode::Spin`]) and a 200 ms
    /// liveness check.
    #[must_use]
    pub fn new(instance: &str) -> Self {
        Self {
            instance: instance.to_string(),
            wait: WaitMode::Spin,
            liveness_check: Duration::from_millis(200),
            transport: TransportConfig::default(),
        }
    }
}

/// What a server run did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ServeStats {
    /// Requests answered.
    pub requests: u64,
    /// Handshakes accepted.
    pub sessions: u64,
    /// Clients found dead while connected.
    pub clients_lost: u64,
}

/// Why `serve` stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The scenario's track cannot be stepped (e.g. its effective stiffness does not factorize,
    /// or a probe is off the track).
    #[error("track: {0}")]
    Track(#[from] crate::solver::TrackError),
    /// The transport failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
}

/// Serves `scenario`'s track until a shutdown request or a termination signal. `log` receives
/// one line per session event.
///
/// # Errors
/// [`ServeError::Track`] for a track that cannot be stepped, [`ServeError::Transport`] for
/// iceoryx2 failures.
pub fn serve(
    scenario: &Scenario,
    opts: &ServeOptions,
    log: &mut dyn FnMut(&str),
) -> Result<ServeStats, ServeError> {
    let mut session = Session::new(scenario, opts.wait.code())?;
    session.set_instance_name(&opts.instance);
    let mut ports = open_server(&opts.transport, &opts.instance)?;
    let mut stats = ServeStats::default();
    // When the owner of the session last showed it is alive (a request, or a check).
    let mut owner_seen = Instant::now();
    loop {
        let deadline =
            (owner_seen + opts.liveness_check).max(Instant::now() + Duration::from_millis(1));
        // What the log says about the request just answered.
        let mut outcome = Outcome::Continue;
        let mut refusal = None;
        let (mut req_kind, mut req_step, mut req_wheels, mut req_coupling, mut req_wait) =
            (0, 0, 0, 0, 0);
        let served = ports.serve_one(
            opts.wait,
            deadline,
            &mut |client, req: &Request, resp: &mut Response| {
                if session.owner() == Some(client) {
                    owner_seen = Instant::now();
                }
                outcome = session.handle_from(client, req, resp);
                if req.header.kind == protocol::kind::HANDSHAKE && session.owner() == Some(client) {
                    owner_seen = Instant::now();
                }
                if resp.header.status != protocol::status::OK {
                    refusal = Some((resp.header.status, resp.message_str().to_string()));
                }
                (req_kind, req_step, req_wheels, req_coupling, req_wait) = (
                    req.header.kind,
                    req.header.step_index,
                    req.n_wheels,
                    req.coupling,
                    req.wait,
                );
            },
        );
        match served {
            Ok(true) => {
                stats.requests += 1;
                if let Some((code, text)) = refusal {
                    log(&format!(
                        "refused request (kind {req_kind}, step {req_step}): status {code}: {text}"
                    ));
                } else if req_kind == protocol::kind::HANDSHAKE {
                    stats.sessions += 1;
                    log(&format!(
                        "session {}: {req_wheels} wheel(s), coupling {}, client waits {req_wait}",
                        stats.sessions,
                        if req_coupling == protocol::coupling::FORCE {
                            "force"
                        } else {
                            "displacement"
                        },
                    ));
                }
                if outcome == Outcome::Shutdown {
                    log("shutdown requested");
                    return Ok(stats);
                }
            }
            Ok(false) => ports.idle(),
            Err(TransportError::Interrupted) => {
                log("interrupted");
                return Ok(stats);
            }
            Err(e @ TransportError::ClientPorts { .. }) => {
                // A client's own services are unusable: its request reached no session and
                // gets no answer; everyone else is served.
                stats.requests += 1;
                log(&format!("{e}; its request was not answered"));
            }
            Err(e) => return Err(e.into()),
        }
        // The owner's liveness, on its own clock: checked once it has been silent for
        // `liveness_check`, however busy other clients keep the server.
        if owner_seen.elapsed() >= opts.liveness_check {
            if let Some(owner) = session.owner() {
                if ports.client_alive(owner) {
                    owner_seen = Instant::now();
                } else {
                    session.disconnect();
                    stats.clients_lost += 1;
                    log("client gone (its publisher left the request service); waiting for a new handshake");
                }
            } else {
                owner_seen = Instant::now();
            }
        }
    }
}
