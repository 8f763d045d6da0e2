"""Shared fixtures: real cflib connected to the fake Crazyflie, in-process or over UDP."""

from __future__ import annotations

import atexit
import itertools
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cflib.crtp
import pytest
from cflib.crazyflie import Crazyflie
from cflib.crazyflie.syncCrazyflie import SyncCrazyflie

import groundstation.sim as gsim
from groundstation.sim import registry

if TYPE_CHECKING:
    from groundstation.flight.session import FlightSession
    from groundstation.flight.status import FlightResult

_ids = itertools.count()

# hardware-style connections (udp://) keep cflib's TOC cache (groundstation.link.toc_cache)
# under XDG_CACHE_HOME: the suite's go to a directory of its own, not the user's cache
os.environ["XDG_CACHE_HOME"] = tempfile.mkdtemp(prefix="groundstation-tests-cache-")
atexit.register(shutil.rmtree, os.environ["XDG_CACHE_HOME"], ignore_errors=True)

if not any(cls.__name__ == "UdpDriver" for cls in cflib.crtp.CLASSES):
    cflib.crtp.init_drivers()  # the stock drivers (udp:// among them); sim:// is already first


LOADED_MACHINE_LINK_TIMEOUT_S = 0.5
"""The link-loss timeout of the real-time tests' missions (a mission's default is 0.1 s).

A fake in the flight process, or a UDP fake in the test process, shares the CPU with the
flight: on a loaded machine a starved process shows telemetry gaps of 100 ms and more that a
radio link would not have, and the flight (rightly) lands for link loss before the stop under
test. Those tests are about their stop paths, not link-loss detection (``test_failsafes.py``
covers that in lockstep), so they fly with this margin."""


def with_link_margin(mission: Path, directory: Path) -> Path:
    """``mission`` with :data:`LOADED_MACHINE_LINK_TIMEOUT_S`, written into ``directory``."""
    text = mission.read_text(encoding="utf-8")
    line = f"  link_timeout_s: {LOADED_MACHINE_LINK_TIMEOUT_S}\n"
    text = text.replace("\nsafety:\n", "\nsafety:\n" + line, 1)
    assert line in text, f"{mission} has no top-level safety: section"
    path = directory / mission.name
    path.write_text(text, encoding="utf-8")
    return path


def unique_uri(query: str = "") -> str:
    """A sim:// URI naming a fresh vehicle, so tests never share state."""
    uri = f"sim://t{os.getpid()}x{next(_ids)}"
    return f"{uri}?{query}" if query else uri


@contextmanager
def connected(uri: str, cache_dir: str | None = None) -> Iterator[SyncCrazyflie]:
    cf = Crazyflie(rw_cache=cache_dir) if cache_dir else Crazyflie()
    scf = SyncCrazyflie(uri, cf=cf)
    scf.open_link()
    try:
        yield scf
    finally:
        scf.close_link()


@pytest.fixture
def lockstep() -> Iterator[tuple[SyncCrazyflie, gsim.SimVehicle]]:
    """cflib connected to a lockstep vehicle (profile cf21, seed 1)."""
    uri = unique_uri("speed=lockstep&seed=1")
    with connected(uri) as scf:
        yield scf, gsim.get_vehicle(uri)
    registry.remove(uri)


MISSIONS = Path(__file__).resolve().parents[1] / "missions"


def fly_lockstep(tmp_path: Path, mission: str = "perch_fixed.yaml", seed: int = 0,
                 **options: Any) -> tuple[FlightResult, FlightSession]:
    """One lockstep flight of a shipped mission through a fresh FlightSession (recorded into
    ``tmp_path`` unless ``record=False``)."""
    from groundstation.flight.session import FlightOptions, FlightSession
    from groundstation.mission import loader

    opts = FlightOptions(speed="max", seed=seed, log_dir=str(tmp_path), **options)
    session = FlightSession(loader.load(MISSIONS / mission), opts)
    return session.run(), session


_SHARED_FLIGHTS: dict[tuple[Any, ...], tuple[FlightResult, FlightSession]] = {}


CASE2_SEED = 1
"""The seed of the tests' ``perch_pose_change`` flight (the paper's case 2). Seed 0 is one of
the 9 of 160 nominal seeds on which that mission fails (its first perch settles at
θ ≈ 1.1 rad with the front motors at their limit and times out; bench/RESULTS.md, "The
ranger on the wall"): the rate is ``bench/perch_seeds.py``'s to measure, and a test of what
a completed case 2 records needs a flight that completes."""


@pytest.fixture(scope="session")
def shared_flight(tmp_path_factory: pytest.TempPathFactory
                  ) -> Callable[..., tuple[FlightResult, FlightSession]]:
    """``shared_flight(mission, seed=0, **options)``: the lockstep flight of
    :func:`fly_lockstep`, flown once per test session for each (mission, seed, options) and
    handed to every test that asks for it. Lockstep flights are deterministic, so a test
    gets the flight it would have flown itself; the result, the session and the recording
    are shared: read them, never change them. Options must be hashable (no callbacks: a
    flight with a hook is a test's own)."""

    def get(mission: str = "perch_fixed.yaml", seed: int = 0,
            **options: Any) -> tuple[FlightResult, FlightSession]:
        key = (mission, seed, tuple(sorted(options.items())))
        if key not in _SHARED_FLIGHTS:
            directory = tmp_path_factory.mktemp(f"shared-{mission.split('.')[0]}-{seed}")
            _SHARED_FLIGHTS[key] = fly_lockstep(directory, mission, seed, **options)
        return _SHARED_FLIGHTS[key]

    return get


def free_udp_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


