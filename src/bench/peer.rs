//! The echo peer of the transport benchmark and its client, for every transport compared:
//! iceoryx2 (the real protocol, written and read in place) and, as the baselines a user would
//! otherwise pick, the same step content serialized with bincode over a Unix-domain socket
//! (blocking or non-blocking spin) and over UDP loopback (blocking).

use std::io::{ErrorKind, Read, Write};
use std::net::UdpSocket;
use std::os::unix::net::{UnixListener, UnixStream};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use crate::cosim::link::Link;
use crate::cosim::protocol::{self, kind, Request, Response, MAX_WHEELS};
use crate::cosim::transport::{ServerPorts, ServerTransport, WaitMode};

/// The transports compared.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transport {
    /// iceoryx2, both sides busy-poll.
    Iceoryx2Busy,
    /// iceoryx2, both sides spin, then block on events.
    Iceoryx2Spin,
    /// iceoryx2, both sides block on events.
    Iceoryx2Block,
    /// bincode over a Unix-domain stream socket, blocking reads.
    UdsBlocking,
    /// bincode over a Unix-domain stream socket, non-blocking reads in a spin loop.
    UdsSpin,
    /// bincode over UDP on 127.0.0.1, blocking reads.
    UdpBlocking,
    /// The real protocol over zenoh (TCP on 127.0.0.1), both sides block on their queues
    /// (busy-polling starves zenoh's own I/O threads on a small machine; feature `zenoh`).
    ZenohLoopback,
}

impl Transport {
    const EVERY: [Transport; 7] = [
        Self::Iceoryx2Busy,
        Self::Iceoryx2Spin,
        Self::Iceoryx2Block,
        Self::UdsBlocking,
        Self::UdsSpin,
        Self::UdpBlocking,
        Self::ZenohLoopback,
    ];

    /// All this build carries, in report order (zenoh, the last, with the `zenoh` feature).
    pub const ALL: &'static [Transport] = if cfg!(feature = "zenoh") {
        &Self::EVERY
    } else {
        Self::EVERY.split_at(6).0
    };

    /// Report and JSON name.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Iceoryx2Busy => "iceoryx2_busy",
            Self::Iceoryx2Spin => "iceoryx2_spin",
            Self::Iceoryx2Block => "iceoryx2_block",
            Self::UdsBlocking => "uds_blocking",
            Self::UdsSpin => "uds_spin",
            Self::UdpBlocking => "udp_blocking",
            Self::ZenohLoopback => "zenoh_loopback",
        }
    }

    /// Parses [`Self::name`].
    #[must_use]
    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.iter().copied().find(|t| t.name() == s)
    }

    fn wait(self) -> WaitMode {
        match self {
            Self::Iceoryx2Spin => WaitMode::Spin,
            Self::Iceoryx2Block | Self::ZenohLoopback => WaitMode::Block,
            _ => WaitMode::Busy,
        }
    }
}

/// A step request as a serialization baseline carries it: the same fields as the wire type.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WireRequest {
    /// Sequence number.
    pub sequence: u64,
    /// Step index.
    pub step_index: i64,
    /// Time, s.
    pub time_s: f64,
    /// Last message: the peer answers and exits.
    pub stop: bool,
    /// Per wheel the nine fields of `WheelInput`.
    pub wheels: Vec<[f64; 9]>,
}

/// The answer: per wheel the eight fields of `WheelOutput`, the compliance, one probe.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WireResponse {
    /// Sequence number.
    pub sequence: u64,
    /// Status.
    pub status: i32,
    /// Wheels.
    pub wheels: Vec<[f64; 8]>,
    /// `n × n` compliance.
    pub compliance: Vec<f64>,
    /// Probes.
    pub probes: Vec<[f64; 7]>,
}

