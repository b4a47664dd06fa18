"""The command line for the tests, and `railtrack serve` of a scenario on a unique instance with
a client."""

import os
import shutil
import subprocess
import uuid
from contextlib import contextmanager
from pathlib import Path

import pytest

import railtrack

ROOT = Path(__file__).resolve().parents[2]


def cli():
    """The command line: `RAILTRACK_BIN` (set by `cargo test`), else `railtrack` on PATH, else
    target/release/railtrack of this checkout; the test is skipped without one."""
    exe = os.environ.get("RAILTRACK_BIN") or shutil.which("railtrack")
    if exe:
        return exe
    exe = ROOT / "target" / "release" / "railtrack"
    if not exe.exists():
        pytest.skip("no railtrack executable (set RAILTRACK_BIN or cargo build --release)")
    return str(exe)


@contextmanager
def served(cli, scenario, tmp_path, prefix="pytest"):
    """Starts `railtrack serve` (the executable `cli`) with `scenario` on an instance of its
    own and yields a connected `railtrack.Client`; the client shuts the server down at the end
    (the server is killed if it is still there)."""
    scenario_file = tmp_path / "scenario.toml"
    scenario_file.write_text(scenario.show())
    instance = f"{prefix}-{uuid.uuid4().hex[:12]}"
    server = subprocess.Popen([cli, "serve", str(scenario_file), "--instance", instance, "--quiet"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        with railtrack.Client(instance, timeout_s=20.0) as client:
            yield client
            client.shutdown()
        server.wait(timeout=20)
    finally:
        if server.poll() is None:
            server.kill()
            server.wait()
