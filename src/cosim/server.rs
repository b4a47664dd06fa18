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
    /// How many clients may have the instance open at once (1 ..= [`MAX_ADMITTED_CLIENTS`],
    /// default [`DEFAULT_MAX_CLIENTS`]): every request of one more is answered `BUSY`, saying
    /// how many are admitted and when to retry.
    pub max_clients: usize,
}

/// Most clients a server admits at once: the request service has room for
/// [`super::transport::MAX_CLIENTS`] publishers, and one is kept so that the next client
/// still reaches the server and gets its refusal.
pub const MAX_ADMITTED_CLIENTS: usize = super::transport::MAX_CLIENTS - 1;

/// Clients a server admits by default (`railtrack serve --max-clients`): all it can.
pub const DEFAULT_MAX_CLIENTS: usize = MAX_ADMITTED_CLIENTS;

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
            max_clients: DEFAULT_MAX_CLIENTS,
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
    /// An option out of its range (the message names it, its value and the range).
    #[error("{0}")]
    Options(String),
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
    if !(1..=MAX_ADMITTED_CLIENTS).contains(&opts.max_clients) {
        return Err(ServeError::Options(format!(
            "max_clients = {}: must be in [1, {MAX_ADMITTED_CLIENTS}] (the services have room \
             for {} clients, one kept to refuse the next)",
            opts.max_clients,
            super::transport::MAX_CLIENTS
        )));
    }
    let mut ports = open_server(&opts.transport, &opts.instance)?;
    let mut stats = ServeStats::default();
    // The clients admitted (each has sent a request and was answered); departed ones are
    // dropped when a client beyond the limit comes, and when the server is idle.
    let mut admitted: Vec<u128> = Vec::with_capacity(opts.max_clients);
    let mut full = false;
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
                (req_kind, req_step, req_wheels, req_coupling, req_wait) = (
                    req.header.kind,
                    req.header.step_index,
                    req.n_wheels,
                    req.coupling,
                    req.wait,
                );
                if !admitted.contains(&client) {
                    if admitted.len() >= opts.max_clients {
                        let text = format!(
                            "instance {:?} admits at most {} client(s) at once (railtrack serve \
                             --max-clients, at most {MAX_ADMITTED_CLIENTS}) and has them: retry \
                             when one closes (one that exited is noticed at once, one killed \
                             within 0.5 s)",
                            opts.instance, opts.max_clients
                        );
                        session.refuse_client(req, resp, &text);
                        refusal = Some((resp.header.status, text));
                        full = true;
                        return;
                    }
                    admitted.push(client);
                }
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
            },
        );
        if full || (matches!(served, Ok(false)) && admitted.len() >= opts.max_clients) {
            admitted.retain(|&id| ports.client_alive(id));
            full = false;
        }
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