fn wire_answer(req: &WireRequest) -> WireResponse {
    let n = req.wheels.len();
    WireResponse {
        sequence: req.sequence,
        status: 0,
        wheels: req
            .wheels
            .iter()
            .map(|w| [w[4], 0.0, w[2], w[2], w[3], 0.0, w[2], w[2]])
            .collect(),
        compliance: (0..n * n).map(|k| 1e-9 * (k + 1) as f64).collect(),
        probes: vec![[req.time_s; 7]],
    }
}

/// The endpoint name of a benchmark pair (unique per process).
#[must_use]
pub fn endpoint(t: Transport, wheels: usize) -> String {
    let id = std::process::id();
    match t {
        Transport::UdsBlocking | Transport::UdsSpin => std::env::temp_dir()
            .join(format!("railtrack-bench-{id}-{}-{wheels}.sock", t.name()))
            .display()
            .to_string(),
        Transport::UdpBlocking => String::new(), // exchanged at start-up
        // `<instance>@<TCP port on 127.0.0.1>`.
        Transport::ZenohLoopback => format!(
            "bench-{id}-{}-{wheels}@{}",
            t.name(),
            std::net::TcpListener::bind("127.0.0.1:0")
                .and_then(|l| l.local_addr())
                .map_or(17447, |a| a.port())
        ),
        _ => format!("bench-{id}-{}-{wheels}", t.name()),
    }
}

fn frame_write(s: &mut UnixStream, bytes: &[u8]) -> std::io::Result<()> {
    let mut buf = Vec::with_capacity(bytes.len() + 4);
    buf.extend_from_slice(&(bytes.len() as u32).to_le_bytes());
    buf.extend_from_slice(bytes);
    s.write_all(&buf)
}

/// Reads one length-prefixed frame; `spin` retries `WouldBlock` in a busy loop.
fn frame_read(s: &mut UnixStream, spin: bool, buf: &mut Vec<u8>) -> std::io::Result<()> {
    let mut read_exact = |dst: &mut [u8]| -> std::io::Result<()> {
        let mut got = 0;
        while got < dst.len() {
            match s.read(&mut dst[got..]) {
                Ok(0) => return Err(ErrorKind::UnexpectedEof.into()),
                Ok(k) => got += k,
                Err(e) if spin && e.kind() == ErrorKind::WouldBlock => std::hint::spin_loop(),
                Err(e) => return Err(e),
            }
        }
        Ok(())
    };
    let mut len = [0u8; 4];
    read_exact(&mut len)?;
    buf.resize(u32::from_le_bytes(len) as usize, 0);
    read_exact(buf)
}

/// Runs the echo peer of `transport` at `endpoint` until told to stop (or for at most 10 min
/// without traffic).
///
/// # Errors
/// Transport failures, as text.
pub fn run_peer(transport: Transport, endpoint: &str) -> Result<(), String> {
    let e = |x: &dyn std::fmt::Display| x.to_string();
    let (endpoint, delay) = split_delay(endpoint);
    let delay = match delay {
        Some(us) => Duration::from_micros(
            us.parse()
                .map_err(|_| format!("bench endpoint delay {us:?}: not a number"))?,
        ),
        None => Duration::ZERO,
    };
    match transport {
        Transport::Iceoryx2Busy | Transport::Iceoryx2Spin | Transport::Iceoryx2Block => {
            let mut ports = ServerPorts::open(endpoint, true).map_err(|x| e(&x))?;
            echo_loop(&mut ports, transport.wait(), delay)
        }
        #[cfg(feature = "zenoh")]
        Transport::ZenohLoopback => {
            use crate::cosim::zenoh_link::{loopback_config_json5, ConfigSource, ZenohServer};
            let (instance, port) = zenoh_endpoint(endpoint)?;
            let config = loopback_config_json5(port, true);
            let mut server =
                ZenohServer::open(instance, ConfigSource::Json5(&config)).map_err(|x| e(&x))?;
            echo_loop(&mut server, transport.wait(), delay)
        }
        #[cfg(not(feature = "zenoh"))]
        Transport::ZenohLoopback => Err("this build has no zenoh transport".to_string()),
        Transport::UdsBlocking | Transport::UdsSpin => {
            let _ = std::fs::remove_file(endpoint);
            let listener = UnixListener::bind(endpoint).map_err(|x| e(&x))?;
            let (mut s, _) = listener.accept().map_err(|x| e(&x))?;
            let spin = transport == Transport::UdsSpin;
            s.set_nonblocking(spin).map_err(|x| e(&x))?;
            let mut buf = Vec::new();
            loop {
                frame_read(&mut s, spin, &mut buf).map_err(|x| e(&x))?;
                let req: WireRequest = crate::codec::decode(&buf)?;
                let out = crate::codec::encode(&wire_answer(&req))?;
                frame_write(&mut s, &out).map_err(|x| e(&x))?;
                if req.stop {
                    let _ = std::fs::remove_file(endpoint);
                    return Ok(());
                }
            }
        }
        Transport::UdpBlocking => {
            // `endpoint` is the client's address; say hello so it learns ours.
            let sock = UdpSocket::bind("127.0.0.1:0").map_err(|x| e(&x))?;
            sock.connect(endpoint).map_err(|x| e(&x))?;
            sock.send(b"hello").map_err(|x| e(&x))?;
            let mut buf = vec![0u8; 65536];
            loop {
                let k = sock.recv(&mut buf).map_err(|x| e(&x))?;
                let req: WireRequest = crate::codec::decode(&buf[..k])?;
                sock.send(&crate::codec::encode(&wire_answer(&req))?)
                    .map_err(|x| e(&x))?;
                if req.stop {
                    return Ok(());
                }
            }
        }
    }
}

