"""`railtrack.sweep`: the local run against `railtrack sweep`, and a Dask cluster on loopback
(a scheduler and two workers, one killed with SIGKILL mid-study) against the local run."""

import csv
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

import railtrack

STUDY = """
[set]
"solver.duration_s" = {duration}
"irregularity.track.psd" = "german-low"
[[axis]]
key = "run.speeds_kmh"
values = [200, 300]
[[axis]]
key = "irregularity.track.seed"
range = {{ from = 1, to = {seeds} }}
"""


def rows(path: Path):
    with open(path, newline="") as f:
        r = list(csv.reader(f))
    head, body = r[0], r[1:]
    wall = head.index("wall_time_s")
    return head, [[v for k, v in enumerate(row) if k != wall] for row in body]


def bin_path():
    return os.environ.get("RAILTRACK_BIN") or shutil.which("railtrack")


def test_local_sweep_matches_the_command_line(tmp_path):
    study = tmp_path / "study.toml"
    study.write_text(STUDY.format(duration=0.05, seeds=2))
    r = railtrack.sweep(study, out=tmp_path / "py", workers=2)
    assert (r.n_cases, r.ran, r.resumed, r.failures) == (4, 4, 0, [])
    exe = bin_path()
    if exe is None:
        pytest.skip("RAILTRACK_BIN is not set and railtrack is not on PATH")
    subprocess.run([exe, "sweep", str(study), "--out", str(tmp_path / "cli"), "--quiet", "--no-plots"],
                   check=True, stdout=subprocess.DEVNULL, timeout=300)
    assert rows(tmp_path / "py" / "cases.csv") == rows(tmp_path / "cli" / "cases.csv")
    a = json.loads((tmp_path / "py" / "statistics.json").read_text())
    b = json.loads((tmp_path / "cli" / "statistics.json").read_text())
    assert a == b and len(a["groups"]) == 2 and a["groups"][0]["n"] == 2
    assert (tmp_path / "py" / "exceedance_contact_force.png").stat().st_size > 1000
    # The same directory again without resume is refused; with it, nothing runs.
    with pytest.raises(RuntimeError, match="--resume"):
        railtrack.sweep(study, out=tmp_path / "py")
    again = railtrack.sweep(study, out=tmp_path / "py", resume=True)
    assert (again.ran, again.resumed) == (0, 4)
    # A bad study names the key.
    bad = tmp_path / "bad.toml"
    bad.write_text('mode = "cross"\n')
    with pytest.raises(ValueError, match='mode = "cross": must be "grid" or "zip"'):
        railtrack.sweep(bad, out=tmp_path / "bad")


def _dask_available():
    try:
        import dask.distributed  # noqa: F401
        return True
    except ImportError:
        return False


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _dask_cli():
    exe = Path(sys.executable).with_name("dask")
    return [str(exe)] if exe.exists() else ([shutil.which("dask")] if shutil.which("dask") else None)


def test_dask_cluster_with_a_killed_worker_equals_the_local_run(tmp_path):
    if not _dask_available():
        if os.environ.get("RAILTRACK_REQUIRE_DASK"):
            pytest.fail("RAILTRACK_REQUIRE_DASK is set, but dask.distributed cannot be imported")
        pytest.skip("dask.distributed is not installed (pip install 'dask[distributed]')")
    dask = _dask_cli()
    assert dask, "the dask command is not installed next to python"
    study = tmp_path / "study.toml"
    study.write_text(STUDY.format(duration=0.4, seeds=16))  # 32 cases
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, DASK_DISTRIBUTED__WORKER__DAEMON="False")
    procs = []
    log = open(tmp_path / "dask.log", "wb")
    try:
        procs.append(subprocess.Popen(dask + ["scheduler", "--host", "127.0.0.1", "--port", str(port),
                                              "--no-dashboard"], stdout=log, stderr=log, env=env))
        workers = [subprocess.Popen(dask + ["worker", addr, "--nthreads", "1", "--no-nanny",
                                            "--no-dashboard", "--memory-limit", "0"],
                                    stdout=log, stderr=log, env=env) for _ in range(2)]
        procs += workers
        from dask.distributed import Client
        client = Client(addr, timeout=60)
        try:
            client.wait_for_workers(2, timeout=60)
            out = tmp_path / "cluster"
            cases = out / "cases"
            import threading
            killed = {}

            def killer():
                t0 = time.time()
                while time.time() - t0 < 120:
                    n = len(list(cases.glob("case-*.json"))) if cases.exists() else 0
                    if n >= 4:
                        workers[0].send_signal(signal.SIGKILL)
                        killed["at"] = n
                        return
                    time.sleep(0.005)

            th = threading.Thread(target=killer)
            th.start()
            r = railtrack.sweep(study, client=client, out=out, plots=False)
            th.join()
        finally:
            client.close()
        assert "at" in killed and killed["at"] < 32, killed
        assert workers[0].wait(timeout=10) == -signal.SIGKILL
        assert (r.n_cases, r.ran, r.failures) == (32, 32, [])
        files = sorted(p.name for p in cases.glob("case-*.json"))
        assert files == [f"case-{i:06d}.json" for i in range(32)]
        local = railtrack.sweep(study, out=tmp_path / "local", workers=2, plots=False)
        assert local.ran == 32
        head, a = rows(out / "cases.csv")
        _, b = rows(tmp_path / "local" / "cases.csv")
        assert [row[0] for row in a] == [str(i) for i in range(32)]  # each case exactly once
        assert a == b
        assert json.loads((out / "statistics.json").read_text()) == \
            json.loads((tmp_path / "local" / "statistics.json").read_text())
        # The command-line form against the same scheduler: a resume that finds every case.
        cp = subprocess.run([sys.executable, "-m", "railtrack.sweep", str(study), "--scheduler", addr,
                             "--out", str(out), "--resume", "--no-plots"],
                            capture_output=True, text=True, timeout=120)
        assert cp.returncode == 0, cp.stderr
        assert "0 case(s) run" in cp.stdout and "32 resumed" in cp.stdout, cp.stdout
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
            p.wait(timeout=10)
        log.close()
