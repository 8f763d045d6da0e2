"""Link round trips: CRTP echo (port 15, channel 0) through the two ways in to the fake.

(a) ``sim://`` through the real cflib stack, real time (not lockstep): ``Crazyflie.send_packet``
    → ``SimDriver`` → ``SimVehicle.host_packet`` → downlink queue → cflib's receive thread → our
    port callback. One echo in flight at a time (ping-pong); p50/p99 of ~2000 round trips.
(b) UDP against ``UdpSimServer`` on 127.0.0.1 with a raw socket (no cflib): 28-byte payloads,
    pipelined with a bounded window (32 outstanding) for ~3 s, then unloaded (window 1) for
    ~1 s; round trips per second and p50/p99 RTT. Same client against a trivial Python UDP echo
    thread in this process as the baseline, and the ratio.

    The server paces its downlink (5000 datagrams/s after a burst of 16, so that a client's
    socket buffer is never outrun): the pipelined figure is capped there; the plain echo is not.
(c) cflib's own link test (sys_test ``test_link``: ``bandwidth()`` and ``latency()``, 1000
    echoes of 4 and of 28 bytes) through cflib's udp driver against a ``groundstation sim``
    process, as a user runs it: echoes lost, in order or not, packets/s (cflib's USB test asks
    > 1000 at 4 B and > 1500 at 28 B, none lost) and the ping-pong's min / median RTT.

Everything stays on loopback; every loop is bounded by a count or a deadline. The machine is
shared and noisy: figures are printed, never asserted.

    uv run python bench/link_echo.py [--round-trips 2000] [--udp-s 3] [--window 32]
                                     [--cflib-count 1000]
"""

from __future__ import annotations

import argparse
import logging
import socket
import struct
import subprocess
import sys
import threading
import time
from dataclasses import dataclass

import cflib.crtp
from cflib.crazyflie import Crazyflie
from cflib.crazyflie.syncCrazyflie import SyncCrazyflie
from cflib.crtp.crtpstack import CRTPPacket

import groundstation.sim
from groundstation.sim import registry
from groundstation.sim.config import parse_sim_uri
from groundstation.sim.udp_server import UdpSimServer

SIM_URI = "sim://echo"
PORT_LINK, ECHO_CHANNEL = 15, 0
ECHO_HEADER = 0xF0  # port 15, channel 0
# cflib's own Latency tracker listens on port 15 ch 0 too and unpacks every echo as '<Bd'
# (tag byte, double): keep our sim:// payload in that shape with a non-zero tag so it is ignored.
CFLIB_PING_SHAPE = struct.Struct("<Bd")
OUR_TAG = 0xB5
UDP_PAYLOAD = 28
UDP_STAMP = struct.Struct("<IQ")  # sequence, send time (perf_counter_ns); padded to 28 bytes
HOST = "127.0.0.1"


def pct(values: list[float], q: float) -> float:
    """Nearest-rank percentile, q in 0..100."""
    if not values:
        return float("nan")
    s = sorted(values)
    k = max(0, min(len(s) - 1, round(q / 100.0 * (len(s) - 1))))
    return s[k]


# -- (a) sim:// through cflib ------------------------------------------------------------------
@dataclass
class EchoResult:
    rtts_us: list[float]
    timeouts: int
    wall_s: float