/// Splits `<endpoint>+delay_us=<N>` (a peer that takes N µs, sleeping, before each answer,
/// as a vehicle model busy with its own step would) into the endpoint and N.
fn split_delay(endpoint: &str) -> (&str, Option<&str>) {
    match endpoint.split_once("+delay_us=") {
        Some((e, us)) => (e, Some(us)),
        None => (endpoint, None),
    }
}

/// `<instance>@<port>` of [`Transport::ZenohLoopback`].
#[cfg_attr(not(feature = "zenoh"), allow(dead_code))]
fn zenoh_endpoint(endpoint: &str) -> Result<(&str, u16), String> {
    endpoint
        .rsplit_once('@')
        .and_then(|(i, p)| Some((i, p.parse().ok()?)))
        .ok_or_else(|| format!("zenoh bench endpoint {endpoint:?}: expected <instance>@<port>"))
}

/// Answers echo responses until a SHUTDOWN (or 10 min without traffic).
fn echo_loop(
    server: &mut dyn ServerTransport,
    mode: WaitMode,
    delay: Duration,
) -> Result<(), String> {
    let idle_limit = Instant::now() + Duration::from_secs(600);
    loop {
        let mut stop = false;
        let got = server
            .serve_one(
                mode,
                Instant::now() + Duration::from_secs(1),
                &mut |_, req: &Request, r: &mut Response| {
                    stop = req.header.kind == kind::SHUTDOWN;
                    if !delay.is_zero() && !stop {
                        std::thread::sleep(delay);
                    }
                    echo_response(req, r, mode);
                },
            )
            .map_err(|x| x.to_string())?;
        if stop {
            return Ok(());
        }
        if !got && Instant::now() > idle_limit {
            return Ok(());
        }
    }
}

fn echo_response(req: &Request, r: &mut Response, mode: WaitMode) {
    let n = (req.n_wheels as usize).min(MAX_WHEELS);
    r.header = req.header;
    r.header.status = protocol::status::OK;
    r.wait = mode.code();
    r.n_wheels = n as u32;
    r.n_probes = 1;
    for j in 0..n {
        let w = &req.wheels[j];
        let o = &mut r.wheels[j];
        o.contact_force_n = w.force_n;
        o.penetration_m = 0.0;
        o.rail_disp_colloc_m = w.disp_m;
        o.rail_disp_m = w.disp_m;
        o.rail_vel_m_s = w.vel_m_s;
        o.rail_acc_m_s2 = 0.0;
        o.w_free_m = w.disp_m;
        o.next_w_free_m = w.disp_m;
    }
    for k in 0..n * n {
        r.compliance[k] = 1e-9 * (k + 1) as f64;
        r.next_compliance[k] = 1e-9 * (k + 1) as f64;
    }
    r.probes[0].x_m = req.header.time_s;
    r.message[0] = 0;
}

