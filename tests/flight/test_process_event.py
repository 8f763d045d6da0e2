"""The e-stop's cross-process event: set() never blocks, whatever the waiting process does."""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import time

from groundstation.flight.process_event import ProcessEvent


def _waiter(event: ProcessEvent, ready, woke) -> None:  # type: ignore[no-untyped-def]
    ready.value = 1
    while not event.wait(0.05):
        pass
    woke.value = 1


def _start(ctx):  # type: ignore[no-untyped-def]
    event = ProcessEvent(ctx)
    ready, woke = ctx.RawValue("b", 0), ctx.RawValue("b", 0)
    child = ctx.Process(target=_waiter, args=(event, ready, woke), daemon=True)
    child.start()
    deadline = time.monotonic() + 30
    while not ready.value and time.monotonic() < deadline:
        time.sleep(0.01)
    assert ready.value, "the waiting process never started"
    time.sleep(0.1)  # inside wait()
    return event, child, woke


def test_set_returns_at_once_while_the_waiter_is_frozen_and_it_wakes_on_resume() -> None:
    ctx = mp.get_context("fork")
    event, child, woke = _start(ctx)
    os.kill(child.pid, signal.SIGSTOP)
    try:
        t0 = time.monotonic()
        event.set()
        event.set()
        took = time.monotonic() - t0
        assert event.is_set()
        assert took < 0.05, f"set() took {took:.3f} s against a frozen waiter"
    finally:
        os.kill(child.pid, signal.SIGCONT)
    child.join(10)
    assert woke.value == 1 and child.exitcode == 0


def test_set_returns_when_the_waiter_was_killed_while_waiting() -> None:
    """``multiprocessing.Event.set()`` blocks for ever here (the dead waiter never
    acknowledges); ours returns."""
    ctx = mp.get_context("fork")
    event, child, _woke = _start(ctx)
    child.kill()
    child.join(10)
    t0 = time.monotonic()
    event.set()
    assert time.monotonic() - t0 < 0.05
    assert event.wait(0) is True


def test_wait_times_out_unset_and_returns_at_once_once_set() -> None:
    event = ProcessEvent()
    t0 = time.monotonic()
    assert event.wait(0.05) is False
    assert time.monotonic() - t0 >= 0.04
    event.set()
    t0 = time.monotonic()
    assert event.wait(5) is True
    assert time.monotonic() - t0 < 0.05