def sim_echo(
    round_trips: int, warmup: int = 50, timeout_s: float = 1.0
) -> tuple[EchoResult, float]:
    """(result, connect seconds) for ping-pong echoes through cflib over sim://."""
    groundstation.sim.register()
    # no TOC cache on purpose (connect includes the download); silence cflib's warning about it
    logging.getLogger("cflib.crazyflie.toccache").setLevel(logging.ERROR)
    pending: dict[int, int] = {}
    arrived: dict[int, int] = {}
    event = threading.Event()

    def on_link(pk: CRTPPacket) -> None:
        t = time.perf_counter_ns()
        if pk.channel != ECHO_CHANNEL or len(pk.data) != CFLIB_PING_SHAPE.size:
            return
        tag, seq = CFLIB_PING_SHAPE.unpack(bytes(pk.data))
        if tag != OUR_TAG:
            return  # cflib's own latency ping
        arrived[int(seq)] = t
        event.set()

    t_connect = time.perf_counter()
    cf = Crazyflie(rw_cache=None)
    rtts: list[float] = []
    timeouts = 0
    try:
        with SyncCrazyflie(SIM_URI, cf=cf) as scf:
            connect_s = time.perf_counter() - t_connect
            scf.cf.add_port_callback(PORT_LINK, on_link)
            t0 = time.perf_counter()
            for i in range(warmup + round_trips):
                pk = CRTPPacket()
                pk.set_header(PORT_LINK, ECHO_CHANNEL)
                pk.data = CFLIB_PING_SHAPE.pack(OUR_TAG, float(i))
                event.clear()
                pending[i] = time.perf_counter_ns()
                scf.cf.send_packet(pk)
                if not event.wait(timeout_s):
                    timeouts += 1
                    continue
                t_arr = arrived.pop(i, None)
                if t_arr is not None and i >= warmup:
                    rtts.append((t_arr - pending[i]) / 1000.0)
            wall = time.perf_counter() - t0
            scf.cf.remove_port_callback(PORT_LINK, on_link)
    finally:
        registry.remove(SIM_URI)
    return EchoResult(rtts, timeouts, wall), connect_s


# -- (b) UDP, raw socket ------------------------------------------------------------------------
@dataclass
class UdpResult:
    sent: int
    received: int
    lost: int
    elapsed_s: float
    rtts_us: list[float]

    @property
    def rate(self) -> float:
        return self.received / self.elapsed_s if self.elapsed_s > 0 else 0.0


def udp_echo_client(
    addr: tuple[str, int], duration_s: float, window: int, reply_timeout_s: float = 0.5
) -> UdpResult:
    """Keep up to ``window`` echo datagrams in flight for ``duration_s``; then drain."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((HOST, 0))
    sock.settimeout(reply_timeout_s)
    pad = bytes(UDP_PAYLOAD - UDP_STAMP.size)
    rtts: list[float] = []
    outstanding: set[int] = set()
    seq = sent = received = lost = 0
    t_start = time.perf_counter()
    deadline = t_start + duration_s
    hard_stop = deadline + 5.0
    t_last = t_start
    try:
        while True:
            now = time.perf_counter()
            if now >= hard_stop:
                lost += len(outstanding)
                break
            if now < deadline:
                while len(outstanding) < window:
                    payload = UDP_STAMP.pack(seq, time.perf_counter_ns()) + pad
                    sock.sendto(bytes([ECHO_HEADER]) + payload, addr)
                    outstanding.add(seq)
                    seq += 1
                    sent += 1
            elif not outstanding:
                break
            try:
                data = sock.recv(64)
            except TimeoutError:
                lost += len(outstanding)  # give up on these; the window refills
                outstanding.clear()
                continue
            t_ns = time.perf_counter_ns()
            if len(data) != 1 + UDP_PAYLOAD or data[0] >> 4 != PORT_LINK or data[0] & 3:
                continue  # not an echo (console text etc.)
            rseq, t_sent = UDP_STAMP.unpack_from(data, 1)
            if rseq not in outstanding:
                continue  # late reply to one given up on
            outstanding.discard(rseq)
            received += 1
            rtts.append((t_ns - t_sent) / 1000.0)
            t_last = time.perf_counter()
    finally:
        sock.close()
    return UdpResult(sent, received, lost, t_last - t_start, rtts)


class PlainEchoServer:
    """The baseline: a trivial Python UDP echo thread (recvfrom → sendto)."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((HOST, 0))
        self.sock.settimeout(0.2)
        self.address = self.sock.getsockname()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="plain-echo", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.sock.close()

    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                data, addr = self.sock.recvfrom(1024)
            except TimeoutError:
                continue
            except OSError:
                return
            self.sock.sendto(data, addr)


