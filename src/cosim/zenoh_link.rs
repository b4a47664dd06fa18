//! The zenoh transport (feature `zenoh`): the protocol's messages between hosts.
//!
//! The same request and response bytes as over iceoryx2 (the `repr(C)` payloads of
//! [`Request`] and [`Response`], native byte order), packed on the wire by [`pack`] (their
//! runs of zeros left out: a 71 920-byte answer for one wheel and one probe travels as 272 bytes) and unpacked
//! by [`unpack`] to the same bytes, under the same names as key expressions:
//!
//! | key expression | who declares | carries |
//! |---|---|---|
//! | `railtrack/<instance>/request` | client publisher, server subscriber | requests; attachment: the client id (16 bytes, little endian) |
//! | `railtrack/<instance>/response/<id>` | server publisher, client subscriber | that client's answers (`<id>`: 32 lowercase hex digits) |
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

use super::protocol::{self, Header, Request, Response};
use super::transport::{
    answer_service_names, check_instance, copy_request, initial_sequence, ServerTransport,
    SpinBudget, TransportError, WaitMode,
};

fn zerr<E: std::fmt::Display>(what: &'static str) -> impl Fn(E) -> TransportError {
    move |e| TransportError::Zenoh(format!("{what}: {e}"))
}

static INTERRUPTED: AtomicBool = AtomicBool::new(false);

extern "C" fn on_termination(_: libc::c_int) {
    INTERRUPTED.store(true, Ordering::SeqCst);
}

/// Ctrl-C and SIGTERM end a zenoh side's waits as iceoryx2's signal handling does for its
/// nodes.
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
    handle_termination_requests();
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

/// The first four bytes of a packed message.
pub const PACK_MAGIC: [u8; 4] = protocol::ZENOH_PACK_MAGIC;

/// Packs the bytes of a message (a `repr(C)` [`Request`] or [`Response`]) for the wire: the
/// magic `RTZ1`, the message length (u32, little endian), then records of `skip` (u32 LE: bytes
/// of zeros), `len` (u32 LE) and `len` literal bytes, until the rest of the message is zero.
/// Runs of 16 or more zero bytes (on 8-byte boundaries) are skipped, so an answer for a few
/// wheels, mostly unused arrays, travels in a few hundred bytes instead of 70 kB. The unpacked
/// bytes are the message's bytes exactly. `out` is cleared first and reused (no allocation
/// once it has grown).
pub fn pack(message: &[u8], out: &mut Vec<u8>) {
    out.clear();
    out.extend_from_slice(&PACK_MAGIC);
    out.extend_from_slice(&(message.len() as u32).to_le_bytes());
    let word = |k: usize| -> u64 {
        let mut w = [0u8; 8];
        let end = (8 * k + 8).min(message.len());
        w[..end - 8 * k].copy_from_slice(&message[8 * k..end]);
        u64::from_ne_bytes(w)
    };
    let words = message.len().div_ceil(8);
    let mut i = 0;
    while i < words {
        let mut z = i;
        while z < words && word(z) == 0 {
            z += 1;
        }
        if z == words {
            break;
        }
        let mut l = z;
        while l < words && !(word(l) == 0 && (l + 1 == words || word(l + 1) == 0)) {
            l += 1;
        }
        let (from, to) = (8 * z, (8 * l).min(message.len()));
        out.extend_from_slice(&((from - 8 * i) as u32).to_le_bytes());
        out.extend_from_slice(&((to - from) as u32).to_le_bytes());
        out.extend_from_slice(&message[from..to]);
        i = l;
    }
}

/// Unpacks a message packed by [`pack`] into `dst` (every byte written).
///
/// # Errors
/// A text saying what is wrong: no magic, a length other than `dst`'s, a record past the end.
pub fn unpack(packed: &[u8], dst: &mut [u8]) -> Result<(), String> {
    unpack_records(packed, dst, true)
}

