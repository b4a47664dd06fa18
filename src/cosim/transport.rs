//! iceoryx2 ports of a server instance and of its client, and the waiting strategies.
//!
//! Pattern: two publish–subscribe services (request, response) plus two event services that
//! wake a peer that blocks. A side only notifies a peer that said (in the handshake, or in every
//! response) that it may block, so busy-polling pairs never pay for a system call.

use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use thiserror::Error;

use super::message::{
    decode_request, decode_response, encode_request, encode_response, request_len, response_len,
    MessageError,
};
use super::protocol::{self, service_names, Request, Response, Word};

/// How a side waits for the other.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitMode {
    /// Busy-poll (lowest latency; keeps one core busy).
    Busy,
    /// Hybrid: busy-poll for up to [`WaitMode::SPIN_TIME`], then block on the event service;
    /// the spin time adapts to the peer (it halves after every wait that outlasted it, down
    /// to none, and is restored by the first quick answer), so a quick peer gets busy-poll
    /// latency and a slow one costs almost no CPU.
    Spin,
    /// Block on the event service.
    Block,
}

impl WaitMode {
    /// Longest busy-poll time of [`WaitMode::Spin`] before blocking: 50 µs covers a solver step
    /// of the seed track many times over, so a lockstep peer rarely sleeps.
    pub const SPIN_TIME: Duration = Duration::from_micros(50);

    /// Protocol code ([`protocol::wait`]).
    #[must_use]
    pub fn code(self) -> u32 {
        match self {
            Self::Busy => protocol::wait::BUSY,
            Self::Spin => protocol::wait::SPIN,
            Self::Block => protocol::wait::BLOCK,
        }
    }

    /// Parses `busy`, `spin` or `block`.
    #[must_use]
    pub fn from_name(s: &str) -> Option<Self> {
        match s {
            "busy" => Some(Self::Busy),
            "spin" => Some(Self::Spin),
            "block" => Some(Self::Block),
            _ => None,
        }
    }

    /// The name of the mode.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Busy => "busy",
            Self::Spin => "spin",
            Self::Block => "block",
        }
    }
}

/// Which transport carries the protocol's messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TransportKind {
    /// iceoryx2 shared memory, on one host (the default; zero-copy).
    #[default]
    Iceoryx2,
    /// zenoh (TCP/UDP), across hosts: the same request and response bytes under the same key
    /// expressions (`railtrack/<instance>/request`, `…/response/<client id>`). Needs the
    /// crate's `zenoh` feature.
    Zenoh,
}

impl TransportKind {
    /// Parses `iceoryx2` or `zenoh`.
    #[must_use]
    pub fn from_name(s: &str) -> Option<Self> {
        match s {
            "iceoryx2" => Some(Self::Iceoryx2),
            "zenoh" => Some(Self::Zenoh),
            _ => None,
        }
    }

    /// The name of the transport.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Iceoryx2 => "iceoryx2",
            Self::Zenoh => "zenoh",
        }
    }

    /// Whether this build carries the transport (zenoh needs the `zenoh` feature).
    #[must_use]
    pub fn available(self) -> bool {
        match self {
            Self::Iceoryx2 => true,
            Self::Zenoh => cfg!(feature = "zenoh"),
        }
    }
}

/// The transport of a server or client and its settings.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TransportConfig {
    /// iceoryx2 or zenoh.
    pub kind: TransportKind,
    /// zenoh only: a zenoh configuration file (JSON5: mode, listen and connect endpoints,
    /// scouting); without it zenoh's defaults (peer mode, multicast scouting).
    pub zenoh_config: Option<std::path::PathBuf>,
}

impl TransportConfig {
    /// iceoryx2 (the default).
    #[must_use]
    pub fn iceoryx2() -> Self {
        Self::default()
    }

    /// zenoh with the given configuration file (or zenoh's defaults).
    #[must_use]
    pub fn zenoh(config: Option<std::path::PathBuf>) -> Self {
        Self {
            kind: TransportKind::Zenoh,
            zenoh_config: config,
        }
    }

