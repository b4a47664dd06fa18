"""Measures the cost of running a study on a Dask cluster against local threads.

    python3 examples/studies/dask_overhead.py [--cases 40] [--workers 2] [--repeats 3] [--json]

Starts a scheduler and WORKERS single-thread workers on loopback, runs the same study of
CASES cases (one speed, seeds 1..CASES, about 0.2 s of computing each) on local threads and on
the cluster REPEATS times each, interleaved, and prints the time per case of each (the fastest
repeat) and the overhead per case: (T_cluster − T_local) · WORKERS / CASES. With --json, one
JSON line (what `railtrack bench` reads).
"""

import argparse
import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import railtrack

STUDY = """
[set]
"solver.duration_s" = 1.4
"irregularity.wheel_flat.length_m" = 0.0
"irregularity.track.psd" = "german-low"
"run.probe_x_m" = 60.0
[[axis]]
key = "irregularity.track.seed"
range = {{ from = 1, to = {n} }}
[[axis]]
key = "run.speeds_kmh"
values = [250]
"""


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--cases", type=int, default=40)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--json", action="store_true")
    a = p.parse_args()
    from dask.distributed import Client
    tmp = Path(tempfile.mkdtemp())
    study = tmp / "study.toml"
    study.write_text(STUDY.format(n=a.cases))
    dask = [str(Path(sys.executable).with_name("dask"))]
    if not Path(dask[0]).exists():
        dask = [shutil.which("dask")]
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    addr = f"tcp://127.0.0.1:{port}"
    procs = [subprocess.Popen(dask + ["scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    procs += [subprocess.Popen(dask + ["worker", addr, "--nthreads", "1", "--no-nanny", "--no-dashboard",
                                       "--memory-limit", "0"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) for _ in range(a.workers)]
    try:
        client = Client(addr, timeout=60)
        client.wait_for_workers(a.workers, timeout=60)
        # Warm the workers (import, first study build) before timing.
        railtrack.sweep(study, client=client, out=tmp / "warm", plots=False)
        # Interleaved repeats; the fastest of each is the least disturbed by the host.
        t_locals, t_clusters = [], []
        for k in range(a.repeats):
            t0 = time.perf_counter()
            local = railtrack.sweep(study, out=tmp / f"local{k}", workers=a.workers, plots=False)
            t_locals.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            cl = railtrack.sweep(study, client=client, out=tmp / f"cluster{k}", plots=False)
            t_clusters.append(time.perf_counter() - t0)
        t_local, t_cluster = min(t_locals), min(t_clusters)
        client.close()
        assert local.ran == cl.ran == a.cases
        per_case = t_local * a.workers / a.cases
        overhead = (t_cluster - t_local) * a.workers / a.cases
        if a.json:
            print(json.dumps({"cases": a.cases, "workers": a.workers, "local_s": t_local,
                              "dask_s": t_cluster, "case_ms": per_case * 1e3,
                              "overhead_ms_per_case": overhead * 1e3,
                              "overhead_percent": 100 * overhead / per_case}))
        else:
            print(f"{a.cases} cases on {a.workers} workers: local threads {t_local:.2f} s "
                  f"({per_case * 1e3:.1f} ms of computing per case), Dask {t_cluster:.2f} s; "
                  f"overhead {overhead * 1e3:.1f} ms per case = {100 * overhead / per_case:.1f} % of a case")
    finally:
        for pr in procs:
            pr.kill()
            pr.wait()
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
