"""``groundstation sim``: the fake Crazyflie served over UDP, one CRTP packet per datagram,
as cflib's ``udp://`` driver (and CrazySim) expect (docs/fake-crazyflie.md, UDP).

Lossless at the link layer, as USB and the Crazyradio are (they have flow control, acks and
retries; UDP has none): only the fake's simulated stream faults drop a packet.

- **Up**: the socket's kernel buffer is sized for bursts (:mod:`.udp_socket`), and a reader
  thread does nothing but drain every pending datagram into an in-process inbox, so the
  kernel buffer never fills while the vehicle is busy with its ticks. A second thread hands
  the inbox to the vehicle in arrival order.
- **Back-pressure**: while more than :data:`HIGH_WATER` packets wait to go down, the inbox
  is not handed on (the requests wait in it, their replies are not produced yet), so the
  downlink queue never reaches its overflow bound and no reply is dropped.
- **Down**: one thread sends the downlink queue in order (echo replies come back in the
  order sent), paced by a token bucket (:class:`.udp_socket.Pacer`: bursts of 16, then
  5000 datagrams/s) so that the client's socket buffer, which cflib leaves at the system
  default, is never outrun; a full socket buffer of our own is waited on, never dropped.
- **Sessions**: one client at a time. A datagram from a new address, or the connect
  handshake of cflib's older udp driver (``FF 01 01 01``), starts a new session: the vehicle
  gets a new downlink and whatever was still queued for the old client is flushed, so a new
  client never receives an old one's queued packets (its replies, echoes, console text).
  The vehicle keeps its state, as a real drone does: a restarted ground station takes over
  from a silent one, and log blocks the old client started keep streaming until the new one
  resets them (cflib does on connect). The old client's datagrams read before the new
  one's are still handed to the vehicle, in order. cflib's scan probe (a lone ``FF``) is
  answered at once without touching the session.
"""

from __future__ import annotations

import collections
import contextlib
import threading
import time
from dataclasses import dataclass

from groundstation.sim.config import SimConfig
from groundstation.sim.downlink import Downlink
from groundstation.sim.udp_socket import (
    DOWNLINK_BURST,
    DOWNLINK_RATE_HZ,
    Pacer,
    drain,
    open_socket,
    wait_readable,
    wait_writable,
)
from groundstation.sim.vehicle import SimVehicle

NULL_PACKET = 0xFF
PROBE = b"\xff"
"""cflib's scan probe: answered with a null packet."""
CONNECT = b"\xff\x01\x01\x01"
DISCONNECT = b"\xff\x01\x02\x02"
"""The connect and disconnect datagrams of cflib's udp driver before 0.1.31 (and CrazySim)."""
MAX_CRTP_DATAGRAM = 31
HIGH_WATER = 512
"""Downlink packets queued above which the server stops handing requests to the vehicle."""
DRAIN_LIMIT = 256
"""Datagrams read per drain before the inbox is handed on."""
POLL_S = 0.2
"""How often idle threads look at the stop flag."""
BACKOFF_S = 0.0005


@dataclass(eq=False)
class ClientSession:
    """One client's hold on the link: its address and the vehicle's downlink for it."""

    addr: tuple[str, int]
    downlink: Downlink


