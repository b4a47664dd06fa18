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
    let zero = vec![0u8; payload];
    let (start, pinned) = std::thread::scope(|s| -> Result<(Instant, bool), String> {
        let a = s.spawn(|| -> Result<bool, String> {
            let pinned = cores >= 2 && pin(0);
            let tx = a2b
                .publisher_builder()
                .initial_max_slice_len(payload)
                .create()
                .map_err(|e| err("publisher")(&e))?;
            let rx = b2a
                .subscriber_builder()
                .create()
                .map_err(|e| err("subscriber")(&e))?;
            ready.wait();
            go.wait();
            for _ in 0..iterations {
                let sample = tx
                    .loan_slice_uninit(payload)
                    .map_err(|e| err("loan")(&e))?
                    .write_from_slice(&zero);
                sample.send().map_err(|e| err("send")(&e))?;
                while rx.receive().map_err(|e| err("receive")(&e))?.is_none() {}
            }
            Ok(pinned)
        });
        let b = s.spawn(|| -> Result<bool, String> {
            let pinned = cores >= 2 && pin(1);
            let tx = b2a
                .publisher_builder()
                .initial_max_slice_len(payload)
                .create()
                .map_err(|e| err("publisher")(&e))?;
            let rx = a2b
                .subscriber_builder()
                .create()
                .map_err(|e| err("subscriber")(&e))?;
            ready.wait();
            go.wait();
            for _ in 0..iterations {
                let sample = tx
                    .loan_slice_uninit(payload)
                    .map_err(|e| err("loan")(&e))?
                    .write_from_slice(&zero);
                while rx.receive().map_err(|e| err("receive")(&e))?.is_none() {}
                sample.send().map_err(|e| err("send")(&e))?;
            }
            Ok(pinned)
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
