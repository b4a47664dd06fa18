"""`railtrack.settle`: the local run against `railtrack settle`, and the trains of every cycle on
a Dask cluster on loopback (a scheduler and two workers) against the local run."""

import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest

import railtrack

SETTLE = """
name = "test"
[set]
"irregularity.wheel_flat.length_m" = 0.0
"track.length_m" = 60.0
"track.zones" = [{ from_m = 30.0, to_m = 60.0, ballast_stiffness_n_m = 6.0e7 }]
"solver.dt_s" = 2.0e-4
"run.start_x_m" = 5.0
"run.probe_x_m" = 30.0

[[traffic]]
name = "fast"
set = { "run.speeds_kmh" = [200.0], "solver.duration_s" = 0.75 }
axles_per_day = 200

[[traffic]]
name = "slow"
set = { "run.speeds_kmh" = [120.0], "solver.duration_s" = 1.2, "vehicle.sprung_mass_kg" = 9000.0 }
passes_per_day = 60

[settlement]
law = "varandas"
days = 200
cycle_days = 50
zone = [12.0, 40.0]
"""


def bin_path():
    return os.environ.get("RAILTRACK_BIN") or shutil.which("railtrack")


def test_local_settle_matches_the_command_line(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(SETTLE)
    r = railtrack.settle(f, out=tmp_path / "py", workers=2)
    assert r.day == 200.0 and r.ran > 4 and r.max_settlement_m > 0
    assert (tmp_path / "py" / "settlement_profile.png").stat().st_size > 1000
    exe = bin_path()
    if exe is None:
        pytest.skip("RAILTRACK_BIN is not set and railtrack is not on PATH")
    subprocess.run([exe, "settle", str(f), "--out", str(tmp_path / "cli"), "--quiet", "--no-plots"],
                   check=True, stdout=subprocess.DEVNULL, timeout=300)
    assert (tmp_path / "py" / "settlement.csv").read_text() == (tmp_path / "cli" / "settlement.csv").read_text()
    with pytest.raises(RuntimeError, match="--resume"):
        railtrack.settle(f, out=tmp_path / "py")
    bad = tmp_path / "bad.toml"
    bad.write_text(SETTLE.replace('law = "varandas"', 'law = "shenton"'))
    with pytest.raises(ValueError, match='settlement.law = "shenton"'):
        railtrack.settle(bad, out=tmp_path / "bad")


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_settle_on_a_dask_cluster_equals_the_local_run(tmp_path):
    try:
        import dask.distributed  # noqa: F401
    except ImportError:
        if os.environ.get("RAILTRACK_REQUIRE_DASK"):
            pytest.fail("RAILTRACK_REQUIRE_DASK is set, but dask.distributed cannot be imported")
        pytest.skip("dask.distributed is not installed (pip install 'dask[distributed]')")
    exe = Path(sys.executable).with_name("dask")
    dask = [str(exe)] if exe.exists() else ([shutil.which("dask")] if shutil.which("dask") else None)
    assert dask, "the dask command is not installed next to python"
    f = tmp_path / "s.toml"
    f.write_text(SETTLE)
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, DASK_DISTRIBUTED__WORKER__DAEMON="False")
    log = open(tmp_path / "dask.log", "wb")
    procs = []
    try:
        procs.append(subprocess.Popen(dask + ["scheduler", "--host", "127.0.0.1", "--port", str(port),
                                              "--no-dashboard"], stdout=log, stderr=log, env=env))
        procs += [subprocess.Popen(dask + ["worker", addr, "--nthreads", "1", "--no-nanny",
                                           "--no-dashboard", "--memory-limit", "0"],
                                   stdout=log, stderr=log, env=env) for _ in range(2)]
        from dask.distributed import Client
        client = Client(addr, timeout=60)
        try:
            client.wait_for_workers(2, timeout=60)
            r = railtrack.settle(f, client=client, out=tmp_path / "cluster", plots=False)
        finally:
            client.close()
        local = railtrack.settle(f, out=tmp_path / "local", workers=2, plots=False)
        assert r.day == local.day == 200.0 and r.ran == local.ran
        assert (tmp_path / "cluster" / "settlement.csv").read_text() == \
            (tmp_path / "local" / "settlement.csv").read_text()
    finally:
        for p in procs:
            p.kill()
            p.wait(timeout=30)