    /// Checks that this build carries the transport and that a zenoh configuration is given
    /// only with zenoh.
    ///
    /// # Errors
    /// [`TransportError::Unavailable`] naming the flag and what to do.
    pub fn check(&self) -> Result<(), TransportError> {
        if !self.kind.available() {
            return Err(TransportError::Unavailable(format!(
                "transport {}: this build has no zenoh transport; rebuild with `--features zenoh` \
                 (cargo build --release --features zenoh)",
                self.kind.name()
            )));
        }
        if self.kind == TransportKind::Iceoryx2 {
            if let Some(p) = &self.zenoh_config {
                return Err(TransportError::Unavailable(format!(
                    "zenoh-config {}: only with transport zenoh",
                    p.display()
                )));
            }
        }
        Ok(())
    }
}

/// The spin budget of [`WaitMode::Spin`], adapted to the peer: while answers come within
/// [`WaitMode::SPIN_TIME`] the side spins that long before blocking (latency of busy-polling);
/// after each wait that outlasted it the budget halves, down to no spinning at all (a peer
/// that takes long, e.g. a vehicle model doing its own heavy step, costs only the blocking
/// wake-up, not 50 µs of spinning per step); the first quick answer restores it.
#[derive(Debug)]
pub(crate) struct SpinBudget(std::cell::Cell<u64>);

impl SpinBudget {
    const FULL_NS: u64 = WaitMode::SPIN_TIME.as_nanos() as u64;

    pub(crate) fn new() -> Self {
        Self(std::cell::Cell::new(Self::FULL_NS))
    }

    /// How long to spin in `mode` before blocking (`None`: until the deadline).
    pub(crate) fn budget(&self, mode: WaitMode) -> Option<Duration> {
        match mode {
            WaitMode::Busy => None,
            WaitMode::Spin => Some(Duration::from_nanos(self.0.get())),
            WaitMode::Block => Some(Duration::ZERO),
        }
    }

    /// Adapts the budget to a wait of `waited` that ended with a message.
    pub(crate) fn record(&self, waited: Duration) {
        let next = if waited <= WaitMode::SPIN_TIME {
            Self::FULL_NS
        } else {
            let half = self.0.get() / 2;
            if half < 1_000 {
                0
            } else {
                half
            }
        };
        self.0.set(next);
    }

    /// The current budget, ns.
    #[cfg(test)]
    pub(crate) fn ns(&self) -> u64 {
        self.0.get()
    }
}

/// Errors of the transport.
#[derive(Debug, Error)]
pub enum TransportError {
    /// An iceoryx2 call failed.
    #[error("iceoryx2: {0}")]
    Iceoryx(String),
    /// A zenoh call failed (or its configuration file could not be used).
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// The transport asked for is not in this build, or its settings do not fit it.
    #[error("{0}")]
    Unavailable(String),
    /// No answer within the timeout (the peer is gone, hangs, or was killed).
    #[error("no answer from the server within {0:?} (is `railtrack serve --instance …` running?)")]
    Timeout(Duration),
    /// No server subscribed to the instance within the wait.
    #[error(
        "no server on instance {instance:?} within {waited:?}: is `railtrack serve --instance \
         {instance}` running? (instance names are case-sensitive; the default is \"railtrack\"; \
         {})",
        running_text(running)
    )]
    NoServer {
        /// The instance the client tried.
        instance: String,
        /// How long it waited.
        waited: Duration,
        /// The instances with a running server on this machine (iceoryx2) when it gave up.
        running: Vec<String>,
    },
    /// The process received a termination request (Ctrl-C).
    #[error("interrupted")]
    Interrupted,
    /// Bad instance name.
    #[error("instance name {0:?}: {1}")]
    InstanceName(String, String),
    /// The peer's message could not be read (another protocol version, or malformed).
    #[error("answer of the server: {0}")]
    Message(MessageError),
    /// Server: a client's answer services could not be opened (it created them with other
    /// types or settings); that client gets no answer, every other client is served.
    #[error("client {client:032x}: its answer services cannot be opened ({reason})")]
    ClientPorts {
        /// The client's id.
        client: u128,
        /// What iceoryx2 said.
        reason: String,
    },
    /// Client: the instance's request service has no room for another client (all
    /// [`MAX_CLIENTS`] places are taken).
    #[error(
        "instance {0:?} has no room for another client: all {max} places of its request service \
         are taken (a server admits at most {admitted} at once and refuses the next with BUSY); \
         retry when one closes",
        max = MAX_CLIENTS,
        admitted = MAX_CLIENTS - 1
    )]
    NoRoom(String),
}

