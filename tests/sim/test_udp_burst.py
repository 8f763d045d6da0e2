"""The fake's UDP link is lossless at the link layer, as USB and the radio are: cflib's own
link test (sys_test ``test_link``: 1000 echoes on port 15 back to back, 4 and 28 bytes, every
one back and in order) passes over ``udp://``, request/reply bursts are all answered in order,
and a new client never receives an old client's queued packets.

Real cflib (its udp driver, ``cflib.crtp.get_link_driver``) against the in-process
``UdpSimServer``: the same sockets and threads as ``groundstation sim`` (the subprocess costs
seconds to start on a loaded machine), and a harsher test, since the client's receive thread
shares this process's GIL with the server's four threads. Rates are printed and asserted only
loosely (a shared 2-core CI machine); losses and order are asserted exactly.
"""

from __future__ import annotations

import socket
import struct
import threading
import time
from collections.abc import Iterator

import cflib.crtp
import pytest
from cflib.crtp.crtpstack import CRTPPacket, CRTPPort

from groundstation.sim.config import parse_sim_uri
from groundstation.sim.udp_server import CONNECT, DISCONNECT, UdpSimServer

COUNT = 1000
ECHO, PARAM_READ = (CRTPPort.LINKCTRL, 0), (CRTPPort.PARAM, 1)
DEADLINE_S = 20.0
"""Bound on any one burst's replies: a lost packet fails the test, never hangs it."""
MIN_RATE_HZ = 300.0
"""Loose floor for CI; the figures seen are printed (cflib's USB test asks 1000 and 1500)."""
TAG_A, TAG_B = 0xA0000000, 0xB0000000


@pytest.fixture(scope="module")
def server() -> Iterator[UdpSimServer]:
    cflib.crtp.init_drivers()
    srv = UdpSimServer(parse_sim_uri("sim://burst?seed=5")[1], "127.0.0.1", 0)
    srv.start()
    yield srv
    srv.stop()


def _uri(srv: UdpSimServer) -> str:
    return f"udp://127.0.0.1:{srv.address[1]}"


def _close(link) -> None:
    """cflib's close joins its receive thread, which wakes only at its 1 s socket timeout;
    close in the background so that a test does not wait for it."""
    threading.Thread(target=link.close, daemon=True).start()


def _packet(port_ch: tuple[int, int], data: bytes) -> CRTPPacket:
    pk = CRTPPacket()
    pk.set_header(*port_ch)
    pk.data = data
    return pk