/// The client side of a benchmark pair.
pub enum PeerClient {
    /// The real protocol (iceoryx2 or zenoh).
    Iceoryx(Box<Link>, Box<Request>, usize),
    /// Unix-domain socket.
    Uds(UnixStream, bool, usize, Vec<u8>),
    /// UDP.
    Udp(UdpSocket, usize, Vec<u8>),
}

impl PeerClient {
    /// Connects to a peer just started at `endpoint`.
    ///
    /// # Errors
    /// Connection failures within 20 s.
    pub fn connect(transport: Transport, endpoint: &str, wheels: usize) -> Result<Self, String> {
        let (endpoint, _) = split_delay(endpoint);
        let deadline = Instant::now() + Duration::from_secs(20);
        match transport {
            Transport::Iceoryx2Busy
            | Transport::Iceoryx2Spin
            | Transport::Iceoryx2Block
            | Transport::ZenohLoopback => {
                let link = if transport == Transport::ZenohLoopback {
                    zenoh_client(endpoint, transport.wait())?
                } else {
                    Link::Iceoryx2(Box::new(
                        crate::cosim::transport::ClientLink::open(
                            endpoint,
                            transport.wait(),
                            Duration::from_secs(10),
                        )
                        .map_err(|e| e.to_string())?,
                    ))
                };
                link.wait_for_server(Duration::from_secs(20))
                    .map_err(|e| e.to_string())?;
                let mut req = Request::default();
                req.header.kind = kind::STEP;
                req.n_wheels = wheels as u32;
                for (j, w) in req.wheels[..wheels].iter_mut().enumerate() {
                    w.x_m = 10.0 + j as f64;
                    w.x_end_m = 10.0 + j as f64;
                    w.disp_m = 7e-4;
                    w.force_n = 8.4e4;
                }
                Ok(Self::Iceoryx(Box::new(link), Box::new(req), wheels))
            }
            Transport::UdsBlocking | Transport::UdsSpin => loop {
                match UnixStream::connect(endpoint) {
                    Ok(s) => {
                        let spin = transport == Transport::UdsSpin;
                        s.set_nonblocking(spin).map_err(|e| e.to_string())?;
                        return Ok(Self::Uds(s, spin, wheels, Vec::new()));
                    }
                    Err(_) if Instant::now() < deadline => {
                        std::thread::sleep(Duration::from_millis(5))
                    }
                    Err(e) => return Err(format!("{endpoint}: {e}")),
                }
            },
            Transport::UdpBlocking => unreachable!("UDP pairs are set up by udp_pair"),
        }
    }

    /// One round trip of step message `k`; the answer's fields are all read.
    ///
    /// # Errors
    /// Transport failures.
    pub fn round_trip(&mut self, k: u64) -> Result<f64, String> {
        match self {
            Self::Iceoryx(link, req, n) => {
                req.header.step_index = k as i64;
                req.header.time_s = k as f64 * 1e-4;
                let r = link.round_trip(req).map_err(|e| e.to_string())?;
                let mut s = r.probes[0].x_m;
                for w in &r.wheels[..*n] {
                    s += w.contact_force_n + w.rail_disp_m + w.w_free_m + w.next_w_free_m;
                }
                for c in &r.compliance[..*n * *n] {
                    s += c;
                }
                for c in &r.next_compliance[..*n * *n] {
                    s += c;
                }
                Ok(s)
            }
            Self::Uds(sock, spin, n, buf) => {
                let req = wire_request(k, *n, false);
                frame_write(sock, &crate::codec::encode(&req)?).map_err(|e| e.to_string())?;
                frame_read(sock, *spin, buf).map_err(|e| e.to_string())?;
                let r: WireResponse = crate::codec::decode(buf)?;
                Ok(r.compliance.iter().sum::<f64>() + r.wheels.iter().map(|w| w[0]).sum::<f64>())
            }
            Self::Udp(sock, n, buf) => {
                let req = wire_request(k, *n, false);
                sock.send(&crate::codec::encode(&req)?)
                    .map_err(|e| e.to_string())?;
                let got = sock.recv(buf).map_err(|e| e.to_string())?;
                let r: WireResponse = crate::codec::decode(&buf[..got])?;
                Ok(r.compliance.iter().sum::<f64>() + r.wheels.iter().map(|w| w[0]).sum::<f64>())
            }
        }
    }