fn ice<E: std::fmt::Debug>(what: &'static str) -> impl Fn(E) -> TransportError {
    move |e| TransportError::Iceoryx(format!("{what}: {e:?}"))
}

type Ipc = ipc::Service;

/// The ports of one side: a publisher of messages, a subscriber of the peer's, and the event
/// ports that wake a peer that blocks. Every message is a slice of [`Word`]s sized to its
/// content.
pub(crate) struct Ports {
    pub node: Node<Ipc>,
    pub tx_service: PubSubFactory<Ipc, [Word], ()>,
    pub rx_service: PubSubFactory<Ipc, [Word], ()>,
    pub tx: Publisher<Ipc, [Word], ()>,
    pub rx: Subscriber<Ipc, [Word], ()>,
    pub notifier: Notifier<Ipc>,
    pub listener: Listener<Ipc>,
    /// Server: the answer ports of each client (by its request publisher's id), opened on its
    /// first request, until [`Self::forget_gone_clients`] drops those that left. Few entries
    /// (the request service holds at most [`MAX_CLIENTS`] publishers at a time): a linear
    /// search is quicker than hashing the 128-bit id on every message.
    answers: std::cell::RefCell<Vec<(u128, Answer)>>,
    instance: String,
    spin: SpinBudget,
}

/// The ports on which a server answers one client: `…/v3/response/<id>` and
/// `…/v3/response_event/<id>`.
struct Answer {
    _service: PubSubFactory<Ipc, [Word], ()>,
    publisher: Publisher<Ipc, [Word], ()>,
    notifier: Notifier<Ipc>,
}

pub use protocol::answer_service_names;

/// Runs `open` again (for up to 1 s) while it fails because another process is creating or
/// removing the same service at this moment (iceoryx2's `HangsInCreation`,
/// `IsMarkedForDestruction`, `SystemInFlux`): two sides starting together, or a side started
/// while the previous user of the name shuts down.
pub(crate) fn retry_transient<T, E: std::fmt::Debug>(
    what: &'static str,
    mut open: impl FnMut() -> Result<T, E>,
) -> Result<T, TransportError> {
    let deadline = Instant::now() + Duration::from_secs(1);
    loop {
        match open() {
            Ok(v) => return Ok(v),
            Err(e) => {
                let text = format!("{e:?}");
                let transient = ["HangsInCreation", "IsMarkedForDestruction", "SystemInFlux"]
                    .iter()
                    .any(|t| text.contains(t));
                if !transient || Instant::now() >= deadline {
                    return Err(TransportError::Iceoryx(format!("{what}: {text}")));
                }
                std::thread::sleep(Duration::from_millis(10));
            }
        }
    }
}

/// Publishers and subscribers per service (PROTOCOL.md, "Transport"): the request service has
/// one subscriber (the server) and a publisher per client.
pub const MAX_CLIENTS: usize = 16;

/// A publish–subscribe service of messages with the protocol's settings (PROTOCOL.md,
/// "Transport").
fn open_pubsub(
    node: &Node<Ipc>,
    name: &ServiceName,
) -> Result<PubSubFactory<Ipc, [Word], ()>, TransportError> {
    retry_transient("open publish-subscribe service", || {
        node.service_builder(name)
            .publish_subscribe::<[Word]>()
            .max_publishers(MAX_CLIENTS)
            .max_subscribers(4)
            .history_size(0)
            .subscriber_max_buffer_size(4)
            .open_or_create()
    })
}

