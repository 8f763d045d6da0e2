"""``groundstation sim``: the fake Crazyflie served over UDP, one CRTP packet per datagram,
as cflib's ``udp://`` driver (and CrazySim) expect (docs/fake-crazyflie.md, UDP).

It serves one client at a time. The vehicle answers the sender of the latest datagram, so a
new client (a restarted ground station, or cflib's scan probe from another port) takes over
from one that went silent, and the vehicle keeps its state, as a real drone does.
"""

from __future__ import annotations

import contextlib
import socket
import threading

from groundstation.sim.config import SimConfig
from groundstation.sim.vehicle import SimVehicle

NULL_PACKET = 0xFF


class UdpSimServer:
    def __init__(self, config: SimConfig, host: str = "127.0.0.1", port: int = 19850) -> None:
        self.vehicle = SimVehicle(config, vehicle_id=f"udp:{port}")
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, port))
        self.sock.settimeout(0.2)
        self.address = self.sock.getsockname()
        self._client: tuple[str, int] | None = None
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._downlink = self.vehicle.attach_link()
        self.datagrams_in = 0
        self.datagrams_out = 0

    def start(self) -> None:
        self.vehicle.start_realtime()
        for target, name in ((self._rx_loop, "udp-rx"), (self._tx_loop, "udp-tx")):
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
        self._downlink.close()
        for t in self._threads:
            t.join(timeout=2.0)
        self.vehicle.stop_realtime()
        with contextlib.suppress(OSError):
            self.sock.close()

    def _rx_loop(self) -> None:
        while not self._stop.is_set():
            try:
                datagram, addr = self.sock.recvfrom(1024)
            except TimeoutError:
                continue
            except OSError:
                if self._stop.is_set():
                    return
                continue
            self.datagrams_in += 1
            if not datagram:
                self.vehicle.counters.ignored += 1
                continue
            if addr != self._client:
                self._client = addr  # latest sender owns the link
            hdr = datagram[0]
            if hdr == NULL_PACKET and len(datagram) == 1:
                self._send(bytes([NULL_PACKET]), addr)  # cflib's scan probe
                continue
            if len(datagram) > 31:
                self.vehicle.counters.ignored += 1
                continue
            self.vehicle.host_packet(hdr, datagram[1:])

    def _tx_loop(self) -> None:
        dl = self._downlink
        while not self._stop.is_set():
            item = dl.get(0.2)
            if item is None:
                continue
            client = self._client
            if client is None:
                continue
            hdr, data = item
            self._send(bytes([hdr]) + data, client)

    def _send(self, datagram: bytes, addr: tuple[str, int]) -> None:
        try:
            self.sock.sendto(datagram, addr)
            self.datagrams_out += 1
        except OSError:
            pass  # the client went away; the next datagram names the new one