def _echo_data(i: int, size: int, tag: int = 0) -> bytes:
    """cflib's ``build_data``: the index as <I, repeated to fill ``size`` bytes."""
    return struct.pack("<" + "I" * (size // 4), *[tag + i] * (size // 4))


def _replies(link, port_ch: tuple[int, int], n: int) -> list[bytes]:
    """The payloads of the next ``n`` packets on (port, channel); others are skipped."""
    out: list[bytes] = []
    deadline = time.monotonic() + DEADLINE_S
    while len(out) < n:
        left = deadline - time.monotonic()
        if left <= 0:
            break
        pk = link.receive_packet(min(left, 1.0))
        if pk is not None and (pk.port, pk.channel) == port_ch:
            out.append(bytes(pk.data))
    return out


@pytest.mark.parametrize("size", [4, 28])
def test_echo_bandwidth_burst_all_back_in_order(server, size):
    """cflib's ``bandwidth()``: 1000 echoes sent back to back, then all read back."""
    link = cflib.crtp.get_link_driver(_uri(server))
    try:
        sent = [_echo_data(i, size) for i in range(COUNT)]
        t0 = time.perf_counter()
        for data in sent:
            link.send_packet(_packet(ECHO, data))
        got = _replies(link, ECHO, COUNT)
        rate = len(got) / (time.perf_counter() - t0)
    finally:
        _close(link)
    print(f"echo burst {size} B: {len(got)}/{COUNT} back, {rate:.0f} packets/s")
    assert len(got) == COUNT, f"{COUNT - len(got)} of {COUNT} echoes lost"
    assert got == sent  # every one, in order, intact
    assert rate > MIN_RATE_HZ


@pytest.mark.parametrize("size", [4, 28])
def test_echo_latency_ping_pong_in_order(server, size):
    """cflib's ``latency()``: 1000 echoes one at a time, each the one just sent."""
    link = cflib.crtp.get_link_driver(_uri(server))
    rtts: list[float] = []
    try:
        for i in range(COUNT):
            data = _echo_data(i, size)
            t = time.perf_counter()
            link.send_packet(_packet(ECHO, data))
            got = _replies(link, ECHO, 1)
            rtts.append(time.perf_counter() - t)
            assert got == [data], f"echo {i}: {got}"
    finally:
        _close(link)
    rtts.sort()
    print(f"echo ping-pong {size} B: min {rtts[0] * 1e3:.3f} ms, "
          f"median {rtts[COUNT // 2] * 1e3:.3f} ms, {COUNT / sum(rtts):.0f} round trips/s")


def test_param_read_burst_answered_in_order(server):
    """Request/reply traffic: 1000 param reads back to back, every reply in order."""
    n_params = len(server.vehicle.params.toc.params)
    ids = [i % n_params for i in range(COUNT)]
    link = cflib.crtp.get_link_driver(_uri(server))
    try:
        for i in ids:
            link.send_packet(_packet(PARAM_READ, struct.pack("<H", i)))
        got = _replies(link, PARAM_READ, COUNT)
    finally:
        _close(link)
    assert len(got) == COUNT, f"{COUNT - len(got)} of {COUNT} param replies lost"
    assert [struct.unpack_from("<H", g)[0] for g in got] == ids
    assert all(g[2] == 0 for g in got)  # status: ok


def test_a_new_client_never_receives_the_old_ones_queued_packets(server):
    """Client A leaves 3000 echoes queued (the server paces them out over ~0.6 s); client B
    connects at once from a new port and receives exactly its own 1000, in order."""
    flushed0, sessions0 = server.flushed, server.sessions
    a = cflib.crtp.get_link_driver(_uri(server))
    for i in range(3 * COUNT):
        a.send_packet(_packet(ECHO, _echo_data(i, 4, TAG_A)))
    _close(a)
    b = cflib.crtp.get_link_driver(_uri(server))
    try:
        sent = [_echo_data(i, 4, TAG_B) for i in range(COUNT)]
        for data in sent:
            b.send_packet(_packet(ECHO, data))
        got = _replies(b, ECHO, COUNT)
        time.sleep(0.05)
        extra = _replies_now(b)
    finally:
        _close(b)
    stale = [g for g in got + extra if struct.unpack_from("<I", g)[0] & 0xF0000000 == TAG_A]
    assert not stale, f"client B received {len(stale)} of client A's echoes"
    assert got == sent
    assert server.sessions >= sessions0 + 2
    assert server.flushed > flushed0  # A's echoes were still queued: the takeover flushed them


def _replies_now(link) -> list[bytes]:
    out = []
    while (pk := link.receive_packet(0)) is not None:
        if (pk.port, pk.channel) == ECHO:
            out.append(bytes(pk.data))
    return out


def test_the_connect_handshake_starts_a_new_session_on_the_same_address(server):
    """cflib's older udp driver (and CrazySim's clients) send FF 01 01 01 on connect: a client
    reusing its address after a restart gets nothing queued before it; FF 01 02 02 on close
    ends its session."""
    flushed0 = server.flushed
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    s.connect(server.address)
    s.settimeout(2.0)
    try:
        for i in range(2 * COUNT):
            s.send(bytes([0xF0]) + struct.pack("<I", TAG_A + i))
        s.send(CONNECT)
        for i in range(10):
            s.send(bytes([0xF0]) + struct.pack("<I", TAG_B + i))
        tags: list[int] = []
        while len(tags) < 10 or tags[-1] != TAG_B + 9:
            d = s.recv(64)
            if d[0] == 0xF0:
                tags.append(struct.unpack_from("<I", d, 1)[0])
        assert server.client == s.getsockname()
        probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        probe.settimeout(2.0)
        probe.sendto(b"\xff", server.address)  # cflib's scan from another port ...
        assert probe.recv(8) == b"\xff"
        probe.close()
        assert server.client == s.getsockname()  # ... is answered and takes nothing over
        s.send(DISCONNECT)  # ... and FF 01 02 02 on close: the link is free
        deadline = time.monotonic() + 2.0
        while server.client is not None and time.monotonic() < deadline:
            time.sleep(0.01)
        assert server.client is None
    finally:
        s.close()
    first_b = next(k for k, t in enumerate(tags) if t & 0xF0000000 == TAG_B)
    assert tags[first_b:] == [TAG_B + i for i in range(10)]  # after the handshake: only B's
    assert tags[:first_b] == [TAG_A + i for i in range(first_b)]  # before it: A's, in order
    assert first_b < 2 * COUNT and server.flushed > flushed0