/// An event service with iceoryx2's defaults.
pub(crate) fn open_event(
    node: &Node<Ipc>,
    name: &ServiceName,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<Ipc>, TransportError> {
    retry_transient("open event service", || {
        node.service_builder(name).event().open_or_create()
    })
}

/// A publisher whose loans may hold the largest message of `max_bytes`.
fn message_publisher(
    service: &PubSubFactory<Ipc, [Word], ()>,
    max_bytes: usize,
) -> Result<Publisher<Ipc, [Word], ()>, TransportError> {
    service
        .publisher_builder()
        .initial_max_slice_len(max_bytes / protocol::WORD_BYTES)
        .backpressure_strategy(BackpressureStrategy::DiscardData)
        .create()
        .map_err(ice("publisher"))
}

/// Loans a message of `len` bytes, lets `fill` write it, sends it and wakes the peer if asked.
fn send_message(
    publisher: &Publisher<Ipc, [Word], ()>,
    notifier: &Notifier<Ipc>,
    wake_peer: bool,
    len: usize,
    fill: impl FnOnce(&mut [u8]),
) -> Result<(), TransportError> {
    let sample = publisher
        .loan_slice_uninit(len.div_ceil(protocol::WORD_BYTES))
        .map_err(ice("loan"))?;
    // Only the message's own words are initialized (and then written): nothing else of the
    // shared memory is touched.
    let mut sample = sample.write_from_fn(|_| Word::default());
    fill(&mut bytemuck::cast_slice_mut::<Word, u8>(sample.payload_mut())[..len]);
    sample.send().map_err(ice("send"))?;
    if wake_peer {
        notifier.notify().map_err(ice("notify"))?;
    }
    Ok(())
}

/// The bytes of the header field at `offset` (of `T`) in a message, if it is long enough.
fn field<T: bytemuck::Pod>(bytes: &[u8], offset: usize) -> Option<T> {
    bytes
        .get(offset..offset + std::mem::size_of::<T>())
        .map(bytemuck::pod_read_unaligned)
}

/// Byte offsets of the header fields a transport reads or patches without decoding.
const KIND_AT: usize = std::mem::offset_of!(protocol::MessageHeader, kind);
pub(crate) const SEQUENCE_AT: usize = std::mem::offset_of!(protocol::MessageHeader, sequence);
const WAIT_AT: usize = std::mem::offset_of!(protocol::MessageHeader, wait);

/// The sequence number of a message, if it is long enough to have one.
pub(crate) fn sequence_of(bytes: &[u8]) -> Option<u64> {
    field(bytes, SEQUENCE_AT)
}

/// The kind of a message, if it is long enough to have one.
pub(crate) fn kind_of(bytes: &[u8]) -> Option<u32> {
    field(bytes, KIND_AT)
}

/// The instances whose server runs on this machine over iceoryx2: those with a live node on the
/// services only a server opens (`railtrack/<instance>/request`, where it answers protocol-2
/// clients), sorted.
#[must_use]
pub fn running_instances() -> Vec<String> {
    let mut out = Vec::new();
    let _ = Ipc::list(Config::global_config(), |s| {
        let name = s.static_details.name().as_str();
        if let Some(inst) = name
            .strip_prefix("railtrack/")
            .and_then(|r| r.strip_suffix("/request"))
            .filter(|i| !i.contains('/'))
        {
            let alive = s.dynamic_details.as_ref().is_some_and(|d| {
                d.nodes
                    .iter()
                    .any(|n| matches!(n, iceoryx2::node::NodeState::Alive(_)))
            });
            if alive {
                out.push(inst.to_string());
            }
        }
        CallbackProgression::Continue
    });
    out.sort();
    out.dedup();
    out
}

/// The list of running instances for a message.
fn running_text(running: &[String]) -> String {
    if running.is_empty() {
        "no server is running on this machine".to_string()
    } else {
        format!("running here: {}", running.join(", "))
    }
}

pub(crate) fn check_instance(instance: &str) -> Result<(), TransportError> {
    let ok = !instance.is_empty()
        && instance.len() <= 64
        && instance
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.');
    if ok {
        Ok(())
    } else {
        Err(TransportError::InstanceName(
            instance.to_string(),
            "use 1–64 characters from A–Z, a–z, 0–9, '-', '_', '.'".to_string(),
        ))
    }
}

fn service_name(s: &str) -> Result<ServiceName, TransportError> {
    s.try_into().map_err(ice("service name"))
}

impl Ports {
    /// Opens (or creates) the services of `instance`; `server` selects the direction.
    pub fn open(instance: &str, server: bool) -> Result<Self, TransportError> {
        check_instance(instance)?;
        let node = NodeBuilder::new()
            .signal_handling_mode(if super::signals::termination_signals() {
                SignalHandlingMode::HandleTerminationRequests
            } else {
                SignalHandlingMode::Disabled
            })
            .create::<Ipc>()
            .map_err(ice("node"))?;
        // Stale resources of crashed processes: iceoryx2's own dead-node cleanup.
        let _ = node.try_cleanup_dead_nodes();
        let [req, req_ev] = service_names(instance);
        // The client publishes requests and reads its own answer services; the server reads
        // requests and answers each client on its services (`reply_to`). A server's `tx` is a
        // publisher on its own (unused) service, so that both sides have the same ports.
        let (tx_name, tx_ev) = if server {
            (
                format!("railtrack/{instance}/v3/server"),
                format!("railtrack/{instance}/v3/server_event"),
            )
        } else {
            (req.clone(), req_ev.clone())
        };
        let tx_service = open_pubsub(&node, &service_name(&tx_name)?)?;
        let max = if server {
            protocol::MAX_RESPONSE_BYTES
        } else {
            protocol::MAX_REQUEST_BYTES
        };
        let tx =
            match tx_service
                .publisher_builder()
                .initial_max_slice_len(max / protocol::WORD_BYTES)
                .backpressure_strategy(BackpressureStrategy::DiscardData)
                .create()
            {
                Ok(p) => p,
                Err(
                    iceoryx2::port::publisher::PublisherCreateError::ExceedsMaxSupportedPublishers,
                ) if !server => return Err(TransportError::NoRoom(instance.to_string())),
                Err(e) => return Err(ice("publisher")(e)),
            };
        let (rx_name, rx_ev) = if server {
            (req, req_ev)
        } else {
            let [r, e] = answer_service_names(instance, tx.id().value());
            (r, e)
        };
        let rx_service = open_pubsub(&node, &service_name(&rx_name)?)?;
        let rx = rx_service
            .subscriber_builder()
            .create()
            .map_err(ice("subscriber"))?;
        let tx_event = open_event(&node, &service_name(&tx_ev)?)?;
        let rx_event = open_event(&node, &service_name(&rx_ev)?)?;
        let notifier = tx_event
            .notifier_builder()
            .create()
            .map_err(ice("notifier"))?;
        let listener = rx_event
            .listener_builder()
            .create()
            .map_err(ice("listener"))?;
        Ok(Self {
            node,
            tx_service,
            rx_service,
            tx,
            rx,
            notifier,
            listener,
            answers: std::cell::RefCell::new(Vec::with_capacity(MAX_CLIENTS)),
            instance: instance.to_string(),
            spin: SpinBudget::new(),
        })
    }

    /// Server: opens the answer services of client `client` (the id of the publisher its
    /// request came from) unless they are open.
    pub fn open_answer(&self, client: u128) -> Result<(), TransportError> {
        let mut answers = self.answers.borrow_mut();
        if !answers.iter().any(|(id, _)| *id == client) {
            let [r, e] = answer_service_names(&self.instance, client);
            let service = open_pubsub(&self.node, &service_name(&r)?)?;
            let publisher = message_publisher(&service, protocol::MAX_RESPONSE_BYTES)?;
            let event = open_event(&self.node, &service_name(&e)?)?;
            let notifier = event.notifier_builder().create().map_err(ice("notifier"))?;
            answers.push((
                client,
                Answer {
                    _service: service,
                    publisher,
                    notifier,
                },
            ));
        }
        Ok(())
    }

    /// Server: sends a message of `len` bytes written by `fill` to client `client` on its
    /// answer services (opened by [`Self::open_answer`] before its request was handled).
    pub fn reply_to(
        &self,
        client: u128,
        wake_peer: bool,
        len: usize,
        fill: impl FnOnce(&mut [u8]),
    ) -> Result<(), TransportError> {
        let answers = self.answers.borrow();
        let a = answers
            .iter()
            .find_map(|(id, a)| (*id == client).then_some(a))
            .ok_or_else(|| TransportError::Iceoryx(format!("no answer ports of {client:032x}")))?;
        send_message(&a.publisher, &a.notifier, wake_peer, len, fill)
    }

    /// Server: closes the answer ports of clients whose request publisher is gone.
    pub fn forget_gone_clients(&self) {
        let gone: Vec<u128> = self
            .answers
            .borrow()
            .iter()
            .map(|(id, _)| *id)
            .filter(|&id| !self.has_publisher(id))
            .collect();
        self.answers
            .borrow_mut()
            .retain(|(id, _)| !gone.contains(id));
    }

    /// Sends a message of `len` bytes written by `fill` straight into the loaned shared
    /// memory, and wakes the peer if it may block.
    pub fn send(
        &self,
        wake_peer: bool,
        len: usize,
        fill: impl FnOnce(&mut [u8]),
    ) -> Result<(), TransportError> {
        send_message(&self.tx, &self.notifier, wake_peer, len, fill)
    }

    /// Waits for the next message accepted by `accept` (others are dropped) until `deadline`
    /// and returns it in place in shared memory; `None` on timeout, `Err(Interrupted)` on a
    /// termination request.
    pub fn receive<F: FnMut(&[u8]) -> bool>(
        &self,
        mode: WaitMode,
        deadline: Instant,
        mut accept: F,
    ) -> Result<Option<Sample<Ipc, [Word], ()>>, TransportError> {
        // A busy wait has no spin budget to adapt: it reads the clock only for the deadline.
        let start = (mode != WaitMode::Busy).then(Instant::now);
        let spin_until = match (start, self.spin.budget(mode)) {
            (Some(start), Some(b)) => start + b,
            _ => deadline,
        };
        let mut polls: u32 = 0;
        loop {
            while let Some(sample) = self.rx.receive().map_err(ice("receive"))? {
                if accept(bytemuck::cast_slice(sample.payload())) {
                    if let Some(start) = start {
                        self.spin.record(start.elapsed());
                    }
                    return Ok(Some(sample));
                }
            }
            polls = polls.wrapping_add(1);
            if polls.is_multiple_of(1024) || mode != WaitMode::Busy {
                let now = Instant::now();
                if now >= deadline {
                    return Ok(None);
                }
                if polls.is_multiple_of(65536) && self.node.wait(Duration::ZERO).is_err() {
                    return Err(TransportError::Interrupted);
                }
                if now >= spin_until {
                    let left = (deadline - now).min(Duration::from_millis(100));
                    match self.listener.timed_wait(|_| {}, left) {
                        Ok(_) => {}
                        // Ctrl-C or SIGTERM while blocked: a termination request, not a fault.
                        Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => {
                            return Err(TransportError::Interrupted)
                        }
                        Err(e) => return Err(ice("wait for event")(e)),
                    }
                    // A wake-up with a message goes straight to it. Only without one is the
                    // termination request checked: `Node::wait` sleeps (nanosleep(0)), which
                    // can hand the CPU to the idle task and cost a second wake-up.
                    if !self.rx.has_samples().unwrap_or(true)
                        && self.node.wait(Duration::ZERO).is_err()
                    {
                        return Err(TransportError::Interrupted);
                    }
                    continue;
                }
            }
            std::hint::spin_loop();
        }
    }

    /// Whether the publisher `id` (`UniquePublisherId::value`) is still on the receiving
    /// service.
    pub fn has_publisher(&self, id: u128) -> bool {
        let mut found = false;
        self.rx_service.dynamic_config().list_publishers(|p| {
            if p.publisher_id.value() == id {
                found = true;
                iceoryx2::prelude::CallbackProgression::Stop
            } else {
                iceoryx2::prelude::CallbackProgression::Continue
            }
        });
        found
    }

    /// Number of subscribers on the sending service (the peer's, once it is up).
    pub fn peer_subscribers(&self) -> usize {
        self.tx_service.dynamic_config().number_of_subscribers()
    }
}

pub(crate) fn initial_sequence() -> u64 {
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    // SplitMix64 of time and pid.
    let mut z = t ^ (u64::from(std::process::id()) << 32) ^ 0x9E37_79B9_7F4A_7C15;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    (z ^ (z >> 31)) >> 1
}

/// The client's ports and its last answer.
pub struct ClientLink {
    ports: Ports,
    wait: WaitMode,
    timeout: Duration,
    server_blocks: bool,
    sequence: u64,
    response: Box<Response>,
}

impl std::fmt::Debug for ClientLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ClientLink")
            .field("wait", &self.wait)
            .field("timeout", &self.timeout)
            .finish_non_exhaustive()
    }
}

