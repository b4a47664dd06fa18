//! The zenoh transport (feature `zenoh`): the protocol's messages between hosts.
//!
//! The same message bytes as over iceoryx2 (PROTOCOL.md, "Messages": a 64-byte header and the
//! sections it announces, native byte order), under the same names as key expressions:
//!
//! | key expression | who declares | carries |
//! |---|---|---|
//! | `railtrack/<instance>/v3/request` | client publisher, server subscriber | requests; attachment: the client id (16 bytes, little endian) |
//! | `railtrack/<instance>/v3/response/<id>` | server publisher, client subscriber | that client's answers (`<id>`: 32 lowercase hex digits) |
//! | `railtrack/<instance>/server` | server liveliness token | a server is up |
//! | `railtrack/<instance>/client/<id>` | client liveliness token | the client is alive |
//!
//! The client id is the client's zenoh session id. Liveness: a client whose token disappears
//! (its session closed, its process killed, or its link lost beyond zenoh's lease) is gone, as
//! a client whose iceoryx2 publisher left the request service. Messages are published reliably,
//! with congestion control `Block` and `express` (no batching). zenoh has no event services:
//! a waiting side polls its subscriber's queue (`busy`), polls and then blocks on it (`spin`),
//! or blocks (`block`).

use std::collections::{HashMap, HashSet};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use zenoh::handlers::FifoChannelHandler;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;
use zenoh::sample::{Sample, SampleKind};
use zenoh::{Session, Wait};

use super::message::{decode_response, encode_request, encode_response, request_len, response_len};
use super::protocol::{self, Request, Response};
use super::transport::{
    answer_message, answer_service_names, check_instance, initial_sequence, sequence_of,
    ServerTransport, SpinBudget, TransportError, WaitMode,
};

fn zerr<E: std::fmt::Display>(what: &'static str) -> impl Fn(E) -> TransportError {
    move |e| TransportError::Zenoh(format!("{what}: {e}"))
}

static INTERRUPTED: AtomicBool = AtomicBool::new(false);

extern "C" fn on_termination(_: libc::c_int) {
    INTERRUPTED.store(true, Ordering::SeqCst);
}

/// Ctrl-C and SIGTERM end a zenoh side's waits as iceoryx2's signal handling does for its
/// nodes (installed only once [`super::signals::handle_termination_signals`] was called).
fn handle_termination_requests() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let handler = on_termination as extern "C" fn(libc::c_int) as libc::sighandler_t;
        // SAFETY: the handler only stores to an atomic (async-signal-safe).
        unsafe {
            libc::signal(libc::SIGINT, handler);
            libc::signal(libc::SIGTERM, handler);
        }
    });
}

fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::SeqCst)
}

