//! Protocol 3 over iceoryx2 between processes, through raw message slices as a client in any
//! language sends them: messages are sized to their content; a protocol-2 client gets a
//! readable VERSION_MISMATCH (and cannot disturb the server, even when it opened its services
//! first); malformed messages are refused by name and leave the session as it was. Every
//! service name is unique to the test and process; every wait is bounded.

mod common;

use std::process::Command;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use railtrack::cosim::message::{decode_response, encode_request, request_len, MessageError};
use railtrack::cosim::protocol::{
    answer_service_names, coupling, flags, kind, service_names, status, Request, Response,
    WheelInput, Word, MAX_REQUEST_BYTES, PROTOCOL_VERSION,
};

type Ipc = ipc::Service;

fn instance(name: &str) -> String {
    format!("test-{}-{name}", std::process::id())
}

fn start_server(instance: &str) -> common::LoggedChild {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_railtrack"));
    cmd.args([
        "serve",
        "--instance",
        instance,
        "--set",
        "run.start_x_m=89.0",
    ]);
    common::LoggedChild::spawn(cmd)
}

/// A client that sends raw word slices on the protocol-3 services.
struct RawClient {
    node: Node<Ipc>,
    request: iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, [Word], ()>,
    publisher: iceoryx2::port::publisher::Publisher<Ipc, [Word], ()>,
    _answers: iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, [Word], ()>,
    subscriber: iceoryx2::port::subscriber::Subscriber<Ipc, [Word], ()>,
}

fn pubsub(
    node: &Node<Ipc>,
    name: &str,
) -> iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, [Word], ()> {
    node.service_builder(&name.try_into().unwrap())
        .publish_subscribe::<[Word]>()
        .max_publishers(16)
        .max_subscribers(4)
        .history_size(0)
        .subscriber_max_buffer_size(4)
        .open_or_create()
        .unwrap()
}

impl RawClient {
    fn open(instance: &str) -> Self {
        let node = NodeBuilder::new().create::<Ipc>().unwrap();
        let [req, _] = service_names(instance);
        let request = pubsub(&node, &req);
        let publisher = request
            .publisher_builder()
            .initial_max_slice_len(MAX_REQUEST_BYTES / 8 + 8)
            .create()
            .unwrap();
        let [resp, _] = answer_service_names(instance, publisher.id().value());
        let answers = pubsub(&node, &resp);
        let subscriber = answers.subscriber_builder().create().unwrap();
        let deadline = Instant::now() + Duration::from_secs(20);
        while request.dynamic_config().number_of_subscribers() == 0 {
            assert!(Instant::now() < deadline, "no server");
            std::thread::sleep(Duration::from_millis(5));
        }
        let _ = &node;
        Self {
            node,
            request,
            publisher,
            _answers: answers,
            subscriber,
        }
    }

    /// Sends `bytes` (a whole number of words) and returns the answer's bytes.
    fn send(&self, bytes: &[u8]) -> Vec<u8> {
        assert_eq!(bytes.len() % 8, 0);
        let words: Vec<Word> = bytes
            .chunks(8)
            .map(|c| Word {
                bits: u64::from_ne_bytes(c.try_into().unwrap()),
            })
            .collect();
        let sample = self.publisher.loan_slice_uninit(words.len()).unwrap();
        let sample = sample.write_from_slice(&words);
        sample.send().unwrap();
        let deadline = Instant::now() + Duration::from_secs(10);
        loop {
            if let Some(s) = self.subscriber.receive().unwrap() {
                return bytemuck::cast_slice(s.payload()).to_vec();
            }
            assert!(Instant::now() < deadline, "no answer");
            std::hint::spin_loop();
        }
    }

    fn send_request(&self, req: &Request) -> (usize, Response) {
        let mut buf = vec![0u8; request_len(req)];
        encode_request(req, &mut buf);
        let answer = self.send(&buf);
        let mut r = Response::default();
        decode_response(&answer, &mut r).unwrap();
        (answer.len(), r)
    }
}