impl ClientLink {
    /// Opens the client side of `instance`.
    ///
    /// # Errors
    /// Bad instance name or iceoryx2 failures.
    pub fn open(instance: &str, wait: WaitMode, timeout: Duration) -> Result<Self, TransportError> {
        Ok(Self {
            ports: Ports::open(instance, false)?,
            wait,
            timeout,
            server_blocks: true,
            // Answers come on this client's own services; the sequence still starts at a
            // random point so that a stale answer of an earlier client is never taken for one.
            sequence: initial_sequence(),
            response: Box::default(),
        })
    }

    /// Waits until a server subscribes to the request service (a request sent earlier would be
    /// lost).
    ///
    /// # Errors
    /// [`TransportError::NoServer`] if none appears within `timeout`.
    pub fn wait_for_server(&self, timeout: Duration) -> Result<(), TransportError> {
        let deadline = Instant::now() + timeout;
        while self.ports.peer_subscribers() == 0 {
            if Instant::now() >= deadline {
                return Err(TransportError::NoServer {
                    instance: self.ports.instance.clone(),
                    waited: timeout,
                    running: running_instances(),
                });
            }
            if self.ports.node.wait(Duration::from_millis(2)).is_err() {
                return Err(TransportError::Interrupted);
            }
        }
        Ok(())
    }

