//! Round trip of one step message over iceoryx2 (busy waits on both sides) to an echo peer
//! process: `cargo bench --bench transport`.

use divan::Bencher;
use railtrack::bench::{PeerClient, Transport};

fn main() {
    railtrack::cosim::quiet_middleware_logs();
    divan::main();
}

struct Peer(std::process::Child);

impl Drop for Peer {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[divan::bench(args = [1, 16])]
fn iceoryx2_busy_round_trip(bencher: Bencher, wheels: usize) {
    let t = Transport::Iceoryx2Busy;
    let endpoint = railtrack::bench::peer::endpoint(t, wheels);
    let _peer = Peer(
        std::process::Command::new(env!("CARGO_BIN_EXE_railtrack"))
            .args(["bench-peer", t.name(), &endpoint])
            .spawn()
            .unwrap(),
    );
    let mut client = PeerClient::connect(t, &endpoint, wheels).unwrap();
    for k in 0..1000 {
        client.round_trip(k).unwrap();
    }
    let mut k = 1000;
    bencher.bench_local(|| {
        k += 1;
        client.round_trip(k).unwrap()
    });
    client.stop();
}