_UDP_SIM: list[subprocess.Popen[str]] = []
"""The session's `groundstation sim` process, while it runs (see :func:`udp_sim`)."""
_LAST_UDP_SIM_TEST: list[str] = []
"""The node id of the last test of the run that takes :func:`udp_sim`."""


def _stop_udp_sim() -> None:
    while _UDP_SIM:
        proc = _UDP_SIM.pop()
        proc.terminate()
        proc.wait(timeout=10)


REAL_TIME_FILES = frozenset({
    "tests/flight/test_cli_fly.py",
    "tests/flight/test_hardware_readiness.py",
    "tests/flight/test_realtime_stops.py",
    "tests/link/test_preflight.py",
    "tests/recording/test_full_disk.py",
    "tests/sim/test_cfclient.py",
    "tests/sim/test_flight.py",
    "tests/sim/test_logging.py",
    "tests/tui/test_estop.py",
    "tests/tui/test_fly_hover_by_keys.py",
    "tests/tui/test_recovery.py",
})
"""The files whose tests fly, or stream telemetry, in real time against a wall-clock figure
(a rate, a latency, a link timeout): one xdist group, so that under ``-n 2`` two of them never
share the CPU with each other (a lockstep test beside one is what a loaded machine does)."""
UDP_SIM_FILES = frozenset({
    "tests/sim/test_connect.py",
    "tests/sim/test_logging.py",
    "tests/sim/test_udp_server.py",
})
"""The files that take :func:`udp_sim`: with the real-time files, one xdist group, so that one
worker starts the session's UDP fake and stops it after its last test."""


_REAL_TIME_GROUP = REAL_TIME_FILES | UDP_SIM_FILES
"""The files of the ``"real-time"`` group."""


def xdist_group_of(path: str) -> str:
    """The xdist group (``--dist loadgroup``, pyproject's addopts) of a test file, given
    relative to the repository: its own path (a file's tests, and its module-scoped
    fixtures and shared flights, stay on one worker, as ``--dist loadfile``), or
    ``"real-time"`` for :data:`REAL_TIME_FILES` and :data:`UDP_SIM_FILES`."""
    return "real-time" if path in _REAL_TIME_GROUP else path


@pytest.hookimpl(trylast=True)
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Put each test without an ``xdist_group`` mark into its file's group
    (:func:`xdist_group_of`), the real-time group's tests first (the longest unit of work:
    begun last, the other worker would wait for it), each file's tests in their order; then
    note the last test that takes ``udp_sim`` (after -k/-m have deselected theirs)."""
    real_time: set[str] = set()
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            group = xdist_group_of(item.path.relative_to(config.rootpath).as_posix())
            item.add_marker(pytest.mark.xdist_group(group))
            if group == "real-time":
                real_time.add(item.nodeid)
    items.sort(key=lambda item: item.nodeid not in real_time)
    users = [item.nodeid for item in items if "udp_sim" in getattr(item, "fixturenames", ())]
    _LAST_UDP_SIM_TEST[:] = users[-1:]


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_teardown(item: pytest.Item, nextitem: pytest.Item | None) -> Iterator[None]:
    """Stop the UDP fake once its last test has torn down: it takes about 8 % of a core
    idling, which the rest of the session should not pay."""
    yield
    if _LAST_UDP_SIM_TEST and item.nodeid == _LAST_UDP_SIM_TEST[0]:
        _stop_udp_sim()


@pytest.fixture(scope="session")
def udp_sim() -> Iterator[str]:
    """A `groundstation sim` process serving the fake over UDP; yields its URI.

    One process for the tests that take it, wherever they are (its start costs about 2 s:
    imports and numba's cache), stopped after the last of them: one vehicle for all, so a
    test that changes the vehicle's state puts it back (``sim.reboot``, as a power cycle)
    before it ends."""
    port = free_udp_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "groundstation", "sim", "--port", str(port), "--seed", "2"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    _UDP_SIM.append(proc)
    line = proc.stdout.readline() if proc.stdout else ""
    assert "udp://127.0.0.1" in line, (line, proc.stderr.read() if proc.stderr else "")
    time.sleep(0.1)
    try:
        yield f"udp://127.0.0.1:{port}"
    finally:
        _stop_udp_sim()


def fly_up_rpyt(scf: SyncCrazyflie, v: gsim.SimVehicle, height_m: float = 1.0) -> None:
    """Unlock and climb with raw thrust, then settle at about ``height_m`` (lockstep)."""
    cf = scf.cf
    for _ in range(3):  # the unlock, three times: a lossy link may drop one
        cf.commander.send_setpoint(0, 0, 0, 0)
    v.advance(0.01)
    hover = v.profile.hover_thrust_cmd
    for _ in range(1000):
        z = v.est.z
        vz = v.est.vz
        thrust = hover + 12000 * (height_m - z) - 8000 * vz
        cf.commander.send_setpoint(0, 0, 0, int(min(60000, max(20000, thrust))))
        v.advance(0.01)
        truth = v.truth()
        if abs(truth.z_m - height_m) < 0.02 and abs(truth.vz_mps) < 0.005 and v.now_s > 3.0:
            return


def set_param_sync(scf: SyncCrazyflie, name: str, value: float, timeout_s: float = 2.0) -> None:
    """cflib's ``set_value`` is queued on its param thread; wait for the vehicle's echo."""
    import threading

    group, param = name.split(".")
    done = threading.Event()

    def cb(_name: str, text: str) -> None:
        if float(text) == float(value):
            done.set()

    scf.cf.param.add_update_callback(group=group, name=param, cb=cb)
    scf.cf.param.set_value(name, value)
    assert done.wait(timeout_s), f"no echo for {name} = {value}"
    scf.cf.param.remove_update_callback(group=group, name=param, cb=cb)