    /// Whether a server subscribes to the request service now.
    #[must_use]
    pub fn server_ready(&self) -> bool {
        self.ports.peer_subscribers() > 0
    }

    /// Sends `request` (with a fresh sequence number and this client's wait mode) as a message
    /// sized to it and waits for the matching answer, read out of shared memory.
    ///
    /// # Errors
    /// [`TransportError::Timeout`] if no answer arrives within the timeout;
    /// [`TransportError::Message`] for an answer that cannot be read.
    pub fn round_trip(&mut self, request: &Request) -> Result<&Response, TransportError> {
        self.sequence += 1;
        let seq = self.sequence;
        send_request(
            &self.ports,
            self.server_blocks,
            request,
            seq,
            self.wait.code(),
        )?;
        let deadline = Instant::now() + self.timeout;
        let sample = self
            .ports
            .receive(self.wait, deadline, |b| sequence_of(b) == Some(seq))?
            .ok_or(TransportError::Timeout(self.timeout))?;
        decode_response(bytemuck::cast_slice(sample.payload()), &mut self.response)
            .map_err(TransportError::Message)?;
        self.server_blocks = self.response.wait != protocol::wait::BUSY;
        Ok(&self.response)
    }
}

/// Sends `request` with sequence `seq` and wait mode `wait` (the rest as it is).
fn send_request(
    ports: &Ports,
    wake: bool,
    request: &Request,
    seq: u64,
    wait: u32,
) -> Result<(), TransportError> {
    let len = request_len(request);
    ports.send(wake, len, |buf| {
        encode_request(request, buf);
        // The sequence and the wait mode of this link, in place.
        buf[SEQUENCE_AT..SEQUENCE_AT + 8].copy_from_slice(&seq.to_ne_bytes());
        buf[WAIT_AT..WAIT_AT + 4].copy_from_slice(&wait.to_ne_bytes());
    })
}