/// Where a side's zenoh configuration comes from.
#[derive(Debug, Clone, Copy)]
pub(crate) enum ConfigSource<'a> {
    /// A JSON5 file, or zenoh's defaults.
    File(Option<&'a Path>),
    /// JSON5 text.
    Json5(&'a str),
}

/// A zenoh configuration (JSON5) for one side of a pair on this host over TCP port `port`:
/// the server listens on `tcp/127.0.0.1:<port>`, the client connects there (retrying every
/// 20 ms until it is up); no multicast scouting, so that pairs running side by side never meet.
#[must_use]
pub fn loopback_config_json5(port: u16, server: bool) -> String {
    let ends = if server {
        format!(r#"listen: {{ endpoints: ["tcp/127.0.0.1:{port}"] }}"#)
    } else {
        format!(
            r#"listen: {{ endpoints: [] }}, connect: {{ endpoints: ["tcp/127.0.0.1:{port}"], retry: {{ period_init_ms: 20, period_max_ms: 200, period_increase_factor: 1.5 }} }}"#
        )
    };
    format!(
        r#"{{ mode: "peer", {ends}, scouting: {{ multicast: {{ enabled: false }}, gossip: {{ enabled: false }} }} }}"#
    )
}

fn open_session(config: ConfigSource<'_>) -> Result<Session, TransportError> {
    let config = match config {
        ConfigSource::File(Some(p)) => zenoh::Config::from_file(p).map_err(|e| {
            TransportError::Zenoh(format!("zenoh configuration {}: {e}", p.display()))
        })?,
        ConfigSource::File(None) => zenoh::Config::default(),
        ConfigSource::Json5(text) => zenoh::Config::from_json5(text)
            .map_err(|e| TransportError::Zenoh(format!("zenoh configuration {text}: {e}")))?,
    };
    if super::signals::termination_signals() {
        handle_termination_requests();
    }
    zenoh::open(config).wait().map_err(zerr("open session"))
}

fn session_id(session: &Session) -> u128 {
    u128::from_le_bytes(session.zid().to_le_bytes())
}

/// Waits for the next sample of `queue` until `deadline` in `mode`.
fn next_sample(
    queue: &FifoChannelHandler<Sample>,
    spin: &SpinBudget,
    mode: WaitMode,
    deadline: Instant,
) -> Result<Option<Sample>, TransportError> {
    let start = Instant::now();
    let spin_until = spin.budget(mode).map_or(deadline, |b| start + b);
    let mut polls: u32 = 0;
    loop {
        if let Some(s) = queue.try_recv().map_err(zerr("receive"))? {
            spin.record(start.elapsed());
            return Ok(Some(s));
        }
        polls = polls.wrapping_add(1);
        if polls.is_multiple_of(256) || mode != WaitMode::Busy {
            let now = Instant::now();
            if now >= deadline {
                return Ok(None);
            }
            if interrupted() {
                return Err(TransportError::Interrupted);
            }
            if now >= spin_until {
                let left = (deadline - now).min(Duration::from_millis(100));
                if let Some(s) = queue.recv_timeout(left).map_err(zerr("receive"))? {
                    spin.record(start.elapsed());
                    return Ok(Some(s));
                }
                continue;
            }
        }
        std::hint::spin_loop();
    }
}

/// The server side over zenoh.
pub(crate) struct ZenohServer {
    session: Session,
    requests: Subscriber<FifoChannelHandler<Sample>>,
    _token: LivelinessToken,
    _clients: Subscriber<()>,
    alive: Arc<Mutex<HashSet<u128>>>,
    answers: HashMap<u128, Publisher<'static>>,
    instance: String,
    request: Box<Request>,
    response: Box<Response>,
    wire: Vec<u8>,
    spin: SpinBudget,
}

impl ZenohServer {
    /// Opens the server side of `instance`.
    pub(crate) fn open(instance: &str, config: ConfigSource<'_>) -> Result<Self, TransportError> {
        check_instance(instance)?;
        let session = open_session(config)?;
        let [req, ..] = protocol::service_names(instance);
        let requests = session
            .declare_subscriber(req)
            .wait()
            .map_err(zerr("request subscriber"))?;
        let alive = Arc::new(Mutex::new(HashSet::new()));
        let seen = Arc::clone(&alive);
        let prefix = format!("railtrack/{instance}/client/");
        let clients = session
            .liveliness()
            .declare_subscriber(format!("{prefix}*"))
            .history(true)
            .callback(move |s: Sample| {
                let Some(id) = s
                    .key_expr()
                    .as_str()
                    .strip_prefix(&prefix)
                    .and_then(|h| u128::from_str_radix(h, 16).ok())
                else {
                    return;
                };
                if let Ok(mut set) = seen.lock() {
                    if s.kind() == SampleKind::Put {
                        set.insert(id);
                    } else {
                        set.remove(&id);
                    }
                }
            })
            .wait()
            .map_err(zerr("liveliness subscriber"))?;
        let token = session
            .liveliness()
            .declare_token(format!("railtrack/{instance}/server"))
            .wait()
            .map_err(zerr("liveliness token"))?;
        Ok(Self {
            session,
            requests,
            _token: token,
            _clients: clients,
            alive,
            answers: HashMap::new(),
            instance: instance.to_string(),
            request: Box::default(),
            response: Box::default(),
            wire: Vec::with_capacity(protocol::MAX_RESPONSE_BYTES),
            spin: SpinBudget::new(),
        })
    }

    /// Declares the answer publisher of `client` on its first request.
    fn open_answer(&mut self, client: u128) -> Result<(), TransportError> {
        if !self.answers.contains_key(&client) {
            let p = self
                .session
                .declare_publisher(answer_service_names(&self.instance, client)[0].clone())
                .congestion_control(CongestionControl::Block)
                .express(true)
                .wait()
                .map_err(zerr("response publisher"))?;
            self.answers.insert(client, p);
        }
        Ok(())
    }
}

impl ServerTransport for ZenohServer {
    fn serve_one(
        &mut self,
        mode: WaitMode,
        deadline: Instant,
        handle: &mut dyn FnMut(u128, &Request, &mut Response),
    ) -> Result<bool, TransportError> {
        let Some(sample) = next_sample(&self.requests, &self.spin, mode, deadline)? else {
            return Ok(false);
        };
        // Without a client id there is no one to answer.
        let Some(client) = sample.attachment().and_then(|a| {
            let b = a.to_bytes();
            <[u8; 16]>::try_from(&b[..]).ok().map(u128::from_le_bytes)
        }) else {
            return Ok(true);
        };
        let bytes = sample.payload().to_bytes();
        answer_message(
            &bytes,
            client,
            &mut self.request,
            &mut self.response,
            mode.code(),
            handle,
        );
        self.open_answer(client)?;
        let publisher = self
            .answers
            .get(&client)
            .ok_or_else(|| TransportError::Zenoh("response publisher".to_string()))?;
        self.wire.resize(response_len(&self.response), 0);
        encode_response(&self.response, &mut self.wire);
        publisher
            .put(&self.wire[..])
            .wait()
            .map_err(zerr("send response"))?;
        Ok(true)
    }

    fn idle(&mut self) {
        if let Ok(alive) = self.alive.lock() {
            self.answers.retain(|id, _| alive.contains(id));
        }
    }

    fn client_alive(&mut self, id: u128) -> bool {
        self.alive.lock().is_ok_and(|s| s.contains(&id))
    }
}

/// The client side over zenoh.
pub struct ZenohLink {
    _session: Session,
    publisher: Publisher<'static>,
    answers: Subscriber<FifoChannelHandler<Sample>>,
    _token: LivelinessToken,
    id: [u8; 16],
    wait: WaitMode,
    timeout: Duration,
    sequence: u64,
    request: Box<Request>,
    response: Box<Response>,
    wire: Vec<u8>,
    spin: SpinBudget,
}

impl std::fmt::Debug for ZenohLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ZenohLink")
            .field("id", &format_args!("{:032x}", u128::from_le_bytes(self.id)))
            .field("wait", &self.wait)
            .field("timeout", &self.timeout)
            .finish_non_exhaustive()
    }
}