fn handshake() -> Request {
    let mut r = Request::default();
    r.header.kind = kind::HANDSHAKE;
    r.header.sequence = 1;
    r.dt_s = 1e-4;
    r.coupling = coupling::FORCE;
    r.n_wheels = 1;
    r.wheels[0] = WheelInput {
        x_end_m: 89.0,
        static_load_n: 84e3,
        radius_m: 0.458,
        ..WheelInput::default()
    };
    r
}

fn step(k: i64, prepare: bool) -> Request {
    let mut r = Request::default();
    r.header.kind = kind::STEP;
    r.header.sequence = 10 + k as u64;
    r.header.step_index = k;
    r.header.time_s = k as f64 * 1e-4;
    r.header.flags = if prepare { flags::PREPARE_NEXT } else { 0 };
    r.n_wheels = 1;
    let x = 89.0 + 0.01 * k as f64;
    r.wheels[0] = WheelInput {
        x_m: x + 0.01,
        x_end_m: x + 0.01,
        force_n: 84e3,
        next_x_m: if prepare { x + 0.02 } else { 0.0 },
        ..WheelInput::default()
    };
    r
}

#[test]
fn messages_are_sized_to_the_session_and_bad_ones_leave_it_unchanged() {
    let name = instance("v3-sizes");
    let _server = start_server(&name);
    let c = RawClient::open(&name);
    // A ping before any handshake tells the track's time step and scheme.
    let mut ping = Request::default();
    ping.header.kind = kind::PING;
    let (len, p) = c.send_request(&ping);
    assert_eq!(len, 64 + 64);
    assert_eq!(p.dt_s, 1e-4);
    assert_eq!(
        p.integrator,
        railtrack::cosim::protocol::integrator::WILSON_THETA
    );
    assert!(p.theta > 1.0 && (p.beta - 1.0 / 6.0).abs() < 1e-15);
    let (len, r) = c.send_request(&handshake());
    assert_eq!(r.header.status, status::OK, "{}", r.message_str());
    // Header, session information, one wheel, one compliance, one probe.
    assert_eq!(len, 64 + 64 + 88 + 8 + 64);
    assert!(r.integrator >= 1 && r.theta > 0.0 && r.beta > 0.0);

    // The bytes of step 0 (64 + 56) and its answer, with the next compliance (64 + 88 + 16 + 64).
    let (len, first) = c.send_request(&step(0, true));
    assert_eq!(first.header.status, status::OK, "{}", first.message_str());
    assert_eq!(request_len(&step(0, true)), 64 + 56);
    assert_eq!(len, 64 + 88 + 16 + 64);
    assert!(first.prepared());

    // Rolled back with a tentative copy of step 1, then malformed messages: each is refused by
    // name and the session stays at step 1.
    let mut good = vec![0u8; request_len(&step(1, false))];
    encode_request(&step(1, false), &mut good);
    let refusals: Vec<(Vec<u8>, i32, &str)> = vec![
        (
            good[..good.len() - 8].to_vec(),
            status::MALFORMED,
            "announces 120 bytes",
        ),
        (
            {
                let mut b = good.clone();
                b[..4].copy_from_slice(&2u32.to_ne_bytes());
                b
            },
            status::VERSION_MISMATCH,
            "header.version = 2",
        ),
        (
            {
                let mut b = good.clone();
                b[40..44].copy_from_slice(&200u32.to_ne_bytes());
                b
            },
            status::MALFORMED,
            "header.n_wheels = 200: at most 64",
        ),
        (vec![0u8; 8], status::VERSION_MISMATCH, "header.version = 0"),
    ];
    for (bytes, code, text) in refusals {
        let answer = c.send(&bytes);
        let mut r = Response::default();
        decode_response(&answer, &mut r).unwrap();
        assert_eq!(r.header.status, code, "{}", r.message_str());
        assert!(r.message_str().contains(text), "{}", r.message_str());
        assert_eq!(answer.len() % 8, 0);
    }
    // A checkpoint path that is not UTF-8 is refused, nothing is written.
    let mut cp = Request::default();
    cp.header.kind = kind::CHECKPOINT;
    cp.set_path("/tmp/railtrack-v3-cp-x.bin").unwrap();
    let mut b = vec![0u8; request_len(&cp)];
    encode_request(&cp, &mut b);
    b[64 + 20] = 0xff;
    let answer = c.send(&b);
    let mut r = Response::default();
    decode_response(&answer, &mut r).unwrap();
    assert_eq!(r.header.status, status::MALFORMED, "{}", r.message_str());
    assert!(r.message_str().contains("path: not UTF-8"));

    // The session went on as if nothing happened: step 1 twice gives the same bits as a fresh
    // server's step 1 would (compared here with a second identical server).
    let (_, a) = c.send_request(&step(1, false));
    assert_eq!(a.header.status, status::OK, "{}", a.message_str());
    let name2 = instance("v3-sizes-ref");
    let _server2 = start_server(&name2);
    let c2 = RawClient::open(&name2);
    c2.send_request(&handshake());
    c2.send_request(&step(0, true));
    let (_, b) = c2.send_request(&step(1, false));
    assert_eq!(
        a.wheels[0].rail_disp_m.to_bits(),
        b.wheels[0].rail_disp_m.to_bits()
    );
    assert_eq!(a.header.step_index, 2);
    let mut bye = Request::default();
    bye.header.kind = kind::SHUTDOWN;
    c.send_request(&bye);
    c2.send_request(&bye);
    let _ = &c.node;
    let _ = &c.request;
}