impl super::vehicle_client::Exchange for ClientLink {
    type Error = TransportError;
    fn exchange(&mut self, request: &Request) -> Result<&Response, TransportError> {
        self.round_trip(request)
    }
}

/// Server-side ports, with the buffers of one request and its answer.
pub(crate) struct ServerPorts {
    ports: Ports,
    request: Box<Request>,
    response: Box<Response>,
    /// The VERSION_MISMATCH answerer of protocol-2 clients (none when their names are held
    /// with other types).
    legacy: Option<super::legacy::LegacyAnswerer>,
    served: u32,
}

impl ServerPorts {
    /// Opens the server side of `instance` (and the answerer of protocol-2 clients).
    pub fn open(instance: &str) -> Result<Self, TransportError> {
        let ports = Ports::open(instance, true)?;
        let legacy = super::legacy::LegacyAnswerer::open(&ports.node, instance).ok();
        Ok(Self {
            ports,
            request: Box::default(),
            response: Box::default(),
            legacy,
            served: 0,
        })
    }

    fn answer_legacy(&mut self) {
        if let Some(l) = &mut self.legacy {
            l.answer_waiting(&self.ports.node);
        }
    }
}

/// Writes into `resp` the refusal of a message that could not be read.
pub(crate) fn refuse_message(bytes: &[u8], e: &MessageError, wait: u32, resp: &mut Response) {
    let kind = kind_of(bytes).unwrap_or(0);
    let seq = sequence_of(bytes).unwrap_or(0);
    resp.header = protocol::Header {
        version: protocol::PROTOCOL_VERSION,
        kind,
        sequence: seq,
        ..protocol::Header::default()
    };
    resp.header.status = e.status();
    resp.n_wheels = 0;
    resp.n_probes = 0;
    resp.wait = wait;
    resp.set_message(&e.to_string());
}

