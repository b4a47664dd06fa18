"""`railtrack.enter_realtime`: the calling thread's real-time mode, what holds and what the host
refused; bad options are refused by name and change nothing."""

import threading

import pytest

import railtrack


def test_enter_realtime_reports_what_holds_on_its_own_thread():
    got = {}

    def body():
        got["r"] = railtrack.enter_realtime(priority=10)

    t = threading.Thread(target=body)
    t.start()
    t.join(timeout=30)
    r = got["r"]
    assert set(r) == {"locked", "pinned", "fifo", "refused"}
    assert isinstance(r["locked"], bool) and isinstance(r["refused"], list)
    # Whatever the host granted is named, whatever it refused is said.
    assert (r["fifo"] == 10) or any("SCHED_FIFO" in w for w in r["refused"])
    assert (r["pinned"] is not None) or any("pinned" in w for w in r["refused"])


def test_bad_realtime_options_are_refused_by_name():
    with pytest.raises(ValueError, match=r"priority = 0: must be in \[1, 99\]"):
        railtrack.enter_realtime(priority=0)
    with pytest.raises(ValueError, match="cpu = 4096: must be one of the cores"):
        railtrack.enter_realtime(cpu=4096)
