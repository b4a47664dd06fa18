//! iceoryx2's own publish–subscribe latency method, run here as an anchor for the transport
//! rows: two participants in a ping-pong over two services (`a2b`, `b2a`; history 0, a buffer of
//! one sample, safe overflow), each a thread pinned to its own core that busy-waits for the
//! other's sample, the smallest payload (one byte), and the one-way latency taken as the total
//! time over twice the iterations. This follows the method of `benchmarks/publish-subscribe` in
//! the iceoryx2 repository; the code is this crate's.

use std::sync::Barrier;
use std::time::Instant;

use iceoryx2::prelude::*;
use serde::Serialize;

type Ipc = ipc::Service;

/// What one run of the method measured.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Anchor {
    /// Ping-pong iterations (A → B → A).
    pub iterations: u64,
    /// Payload, bytes.
    pub payload_bytes: usize,
    /// Total time / (2 × iterations), ns.
    pub one_way_ns: f64,
    /// Whether both threads were pinned to their cores (0 and 1).
    pub pinned: bool,
}

fn err(what: &'static str) -> impl Fn(&dyn std::fmt::Debug) -> String {
    move |e| format!("iceoryx2 anchor {what}: {e:?}")
}

/// Pins the calling thread to `core` (false where the host refuses).
fn pin(core: usize) -> bool {
    // SAFETY: a zeroed cpu_set_t is the empty set; CPU_SET and sched_setaffinity only read and
    // write it.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(core, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0
    }
}

type Factory = iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, [u8], ()>;

/// One participant of the ping-pong: publishes on `tx`, busy-waits on `rx`, pinned to `core`;
/// the `first` sends before it waits, the other after. Both start together at the barriers.
/// Whether it was pinned.
fn participant(
    tx: &Factory,
    rx: &Factory,
    core: Option<usize>,
    first: bool,
    iterations: u64,
    payload: usize,
    [ready, go]: [&Barrier; 2],
) -> Result<bool, String> {
    let pinned = core.is_some_and(pin);
    let tx = tx
        .publisher_builder()
        .initial_max_slice_len(payload)
        .create()
        .map_err(|e| err("publisher")(&e))?;
    let rx = rx
        .subscriber_builder()
        .create()
        .map_err(|e| err("subscriber")(&e))?;
    let zero = vec![0u8; payload];
    ready.wait();
    go.wait();
    for _ in 0..iterations {
        let sample = tx
            .loan_slice_uninit(payload)
            .map_err(|e| err("loan")(&e))?
            .write_from_slice(&zero);
        let reply = if first {
            sample.send().map_err(|e| err("send")(&e))?;
            None
        } else {
            Some(sample)
        };
        while rx.receive().map_err(|e| err("receive")(&e))?.is_none() {}
        if let Some(sample) = reply {
            sample.send().map_err(|e| err("send")(&e))?;
        }
    }
    Ok(pinned)
}

/// Runs the method for `iterations` ping-pongs of a `payload`-byte sample.
///
/// # Errors
/// An iceoryx2 service or port that cannot be created, as text.
pub fn run(iterations: u64, payload: usize) -> Result<Anchor, String> {
    let node = NodeBuilder::new()
        .create::<Ipc>()
        .map_err(|e| err("node")(&e))?;
    let tag = format!(
        "railtrack-anchor/{}-{}",
        std::process::id(),
        Instant::now().elapsed().as_nanos()
    );
    let service = |dir: &str| {
        let name =
            ServiceName::new(&format!("{tag}/{dir}")).map_err(|e| err("service name")(&e))?;
        node.service_builder(&name)
            .publish_subscribe::<[u8]>()
            .max_publishers(1)
            .max_subscribers(1)
            .history_size(0)
            .subscriber_max_buffer_size(1)
            .enable_safe_overflow(true)
            .create()
            .map_err(|e| err("service")(&e))
    };
    let (a2b, b2a) = (service("a2b")?, service("b2a")?);
    let ready = Barrier::new(3);
    let go = Barrier::new(3);
    let cores = std::thread::available_parallelism().map_or(1, std::num::NonZero::get);
    let (start, pinned) = std::thread::scope(|s| -> Result<(Instant, bool), String> {
        let (ready, go, a2b, b2a) = (&ready, &go, &a2b, &b2a);
        let pin_them = cores >= 2;
        let a = s.spawn(move || {
            participant(
                a2b,
                b2a,
                pin_them.then_some(0),
                true,
                iterations,
                payload,
                [ready, go],
            )
        });
        let b = s.spawn(move || {
            participant(
                b2a,
                a2b,
                pin_them.then_some(1),
                false,
                iterations,
                payload,
                [ready, go],
            )
        });
        ready.wait();
        let start = Instant::now();
        go.wait();
        let pa = a
            .join()
            .map_err(|_| "iceoryx2 anchor: participant A panicked".to_string())??;
        let pb = b
            .join()
            .map_err(|_| "iceoryx2 anchor: participant B panicked".to_string())??;
        Ok((start, pa && pb))
    })?;
    let total = start.elapsed().as_secs_f64();
    Ok(Anchor {
        iterations,
        payload_bytes: payload,
        one_way_ns: total / (2 * iterations) as f64 * 1e9,
        pinned,
    })
}