def udp_runs(duration_s: float, window: int) -> dict[str, dict[str, UdpResult]]:
    results: dict[str, dict[str, UdpResult]] = {}
    unloaded_s = max(0.5, duration_s / 3)
    _, cfg = parse_sim_uri("sim://x")  # real time, speed 1
    srv = UdpSimServer(cfg, HOST, 0)
    srv.start()
    try:
        addr = srv.address
        udp_echo_client(addr, 0.2, window)  # warm-up
        results["UdpSimServer"] = {
            "pipelined": udp_echo_client(addr, duration_s, window),
            "unloaded": udp_echo_client(addr, unloaded_s, 1),
        }
        overflow = srv.vehicle.downlink.dropped_overflow if srv.vehicle.downlink else 0
        ignored = srv.vehicle.counters.ignored
        overruns = srv.vehicle.realtime_overruns
        session_line = (
            f"  UdpSimServer: {srv.sessions} sessions, {srv.flushed} queued packets flushed, "
            f"inbox peak {srv.inbox_peak}, kernel buffers rcv {srv.buffers.rcvbuf} / "
            f"snd {srv.buffers.sndbuf} bytes"
        )
    finally:
        srv.stop()
    plain = PlainEchoServer()
    plain.start()
    try:
        udp_echo_client(plain.address, 0.2, window)  # warm-up
        results["plain echo thread"] = {
            "pipelined": udp_echo_client(plain.address, duration_s, window),
            "unloaded": udp_echo_client(plain.address, unloaded_s, 1),
        }
    finally:
        plain.stop()
    print(
        f"  UdpSimServer counters: downlink overflow drops {overflow}, ignored {ignored}, "
        f"real-time overruns {overruns}"
    )
    print(session_line)
    return results


# -- (c) cflib's link test over udp:// against `groundstation sim` ---------------------------
@dataclass
class CflibLinkResult:
    size: int
    sent: int
    received: int
    in_order: bool
    rate: float
    """Packets per second as cflib's ``bandwidth()`` computes it (first send to last reply)."""
    rtt_min_ms: float
    rtt_p50_ms: float
    ping_lost: int