/// A protocol-2 request and response as such a client declares them.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("railtrack_cosim_request_v2")]
#[repr(C)]
struct RequestV2 {
    words: [u64; 5448 / 8],
}

#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("railtrack_cosim_response_v2")]
#[repr(C)]
struct ResponseV2 {
    words: [u64; 71920 / 8],
}

fn v2_pubsub<T: std::fmt::Debug + ZeroCopySend>(
    node: &Node<Ipc>,
    name: &str,
) -> iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, ()> {
    node.service_builder(&name.try_into().unwrap())
        .publish_subscribe::<T>()
        .max_publishers(4)
        .max_subscribers(4)
        .history_size(0)
        .subscriber_max_buffer_size(4)
        .open_or_create()
        .unwrap()
}

#[test]
fn a_protocol_2_client_that_came_first_gets_a_readable_version_mismatch() {
    let name = instance("v2-first");
    // The protocol-2 client opens its services before any server exists.
    let node = NodeBuilder::new().create::<Ipc>().unwrap();
    let req_service = v2_pubsub::<RequestV2>(&node, &format!("railtrack/{name}/request"));
    let publisher = req_service.publisher_builder().create().unwrap();
    let resp_service = v2_pubsub::<ResponseV2>(
        &node,
        &format!("railtrack/{name}/response/{:032x}", publisher.id().value()),
    );
    let subscriber = resp_service.subscriber_builder().create().unwrap();
    let mut server = start_server(&name);
    let _ = &mut server;
    let deadline = Instant::now() + Duration::from_secs(20);
    while req_service.dynamic_config().number_of_subscribers() == 0 {
        assert!(Instant::now() < deadline, "server did not start");
        std::thread::sleep(Duration::from_millis(5));
    }
    let mut words = [0u64; 5448 / 8];
    words[0] = u64::from(2u32) | (u64::from(kind::PING) << 32); // version 2, PING
    words[1] = 77; // sequence
    let sample = publisher.loan_uninit().unwrap();
    let sample = sample.write_payload(RequestV2 { words });
    sample.send().unwrap();
    let deadline = Instant::now() + Duration::from_secs(10);
    let answer = loop {
        if let Some(s) = subscriber.receive().unwrap() {
            break bytemuck::cast_slice::<u64, u8>(&s.payload().words).to_vec();
        }
        assert!(
            Instant::now() < deadline,
            "no answer to the protocol-2 request"
        );
        std::thread::sleep(Duration::from_millis(1));
    };
    let status_code = i32::from_ne_bytes(answer[36..40].try_into().unwrap());
    let sequence = u64::from_ne_bytes(answer[8..16].try_into().unwrap());
    let text = &answer[71920 - 160..];
    let text = String::from_utf8_lossy(&text[..text.iter().position(|&b| b == 0).unwrap()]);
    assert_eq!(status_code, status::VERSION_MISMATCH);
    assert_eq!(sequence, 77);
    assert!(
        text.contains(&format!("protocol {PROTOCOL_VERSION} server")) && text.contains("rebuild"),
        "{text}"
    );
    // The server still serves protocol 3 on the same instance.
    let c = RawClient::open(&name);
    let (_, r) = c.send_request(&handshake());
    assert_eq!(r.header.status, status::OK, "{}", r.message_str());
    let mut bye = Request::default();
    bye.header.kind = kind::SHUTDOWN;
    c.send_request(&bye);
    let deadline = Instant::now() + Duration::from_secs(10);
    while server.child.try_wait().unwrap().is_none() {
        assert!(Instant::now() < deadline, "server did not exit");
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn message_errors_name_the_version() {
    let e = MessageError::Version(2);
    assert!(e.to_string().contains("protocol 3"), "{e}");
}

#[test]
fn a_client_learns_the_servers_scheme_from_the_handshake_answer() {
    use railtrack::cosim::{Client, WaitMode};
    use railtrack::track::{Coupling, IntegratorInfo, SessionSetup, WheelSetup};
    for (integrator, alpha, variant, code) in [
        ("newmark", 0.0_f64, "chung-hulbert", 2),
        ("hht", -0.1, "chung-hulbert", 3),
        ("generalized-alpha", 0.7, "chung-hulbert", 4),
        ("generalized-alpha", 0.7, "arnold-bruls", 5),
    ] {
        let name = instance(&format!("v3-scheme-{integrator}-{variant}"));
        let sets = [
            format!("solver.integrator=\"{integrator}\""),
            format!("solver.hht_alpha={}", alpha.min(0.0)),
            format!("solver.rho_infinity={}", alpha.max(0.0)),
            format!("solver.alpha_variant=\"{variant}\""),
        ];
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_railtrack"));
        cmd.args(["serve", "--instance", &name]);
        for s in &sets {
            cmd.args(["--set", s]);
        }
        let _server = common::LoggedChild::spawn(cmd);
        let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
        let expected = IntegratorInfo::of(&common::scenario(&sets).solver);
        let mut client = Client::builder()
            .instance(&name)
            .wait(WaitMode::Busy)
            .timeout(Duration::from_secs(10))
            .connect_timeout(Duration::from_secs(20))
            .connect()
            .unwrap();
        assert_eq!(client.integrator(), None);
        let wheels = [WheelSetup {
            x_m: 50.0,
            static_load_n: 84e3,
            radius_m: 0.458,
            rail: 0,
            ..WheelSetup::default()
        }];
        client
            .start(
                1e-4,
                &SessionSetup {
                    wheels: &wheels,
                    coupling: Coupling::Force,
                    law: None,
                    next_x_m: None,
                },
            )
            .unwrap();
        let got = client
            .integrator()
            .expect("the scheme of the handshake answer");
        assert_eq!(got.kind, expected.kind);
        assert_eq!(got.code(), code, "{integrator} {variant}");
        assert_eq!(got.arnold_bruls, variant == "arnold-bruls");
        for (a, b) in [
            (got.theta, expected.theta),
            (got.beta, expected.beta),
            (got.gamma, expected.gamma),
            (got.alpha, expected.alpha),
            (got.alpha_m, expected.alpha_m),
            (got.alpha_f, expected.alpha_f),
        ] {
            assert_eq!(a.to_bits(), b.to_bits(), "{integrator}: {a} vs {b}");
        }
        client.shutdown().unwrap();
    }
}

#[test]
fn a_client_with_foreign_answer_services_cannot_break_the_server() {
    let name = instance("v3-foreign");
    let server = start_server(&name);
    let owner = RawClient::open(&name);
    let (_, r) = owner.send_request(&handshake());
    assert_eq!(r.header.status, status::OK, "{}", r.message_str());
    let (_, r) = owner.send_request(&step(0, true));
    assert_eq!(r.header.status, status::OK, "{}", r.message_str());

    // A client whose answer service holds another payload type (a fixed u64 instead of the
    // word slice), created before it asks anything.
    let node = NodeBuilder::new().create::<Ipc>().unwrap();
    let [req, _] = service_names(&name);
    let request = pubsub(&node, &req);
    let publisher = request
        .publisher_builder()
        .initial_max_slice_len(64)
        .create()
        .unwrap();
    let [resp, _] = answer_service_names(&name, publisher.id().value());
    let _foreign = node
        .service_builder(&resp.as_str().try_into().unwrap())
        .publish_subscribe::<u64>()
        .open_or_create()
        .unwrap();
    // A handshake: it would take the session if it reached it.
    let mut h = handshake();
    h.header.sequence = 99;
    let mut buf = vec![0u8; request_len(&h)];
    encode_request(&h, &mut buf);
    let words: Vec<Word> = buf
        .chunks(8)
        .map(|c| Word {
            bits: u64::from_ne_bytes(c.try_into().unwrap()),
        })
        .collect();
    let sample = publisher.loan_slice_uninit(words.len()).unwrap();
    sample.write_from_slice(&words).send().unwrap();
    assert!(
        server
            .expect_log(
                "its answer services cannot be opened",
                Duration::from_secs(10)
            )
            .is_some(),
        "the server logs the refusal"
    );
    // The owner's session goes on, at step 1.
    let (_, r) = owner.send_request(&step(1, false));
    assert_eq!(r.header.status, status::OK, "{}", r.message_str());
    assert_eq!(r.header.step_index, 2);
    let mut bye = Request::default();
    bye.header.kind = kind::SHUTDOWN;
    owner.send_request(&bye);
}

#[test]
fn refusals_keep_numbers_short_and_the_field_first() {
    use railtrack::cosim::Session;
    let sc = common::typed(|s| s.run.start_x_m = 89.0);
    let mut s = Session::new(&sc, 0).unwrap();
    let mut out = Response::default();
    s.handle(&handshake(), &mut out);
    assert_eq!(out.header.status, status::OK, "{}", out.message_str());
    let mut r = step(0, false);
    r.wheels[0].x_m = 1e308;
    s.handle(&r, &mut out);
    assert_eq!(out.header.status, status::OFF_TRACK);
    let m = out.message_str();
    assert!(
        m.starts_with("wheels[0].x_m = 1e308 m: outside the track"),
        "{m}"
    );
    let mut h = handshake();
    h.dt_s = 1.0000000001e-4;
    s.handle(&h, &mut out);
    assert_eq!(out.header.status, status::DT_MISMATCH);
    assert!(
        out.message_str()
            .starts_with("dt_s = 0.00010000000001: the server integrates"),
        "{}",
        out.message_str()
    );
}

#[test]
fn a_killed_owner_frees_the_session_while_another_client_keeps_pinging() {
    let name = instance("v3-liveness");
    let server = start_server(&name);
    // The owner: a `railtrack vehicle` process on a long run, killed once it stepped.
    let mut owner = common::LoggedChild::spawn({
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_railtrack"));
        cmd.args(["vehicle", "--instance", &name, "--out"])
            .arg(
                std::env::temp_dir().join(format!("railtrack-liveness-{}.csv", std::process::id())),
            )
            .args([
                "--set",
                "run.start_x_m=89.0",
                "--set",
                "solver.duration_s=100",
            ]);
        cmd
    });
    assert!(
        server
            .expect_log("session 1", Duration::from_secs(20))
            .is_some(),
        "the owner's session starts"
    );
    std::thread::sleep(Duration::from_millis(100));
    let other = RawClient::open(&name);
    let (_, r) = other.send_request(&handshake());
    assert_eq!(r.header.status, status::BUSY, "{}", r.message_str());
    owner.kill9();
    let killed = Instant::now();
    // Another client pings every 5 ms (so the server is never idle) and retries its handshake.
    let mut ping = Request::default();
    ping.header.kind = kind::PING;
    let freed = loop {
        for _ in 0..4 {
            other.send_request(&ping);
            std::thread::sleep(Duration::from_millis(5));
        }
        let (_, r) = other.send_request(&handshake());
        if r.header.status == status::OK {
            break killed.elapsed();
        }
        assert_eq!(r.header.status, status::BUSY, "{}", r.message_str());
        assert!(
            killed.elapsed() < Duration::from_secs(5),
            "the dead owner's session is still busy after 5 s"
        );
    };
    eprintln!("session free {freed:?} after the owner was killed");
    // The documented bound is about twice the 200 ms liveness period; 1 s leaves room for a
    // loaded machine.
    assert!(freed < Duration::from_secs(1), "{freed:?}");
    let mut bye = Request::default();
    bye.header.kind = kind::SHUTDOWN;
    other.send_request(&bye);
}

#[test]
fn clients_beyond_the_servers_limit_are_refused_with_busy_until_one_closes() {
    use railtrack::cosim::ClientError;
    let name = instance("v3-max-clients");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_railtrack"));
    cmd.args(["serve", "--instance", &name, "--max-clients", "2"]);
    let _server = common::LoggedChild::spawn(cmd);
    let connect = || blocking_client(&name).unwrap();
    let mut a = connect();
    let mut b = connect();
    a.ping().unwrap();
    b.ping().unwrap();
    let mut c = connect();
    match c.ping() {
        Err(ClientError::Refused { status, message }) => {
            assert_eq!(status, status::BUSY);
            assert!(
                message.contains("at most 2 client(s)") && message.contains("--max-clients"),
                "{message}"
            );
        }
        other => panic!("a third client was not refused: {other:?}"),
    }
    // The admitted ones are served as before; once one closes, the third gets in (the first
    // retry may still find the departed client counted: it is dropped then).
    a.ping().unwrap();
    drop(b);
    let t0 = Instant::now();
    let mut tries = 0;
    while c.ping().is_err() {
        tries += 1;
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "still refused after {tries} retries"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(tries <= 1, "{tries} refusals after a client closed");
    a.ping().unwrap();
}

#[test]
fn a_server_refuses_a_client_limit_out_of_range_by_name() {
    for bad in ["0", "16"] {
        let out = Command::new(env!("CARGO_BIN_EXE_railtrack"))
            .args([
                "serve",
                "--instance",
                &instance("v3-bad-limit"),
                "--max-clients",
                bad,
            ])
            .output()
            .unwrap();
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains(&format!("--max-clients {bad}: must be in [1, 15]")),
            "{err}"
        );
    }
}

#[test]
fn the_client_after_the_last_place_gets_a_clear_error_not_a_transport_code() {
    use railtrack::cosim::transport::{TransportError, MAX_CLIENTS};
    use railtrack::cosim::{Client, ClientError};
    let name = instance("v3-no-room");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_railtrack"));
    cmd.args(["serve", "--instance", &name]);
    let _server = common::LoggedChild::spawn(cmd);
    let connect = || blocking_client(&name);
    // The default admits MAX_CLIENTS − 1; the next is refused with BUSY by the server.
    let mut clients: Vec<Client> = (0..MAX_CLIENTS).map(|_| connect().unwrap()).collect();
    for c in &mut clients[..MAX_CLIENTS - 1] {
        c.ping().unwrap();
    }
    match clients[MAX_CLIENTS - 1].ping() {
        Err(ClientError::Refused { status, .. }) => assert_eq!(status, status::BUSY),
        other => panic!("client {MAX_CLIENTS} was not refused: {other:?}"),
    }
    match connect() {
        Err(ClientError::Transport(e @ TransportError::NoRoom(_))) => {
            let text = e.to_string();
            assert!(text.contains("no room for another client") && !text.contains("Exceeds"));
        }
        other => panic!("client {} got {other:?}", MAX_CLIENTS + 1),
    }
}

/// A client of `instance` that blocks while it waits (many of them share two cores).
fn blocking_client(
    instance: &str,
) -> Result<railtrack::cosim::Client, railtrack::cosim::ClientError> {
    railtrack::cosim::Client::builder()
        .instance(instance)
        .wait(railtrack::cosim::WaitMode::Block)
        .timeout(Duration::from_secs(10))
        .connect_timeout(Duration::from_secs(20))
        .connect()
}