    /// Tells the peer to exit.
    pub fn stop(&mut self) {
        match self {
            Self::Iceoryx(link, req, _) => {
                req.header.kind = kind::SHUTDOWN;
                let _ = link.round_trip(req);
            }
            Self::Uds(sock, spin, n, buf) => {
                if let Ok(b) = crate::codec::encode(&wire_request(0, *n, true)) {
                    let _ = frame_write(sock, &b);
                    let _ = frame_read(sock, *spin, buf);
                }
            }
            Self::Udp(sock, n, buf) => {
                if let Ok(b) = crate::codec::encode(&wire_request(0, *n, true)) {
                    let _ = sock.send(&b);
                    let _ = sock.recv(buf);
                }
            }
        }
    }
}

#[cfg(feature = "zenoh")]
fn zenoh_client(endpoint: &str, wait: WaitMode) -> Result<Link, String> {
    use crate::cosim::zenoh_link::{loopback_config_json5, ConfigSource, ZenohLink};
    let (instance, port) = zenoh_endpoint(endpoint)?;
    let config = loopback_config_json5(port, false);
    ZenohLink::open_with(
        instance,
        ConfigSource::Json5(&config),
        wait,
        Duration::from_secs(10),
    )
    .map(|l| Link::Zenoh(Box::new(l)))
    .map_err(|e| e.to_string())
}

#[cfg(not(feature = "zenoh"))]
fn zenoh_client(_: &str, _: WaitMode) -> Result<Link, String> {
    Err("this build has no zenoh transport".to_string())
}

fn wire_request(k: u64, n: usize, stop: bool) -> WireRequest {
    WireRequest {
        sequence: k,
        step_index: k as i64,
        time_s: k as f64 * 1e-4,
        stop,
        wheels: (0..n)
            .map(|j| {
                [
                    10.0 + j as f64,
                    10.0,
                    7e-4,
                    0.0,
                    8.4e4,
                    0.0,
                    10.0,
                    8.4e4,
                    0.458,
                ]
            })
            .collect(),
    }
}

/// Binds the client's UDP socket; returns it and the endpoint to give the peer.
///
/// # Errors
/// Socket failures.
pub fn udp_client_socket() -> Result<(UdpSocket, String), String> {
    let sock = UdpSocket::bind("127.0.0.1:0").map_err(|e| e.to_string())?;
    let addr = sock.local_addr().map_err(|e| e.to_string())?.to_string();
    Ok((sock, addr))
}

/// Waits for the UDP peer's hello and connects to it.
///
/// # Errors
/// No hello within 20 s.
pub fn udp_finish(sock: UdpSocket, wheels: usize) -> Result<PeerClient, String> {
    sock.set_read_timeout(Some(Duration::from_secs(20)))
        .map_err(|e| e.to_string())?;
    let mut buf = vec![0u8; 65536];
    let (_, from) = sock
        .recv_from(&mut buf)
        .map_err(|e| format!("no UDP peer: {e}"))?;
    sock.connect(from).map_err(|e| e.to_string())?;
    sock.set_read_timeout(Some(Duration::from_secs(10)))
        .map_err(|e| e.to_string())?;
    Ok(PeerClient::Udp(sock, wheels, buf))
}