/// [`unpack`]; with `strict` false, a message of another length fills what fits of `dst`.
fn unpack_records(packed: &[u8], dst: &mut [u8], strict: bool) -> Result<(), String> {
    if packed.len() < 8 || packed[..4] != PACK_MAGIC {
        return Err(format!(
            "a message of {} bytes without the RTZ1 magic",
            packed.len()
        ));
    }
    let u32_at = |k: usize| -> usize {
        u32::from_le_bytes([packed[k], packed[k + 1], packed[k + 2], packed[k + 3]]) as usize
    };
    let total = u32_at(4);
    if strict && total != dst.len() {
        return Err(format!(
            "a message of {total} bytes where {} are expected",
            dst.len()
        ));
    }
    dst.fill(0);
    let (mut at, mut pos) = (8, 0usize);
    while at < packed.len() {
        if at + 8 > packed.len() {
            return Err(format!("a record header cut off at byte {at}"));
        }
        let (skip, len) = (u32_at(at), u32_at(at + 4));
        at += 8;
        let start = pos.saturating_add(skip);
        let end = start.saturating_add(len);
        if end > total || at + len > packed.len() {
            return Err(format!(
                "a record of {len} bytes at offset {start} past the end of the message"
            ));
        }
        if end <= dst.len() {
            dst[start..end].copy_from_slice(&packed[at..at + len]);
        } else if start < dst.len() {
            let k = dst.len() - start;
            dst[start..].copy_from_slice(&packed[at..at + k]);
        }
        at += len;
        pos = end;
    }
    Ok(())
}