/// Decodes a request message into `req` and lets `handle` answer it into `resp`, or writes the
/// refusal of a message that cannot be read (the session never sees it). Returns the client's
/// wait mode.
pub(crate) fn answer_message(
    bytes: &[u8],
    client: u128,
    req: &mut Request,
    resp: &mut Response,
    server_wait: u32,
    handle: &mut dyn FnMut(u128, &Request, &mut Response),
) -> u32 {
    match decode_request(bytes, req) {
        Ok(()) => {
            handle(client, req, resp);
            req.wait
        }
        Err(e) => {
            refuse_message(bytes, &e, server_wait, resp);
            field(bytes, WAIT_AT).unwrap_or(protocol::wait::BUSY)
        }
    }
}

/// The server side of a transport: the loop of [`super::server::serve`] and of the bench's
/// echo peer runs over this.
pub(crate) trait ServerTransport {
    /// Waits until `deadline` for one request, lets `handle` write the answer from the id of
    /// the client that asked and its request, and sends the answer to that client only. A
    /// message that cannot be read is refused (VERSION_MISMATCH, MALFORMED) without calling
    /// `handle`; the refusal reports `server_wait`. `Ok(false)` when nothing came.
    ///
    /// # Errors
    /// Transport failures; [`TransportError::Interrupted`] on a termination request.
    fn serve_one(
        &mut self,
        mode: WaitMode,
        deadline: Instant,
        handle: &mut dyn FnMut(u128, &Request, &mut Response),
    ) -> Result<bool, TransportError>;

    /// Idle housekeeping: closes the answer ports of clients that are gone.
    fn idle(&mut self);

    /// Whether the client `id` is still connected.
    fn client_alive(&mut self, id: u128) -> bool;
}

impl ServerTransport for ServerPorts {
    fn serve_one(
        &mut self,
        mode: WaitMode,
        deadline: Instant,
        handle: &mut dyn FnMut(u128, &Request, &mut Response),
    ) -> Result<bool, TransportError> {
        self.served = self.served.wrapping_add(1);
        if self.served.is_multiple_of(1024) {
            self.answer_legacy();
        }
        let Some(sample) = self.ports.receive(mode, deadline, |_| true)? else {
            return Ok(false);
        };
        let bytes: &[u8] = bytemuck::cast_slice(sample.payload());
        let client = sample.header().publisher_id().value();
        // A client whose answer services cannot be opened (it created them with other types or
        // settings) is not served at all: its request reaches no session.
        self.ports.open_answer(client).map_err(|e| match e {
            TransportError::Iceoryx(reason) => TransportError::ClientPorts { client, reason },
            other => other,
        })?;
        let client_wait = answer_message(
            bytes,
            client,
            &mut self.request,
            &mut self.response,
            mode.code(),
            handle,
        );
        drop(sample);
        let resp = &*self.response;
        self.ports.reply_to(
            client,
            client_wait != protocol::wait::BUSY,
            response_len(resp),
            |buf| encode_response(resp, buf),
        )?;
        Ok(true)
    }

    fn idle(&mut self) {
        self.ports.forget_gone_clients();
        if let Some(l) = &mut self.legacy {
            l.forget_gone();
        }
        self.answer_legacy();
    }

    fn client_alive(&mut self, id: u128) -> bool {
        let _ = self.ports.node.try_cleanup_dead_nodes();
        self.ports.has_publisher(id)
    }
}

#[cfg(test)]
mod tests {
    use super::{SpinBudget, WaitMode};
    use std::time::Duration;

    #[test]
    fn the_spin_budget_halves_for_a_slow_peer_and_comes_back_for_a_quick_one() {
        let b = SpinBudget::new();
        assert_eq!(b.budget(WaitMode::Spin), Some(WaitMode::SPIN_TIME));
        assert_eq!(b.budget(WaitMode::Busy), None);
        assert_eq!(b.budget(WaitMode::Block), Some(Duration::ZERO));
        let mut seen = vec![b.ns()];
        for _ in 0..8 {
            b.record(Duration::from_millis(1));
            seen.push(b.ns());
        }
        assert_eq!(
            seen,
            [50_000, 25_000, 12_500, 6_250, 3_125, 1_562, 0, 0, 0],
            "halving down to no spinning"
        );
        b.record(Duration::from_micros(45)); // a blocking wake-up that came quickly
        assert_eq!(b.budget(WaitMode::Spin), Some(WaitMode::SPIN_TIME));
    }
}