class UdpSimServer:
    """The fake over UDP on (host, port); ``downlink_rate_hz`` and ``downlink_burst`` pace
    what it sends (:class:`.udp_socket.Pacer`)."""

    def __init__(self, config: SimConfig, host: str = "127.0.0.1", port: int = 19850,
                 downlink_rate_hz: float = DOWNLINK_RATE_HZ,
                 downlink_burst: int = DOWNLINK_BURST) -> None:
        self.sock, self.buffers = open_socket(host, port)
        try:
            self.vehicle = SimVehicle(config, vehicle_id=f"udp:{port}")
        except BaseException:
            self.sock.close()
            raise
        self.address = self.sock.getsockname()
        self._session: ClientSession | None = None
        self._latest_sender: tuple[str, int] | None = None
        """Address of the latest datagram read (scan probes aside), maybe not handled yet."""
        self._inbox: collections.deque[tuple[bytes, tuple[str, int]]] = collections.deque()
        self._inbox_cond = threading.Condition()
        self._stop = threading.Event()
        self._has_session = threading.Event()
        self._threads: list[threading.Thread] = []
        self.pacer = Pacer(downlink_rate_hz, downlink_burst)
        """Paces the downlink so that a client's socket buffer is not outrun."""
        self.datagrams_in = 0
        self.datagrams_out = 0
        self.sessions = 0
        """Sessions started (new clients and connect handshakes)."""
        self.flushed = 0
        """Packets queued for a client that was replaced before they went out."""
        self.send_errors = 0
        """Datagrams the kernel refused to send (an unreachable address)."""
        self.inbox_peak = 0
        """Most datagrams read but not yet handed to the vehicle, at any one time."""

    # -- life cycle ------------------------------------------------------------------------
    def start(self) -> None:
        self.vehicle.start_realtime()
        for target, name in ((self._read_loop, "udp-read"), (self._host_loop, "udp-host"),
                             (self._send_loop, "udp-send")):
            t = threading.Thread(target=target, name=name, daemon=True)
            t.start()
            self._threads.append(t)

    def serve_forever(self) -> None:
        try:  # a Ctrl-C while the threads start still stops them
            self.start()
            while not self._stop.wait(0.5):
                pass
        finally:
            self.stop()

    def stop(self) -> None:
        self._stop.set()
        with self._inbox_cond:
            self._inbox_cond.notify_all()
        session = self._session
        if session is not None:
            session.downlink.close()
        for t in self._threads:
            t.join(timeout=2.0)
        self.vehicle.stop_realtime()
        with contextlib.suppress(OSError):
            self.sock.close()

    @property
    def client(self) -> tuple[str, int] | None:
        """The address that holds the link, if any."""
        session = self._session
        return session.addr if session is not None else None

    # -- up: socket -> inbox -> vehicle ----------------------------------------------------
    def _read_loop(self) -> None:
        sock, inbox, cond = self.sock, self._inbox, self._inbox_cond
        while not self._stop.is_set():
            if not wait_readable(sock, POLL_S):
                continue
            batch = drain(sock, DRAIN_LIMIT)
            if not batch:
                continue
            self.datagrams_in += len(batch)
            for datagram, addr in reversed(batch):
                if datagram != PROBE:
                    self._latest_sender = addr
                    break
            with cond:
                inbox.extend(batch)
                self.inbox_peak = max(self.inbox_peak, len(inbox))
                cond.notify()

    def _host_loop(self) -> None:
        inbox, cond = self._inbox, self._inbox_cond
        while not self._stop.is_set():
            with cond:
                while not inbox and not self._stop.is_set():
                    cond.wait(POLL_S)
                batch = list(inbox)
                inbox.clear()
            for datagram, addr in batch:
                if self._stop.is_set():
                    return
                self._handle(datagram, addr)

    def _handle(self, datagram: bytes, addr: tuple[str, int]) -> None:
        v = self.vehicle
        if not datagram or len(datagram) > MAX_CRTP_DATAGRAM:
            v.counters.ignored += 1
            return
        if datagram == PROBE:
            self._send(bytes([NULL_PACKET]), addr)
            return
        session = self._session
        if datagram == CONNECT:
            self._new_session(addr)
            return
        if datagram == DISCONNECT:
            if session is not None and session.addr == addr:
                self._end_session(session)
            return
        if session is None or session.addr != addr:
            session = self._new_session(addr)
        self._hold_while_backed_up(session)
        v.host_packet(datagram[0], datagram[1:])

    def _hold_while_backed_up(self, session: ClientSession) -> None:
        """Wait while the session's downlink is above :data:`HIGH_WATER`, unless another
        client has already sent (this one's replies will be flushed: no point waiting)."""
        dl = session.downlink
        while (len(dl) > HIGH_WATER and self._latest_sender == session.addr
               and not dl.closed and not self._stop.is_set()):
            time.sleep(BACKOFF_S)

    # -- sessions --------------------------------------------------------------------------
    def _new_session(self, addr: tuple[str, int]) -> ClientSession:
        old = self._session
        session = ClientSession(addr, self.vehicle.attach_link())  # closes the old downlink
        self._session = session
        self._has_session.set()
        self.sessions += 1
        if old is not None:
            self.flushed += len(old.downlink)
            old.downlink.clear()
        return session

    def _end_session(self, session: ClientSession) -> None:
        self._session = None
        self._has_session.clear()
        self.vehicle.detach_link(session.downlink)
        self.flushed += len(session.downlink)
        session.downlink.clear()

    # -- down: vehicle -> socket -----------------------------------------------------------
    def _send_loop(self) -> None:
        pacer = self.pacer
        while not self._stop.is_set():
            session = self._session
            if session is None:
                self._has_session.wait(POLL_S)
                continue
            item = session.downlink.get(POLL_S)
            if item is None:
                continue
            if session is not self._session:  # replaced meanwhile: the rest is flushed
                self.flushed += 1
                continue
            hdr, data = item
            pacer.wait()
            self._send(bytes([hdr]) + data, session.addr)

    def _send(self, datagram: bytes, addr: tuple[str, int]) -> None:
        """Send one datagram; a full socket buffer is waited on, not dropped."""
        while True:
            try:
                self.sock.sendto(datagram, addr)
            except (BlockingIOError, InterruptedError):
                if self._stop.is_set():
                    return
                wait_writable(self.sock, POLL_S)
                continue
            except OSError:
                self.send_errors += 1  # unreachable; the next datagram names the client
                return
            self.datagrams_out += 1
            return