/// Unpacks a received payload into `dst`.
fn read_payload<T: bytemuck::Pod>(sample: &Sample, dst: &mut T) -> Result<(), String> {
    let bytes = sample.payload().to_bytes();
    unpack(&bytes, bytemuck::bytes_of_mut(dst))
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
            request: bytemuck::allocation::zeroed_box(),
            response: bytemuck::allocation::zeroed_box(),
            wire: Vec::with_capacity(std::mem::size_of::<Response>() + 64),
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
        *self.response = bytemuck::Zeroable::zeroed();
        match read_payload(&sample, &mut *self.request) {
            Ok(()) => handle(client, &self.request, &mut self.response),
            Err(why) => {
                // Not a request of this protocol: answer with the sequence number its header
                // carries (if it has one), so the client's wait ends with a status.
                let mut header = [0u8; std::mem::size_of::<Header>()];
                if unpack_records(&sample.payload().to_bytes(), &mut header, false).is_err() {
                    header = [0; std::mem::size_of::<Header>()];
                }
                self.response.header = bytemuck::pod_read_unaligned(&header);
                self.response.header.version = protocol::PROTOCOL_VERSION;
                self.response.header.status = protocol::status::INVALID_VALUE;
                self.response.set_message(&format!(
                    "request: {why}; a packed protocol-{} request (railtrack_cosim_request_v2) \
                     is {} bytes",
                    protocol::PROTOCOL_VERSION,
                    std::mem::size_of::<Request>()
                ));
            }
        }
        self.open_answer(client)?;
        let publisher = self
            .answers
            .get(&client)
            .ok_or_else(|| TransportError::Zenoh("response publisher".to_string()))?;
        pack(bytemuck::bytes_of(&*self.response), &mut self.wire);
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
            request: bytemuck::allocation::zeroed_box(),
            response: bytemuck::allocation::zeroed_box(),
            wire: Vec::with_capacity(std::mem::size_of::<Response>() + 64),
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
            let status = self
                .publisher
                .matching_status()
                .wait()
                .map_err(zerr("matching status"))?;
            if status.matching() {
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

    /// Sends `request` (with a fresh sequence number) and waits for the matching response.
    ///
    /// # Errors
    /// [`TransportError::Timeout`] if no answer arrives within the timeout.
    pub fn round_trip(&mut self, request: &Request) -> Result<&Response, TransportError> {
        self.sequence += 1;
        let seq = self.sequence;
        *self.request = bytemuck::Zeroable::zeroed();
        copy_request(request, &mut self.request, seq, self.wait.code());
        pack(bytemuck::bytes_of(&*self.request), &mut self.wire);
        self.publisher
            .put(&self.wire[..])
            .attachment(self.id)
            .wait()
            .map_err(zerr("send request"))?;
        let deadline = Instant::now() + self.timeout;
        loop {
            let sample = next_sample(&self.answers, &self.spin, self.wait, deadline)?
                .ok_or(TransportError::Timeout(self.timeout))?;
            if read_payload(&sample, &mut *self.response).is_ok()
                && self.response.header.sequence == seq
            {
                return Ok(&self.response);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{pack, unpack, unpack_records};

    /// SplitMix64.
    fn next(state: &mut u64) -> u64 {
        *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = *state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    #[test]
    fn pack_then_unpack_gives_the_bytes_back() {
        let mut state = 7;
        let mut wire = Vec::new();
        for case in 0..20_000 {
            let n = (next(&mut state) % 600) as usize;
            let density = next(&mut state) % 5; // 0: all zero … 4: dense
            let msg: Vec<u8> = (0..n)
                .map(|_| {
                    let r = next(&mut state);
                    if r % 5 < density {
                        (r >> 8) as u8
                    } else {
                        0
                    }
                })
                .collect();
            pack(&msg, &mut wire);
            assert!(wire.len() <= 8 + msg.len() + 8 * msg.len().div_ceil(16) + 8);
            let mut back = vec![0xA5; n];
            unpack(&wire, &mut back).unwrap_or_else(|e| panic!("case {case}: {e}"));
            assert_eq!(back, msg, "case {case}");
        }
        // A mostly-zero 70 kB message packs into a few records.
        let mut big = vec![0u8; 71_920];
        big[0] = 2;
        big[40_000] = 1;
        pack(&big, &mut wire);
        assert!(wire.len() < 64, "{} bytes", wire.len());
    }

    /// The answer to a one-wheel step with one probe, as the server fills it, packs into well
    /// under 1 kB (the figure PROTOCOL.md and the README quote).
    #[test]
    fn a_one_wheel_answer_packs_into_a_few_hundred_bytes() {
        use crate::cosim::protocol::{Response, PROTOCOL_VERSION};
        let mut r: Box<Response> = bytemuck::allocation::zeroed_box();
        r.header.version = PROTOCOL_VERSION;
        r.header.kind = 2;
        r.header.sequence = 0x1234_5678_9abc;
        r.header.step_index = 4321;
        r.header.time_s = 0.4321;
        (r.dt_s, r.theta, r.track_length_m) = (1e-4, 1.4, 180.0);
        (r.n_dof, r.n_wheels, r.n_probes) = (504, 1, 1);
        let w = &mut r.wheels[0];
        (w.contact_force_n, w.rail_disp_colloc_m, w.rail_disp_m) = (84e3, 7.1e-4, 7.2e-4);
        (w.rail_vel_m_s, w.rail_acc_m_s2, w.w_free_m) = (1e-3, 2.0, 5e-4);
        (w.next_w_free_m, w.rail_irregularity_m) = (5.1e-4, 1e-5);
        w.next_rail_irregularity_m = 1.1e-5;
        (r.compliance[0], r.next_compliance[0]) = (2.6e-9, 2.6e-9);
        let p = &mut r.probes[0];
        (p.x_m, p.rail_disp_m, p.rail_vel_m_s, p.rail_acc_m_s2) = (90.0, 3e-4, 1e-3, 3.0);
        (p.sleeper_disp_m, p.sleeper_vel_m_s, p.sleeper_acc_m_s2) = (1e-4, 5e-4, 1.0);
        let bytes = bytemuck::bytes_of(&*r);
        let mut wire = Vec::new();
        pack(bytes, &mut wire);
        assert_eq!(bytes.len(), 71_920);
        eprintln!("a one-wheel answer packs into {} bytes", wire.len());
        assert!(wire.len() < 400, "{} bytes", wire.len());
        let mut back: Box<Response> = bytemuck::allocation::zeroed_box();
        unpack(&wire, bytemuck::bytes_of_mut(&mut *back)).unwrap();
        assert_eq!(bytemuck::bytes_of(&*back), bytes);
    }

    #[test]
    fn corrupted_packed_messages_are_refused_never_a_panic() {
        let mut state = 11;
        let msg: Vec<u8> = (0..256u32)
            .map(|k| if k % 24 < 9 { k as u8 } else { 0 })
            .collect();
        let mut wire = Vec::new();
        pack(&msg, &mut wire);
        let mut dst = vec![0u8; msg.len()];
        for _ in 0..20_000 {
            let mut bad = wire.clone();
            match next(&mut state) % 3 {
                0 => {
                    let k = (next(&mut state) as usize) % bad.len();
                    bad[k] ^= (next(&mut state) as u8) | 1;
                }
                1 => bad.truncate((next(&mut state) as usize) % bad.len()),
                _ => {
                    bad = (0..next(&mut state) % 64)
                        .map(|_| next(&mut state) as u8)
                        .collect()
                }
            }
            // Never a panic; a success writes exactly `dst.len()` bytes.
            let _ = unpack(&bad, &mut dst);
            let _ = unpack_records(&bad, &mut dst[..24], false);
        }
        assert!(unpack(b"RTZ1", &mut dst).is_err());
        let mut other = vec![0u8; 255];
        assert!(unpack(&wire, &mut other)
            .unwrap_err()
            .contains("256 bytes where 255"));
    }
}