def _echo_packet(i: int, size: int) -> CRTPPacket:
    pk = CRTPPacket()
    pk.set_header(PORT_LINK, ECHO_CHANNEL)
    pk.data = struct.pack("<" + "I" * (size // 4), *[i] * (size // 4))  # cflib's build_data
    return pk


def _next_echo(link, deadline: float) -> int | None:
    while (left := deadline - time.monotonic()) > 0:
        pk = link.receive_packet(min(left, 0.5))
        if pk is not None and pk.port == PORT_LINK and pk.channel == ECHO_CHANNEL:
            return struct.unpack_from("<I", bytes(pk.data))[0]
    return None


def _close_in_background(link) -> None:
    # cflib's close joins a receive thread that wakes only at its 1 s socket timeout
    threading.Thread(target=link.close, daemon=True).start()


def cflib_link_test(uri: str, size: int, count: int, timeout_s: float = 10.0) -> CflibLinkResult:
    """cflib's ``bandwidth()`` then ``latency()`` on one URI, bounded by deadlines."""
    link = cflib.crtp.get_link_driver(uri)
    t0 = time.perf_counter()
    for i in range(count):
        link.send_packet(_echo_packet(i, size))
    got: list[int] = []
    deadline = time.monotonic() + timeout_s
    while len(got) < count and (seq := _next_echo(link, deadline)) is not None:
        got.append(seq)
    rate = len(got) / (time.perf_counter() - t0)
    _close_in_background(link)
    link = cflib.crtp.get_link_driver(uri)
    rtts: list[float] = []
    lost = 0
    for i in range(count):
        t = time.perf_counter()
        link.send_packet(_echo_packet(i, size))
        if _next_echo(link, time.monotonic() + 1.0) != i:
            lost += 1
            continue
        rtts.append((time.perf_counter() - t) * 1000.0)
    _close_in_background(link)
    return CflibLinkResult(size, count, len(got), got == list(range(len(got))), rate,
                           min(rtts, default=float("nan")), pct(rtts, 50), lost)


def start_sim_process(timeout_s: float = 60.0) -> tuple[subprocess.Popen[str], str]:
    """A ``groundstation sim`` process on a free port; (process, its URI)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind((HOST, 0))
    port = s.getsockname()[1]
    s.close()
    proc = subprocess.Popen([sys.executable, "-m", "groundstation", "sim", "--port", str(port)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    line = proc.stdout.readline()
    if "udp://" not in line:
        proc.kill()
        raise RuntimeError(f"groundstation sim did not start: {line!r}")
    return proc, f"udp://{HOST}:{port}"


def cflib_runs(count: int) -> tuple[list[CflibLinkResult], str]:
    """(results for 4 and 28 bytes, the server's closing line)."""
    cflib.crtp.init_drivers()
    proc, uri = start_sim_process()
    try:
        results = [cflib_link_test(uri, size, count) for size in (4, 28)]
    finally:
        proc.terminate()
        out, _ = proc.communicate(timeout=10)
    return results, out.strip().splitlines()[-1] if out.strip() else ""


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--round-trips", type=int, default=2000, help="sim:// ping-pong echoes")
    ap.add_argument("--udp-s", type=float, default=3.0, help="seconds of pipelined UDP echo")
    ap.add_argument("--window", type=int, default=32, help="UDP echoes in flight")
    ap.add_argument("--cflib-count", type=int, default=1000,
                    help="echoes per size in cflib's link test (c); 0 skips it")
    args = ap.parse_args(argv)

    print(f"== link_echo (a): {SIM_URI} echo through cflib, real time, ping-pong ==")
    res, connect_s = sim_echo(max(1, args.round_trips))
    r = res.rtts_us
    print(f"  connect (SyncCrazyflie, TOC + params, no cache): {connect_s * 1000:8.1f} ms")
    print(
        f"  {len(r)} round trips in {res.wall_s:.2f} s ({res.timeouts} timeouts): "
        f"p50 {pct(r, 50):7.1f} us  p99 {pct(r, 99):7.1f} us  "
        f"min {min(r, default=float('nan')):6.1f} us  max {max(r, default=float('nan')):8.1f} us"
    )

    print()
    print(
        f"== link_echo (b): UDP echo, raw socket, {UDP_PAYLOAD}-byte payload, "
        f"window {args.window} for {args.udp_s:g} s, then window 1 =="
    )
    results = udp_runs(args.udp_s, max(1, args.window))
    for name, runs in results.items():
        for mode, u in runs.items():
            print(
                f"  {name:<18} {mode:<9}: {u.rate:9.0f} round trips/s  "
                f"p50 {pct(u.rtts_us, 50):8.1f} us  p99 {pct(u.rtts_us, 99):8.1f} us  "
                f"(sent {u.sent}, received {u.received}, lost {u.lost})"
            )
    sim, plain = results["UdpSimServer"], results["plain echo thread"]
    for mode in ("pipelined", "unloaded"):
        s, p = sim[mode], plain[mode]
        ratio_rate = s.rate / p.rate if p.rate else float("nan")
        ratio_p50 = pct(s.rtts_us, 50) / pct(p.rtts_us, 50)
        print(
            f"  ratio sim / plain, {mode:<9}: throughput {ratio_rate:6.1%}, "
            f"p50 RTT {ratio_p50:5.1f}x"
        )

    if args.cflib_count <= 0:
        return
    print()
    print(
        f"== link_echo (c): cflib's link test (sys_test bandwidth() and latency()), "
        f"{args.cflib_count} echoes, udp:// to a `groundstation sim` process =="
    )
    cres, closing = cflib_runs(args.cflib_count)
    for c in cres:
        print(
            f"  {c.size:2d} B burst: {c.received}/{c.sent} back, "
            f"{'in order' if c.in_order else 'OUT OF ORDER'}, {c.rate:7.0f} packets/s  |  "
            f"ping-pong: min {c.rtt_min_ms:.3f} ms, p50 {c.rtt_p50_ms:.3f} ms, "
            f"{c.ping_lost} lost"
        )
    print(f"  server: {closing}")


if __name__ == "__main__":
    main()