impl ZenohLink {
    /// Opens the client side of `instance` with the zenoh configuration file `config` (or
    /// zenoh's defaults).
    ///
    /// # Errors
    /// Bad instance name, an unreadable configuration, or zenoh failures.
    pub fn open(
        instance: &str,
        config: Option<&Path>,
        wait: WaitMode,
        timeout: Duration,
    ) -> Result<Self, TransportError> {
        Self::open_with(instance, ConfigSource::File(config), wait, timeout)
    }

    pub(crate) fn open_with(
        instance: &str,
        config: ConfigSource<'_>,
        wait: WaitMode,
        timeout: Duration,
    ) -> Result<Self, TransportError> {
        check_instance(instance)?;
        let session = open_session(config)?;
        let id = session_id(&session);
        let [req, ..] = protocol::service_names(instance);
        let publisher = session
            .declare_publisher(req)
            .congestion_control(CongestionControl::Block)
            .express(true)
            .wait()
            .map_err(zerr("request publisher"))?;
        let answers = session
            .declare_subscriber(answer_service_names(instance, id)[0].clone())
            .wait()
            .map_err(zerr("response subscriber"))?;
        let token = session
            .liveliness()
            .declare_token(format!("railtrack/{instance}/client/{id:032x}"))
            .wait()
            .map_err(zerr("liveliness token"))?;
        Ok(Self {
            _session: session,
            publisher,
            answers,
            _token: token,
            id: id.to_le_bytes(),
            wait,
            timeout,
            sequence: initial_sequence(),
            request: Box::default(),
            response: Box::default(),
            wire: Vec::with_capacity(protocol::MAX_REQUEST_BYTES),
            spin: SpinBudget::new(),
        })
    }

    /// This client's id (its zenoh session id), as the server sees it.
    #[must_use]
    pub fn id(&self) -> u128 {
        u128::from_le_bytes(self.id)
    }

    /// Waits until a server subscribes to the request key expression.
    ///
    /// # Errors
    /// [`TransportError::Timeout`] if none appears within `timeout`.
    pub fn wait_for_server(&self, timeout: Duration) -> Result<(), TransportError> {
        let deadline = Instant::now() + timeout;
        loop {
            if self.server_ready()? {
                return Ok(());
            }
            if Instant::now() >= deadline {
                return Err(TransportError::Timeout(timeout));
            }
            if interrupted() {
                return Err(TransportError::Interrupted);
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// Whether a server subscribes to the request key expression now.
    ///
    /// # Errors
    /// zenoh failures.
    pub fn server_ready(&self) -> Result<bool, TransportError> {
        Ok(self
            .publisher
            .matching_status()
            .wait()
            .map_err(zerr("matching status"))?
            .matching())
    }

    /// Sends `request` (with a fresh sequence number) and waits for the matching response.
    ///
    /// # Errors
    /// [`TransportError::Timeout`] if no answer arrives within the timeout.
    pub fn round_trip(&mut self, request: &Request) -> Result<&Response, TransportError> {
        self.sequence += 1;
        let seq = self.sequence;
        *self.request = *request;
        self.request.header.sequence = seq;
        self.request.wait = self.wait.code();
        self.wire.resize(request_len(&self.request), 0);
        encode_request(&self.request, &mut self.wire);
        self.publisher
            .put(&self.wire[..])
            .attachment(self.id)
            .wait()
            .map_err(zerr("send request"))?;
        let deadline = Instant::now() + self.timeout;
        loop {
            let sample = next_sample(&self.answers, &self.spin, self.wait, deadline)?
                .ok_or(TransportError::Timeout(self.timeout))?;
            let bytes = sample.payload().to_bytes();
            if sequence_of(&bytes) == Some(seq) {
                decode_response(&bytes, &mut self.response).map_err(TransportError::Message)?;
                return Ok(&self.response);
            }
        }
    }
}
