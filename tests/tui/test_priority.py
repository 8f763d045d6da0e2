"""The console runs below the flight (groundstation.tui.priority): it drops to SCHED_IDLE
after starting the fork server, and what it starts through that server keeps the normal
policy, as the flight processes do. Run in a subprocess: the policy cannot be undone."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from tests.tui.conftest import ROOT

SCRIPT = """
import multiprocessing as mp, os
from groundstation.tui.priority import flight_start_method, lower_console_priority

def child(q):
    q.put(os.sched_getscheduler(0))

if __name__ == "__main__":
    assert flight_start_method() == "spawn"
    method = lower_console_priority()
    ctx = mp.get_context(method)
    q = ctx.Queue()
    p = ctx.Process(target=child, args=(q,))
    p.start()
    print(method, os.sched_getscheduler(0) == os.SCHED_IDLE, q.get() == os.SCHED_OTHER)
    p.join()
"""


@pytest.mark.skipif(not hasattr(os, "SCHED_IDLE"), reason="Linux scheduling policies")
def test_the_console_drops_to_sched_idle_and_its_flights_do_not(tmp_path):
    script = tmp_path / "prio.py"
    script.write_text(SCRIPT, encoding="utf-8")
    out = subprocess.run([sys.executable, str(script)], cwd=ROOT, capture_output=True,
                         text=True, timeout=60, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["forkserver", "True", "True"]
