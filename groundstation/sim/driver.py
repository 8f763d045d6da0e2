"""The ``sim://`` cflib link driver: real cflib, in-process simulated Crazyflie.

cflib instantiates drivers itself, with no arguments (docs/fake-crazyflie.md, the cflib
driver), so the driver finds its vehicle through the registry. ``send_packet`` is called by
several cflib threads while they hold cflib's non-reentrant send lock, so it never calls back
into cflib; replies go to a queue that cflib's receive thread reads.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from cflib.crtp.crtpdriver import CRTPDriver
from cflib.crtp.crtpstack import CRTPPacket
from cflib.crtp.exceptions import WrongUriType

from groundstation.sim import registry
from groundstation.sim.downlink import Downlink
from groundstation.sim.vehicle import SimVehicle

SCHEME = "sim://"
BLACKOUT_LINK_ERROR_S = 1.0
"""A dead link for this long is reported as cflib's radio driver would: 'Too many packets lost'."""


class SimDriver(CRTPDriver):
    def __init__(self) -> None:
        super().__init__()
        self.needs_resending = False
        self.uri = ""
        self.vehicle: SimVehicle | None = None
        self._downlink: Downlink | None = None
        self._stats_cb: Callable[[dict[str, Any]], None] | None = None
        self._error_cb: Callable[[str], None] | None = None
        self._error_sent = False

    def connect(
        self,
        uri: str,
        radio_link_statistics_callback: Callable[[dict[str, Any]], None] | None,
        link_error_callback: Callable[[str], None] | None,
    ) -> None:
        if not uri.startswith(SCHEME):
            raise WrongUriType("Not a sim:// URI")
        self.uri = uri
        self.vehicle = registry.vehicle_for_uri(uri)
        self._downlink = self.vehicle.attach_link()
        self._stats_cb = radio_link_statistics_callback
        self._error_cb = link_error_callback
        self.vehicle.start_realtime()

    def send_packet(self, pk: CRTPPacket) -> None:
        if self.vehicle is None:
            return
        self.vehicle.host_packet(pk.header, bytes(pk.data))

    def receive_packet(self, wait: float = 0) -> CRTPPacket | None:
        dl = self._downlink
        if dl is None:
            return None
        self._side_channel()
        timeout = None if wait < 0 else wait
        item = dl.get(timeout)
        if item is None:
            return None
        hdr, data = item
        return CRTPPacket(hdr, data)

    def _side_channel(self) -> None:
        """Link statistics and link loss, delivered on cflib's own receive thread."""
        v = self.vehicle
        if v is None:
            return
        stats = v.pending_link_stats
        if stats is not None and self._stats_cb is not None:
            v.pending_link_stats = None
            self._stats_cb(stats)
        f = v.faults
        now_s = v.now_ms / 1000.0  # v.now_s
        if (
            not self._error_sent
            and self._error_cb is not None
            and now_s < f.blackout_until_s
            and f.blackout_until_s - now_s > 0
            and v.now_ms - v._last_uplink_ms > BLACKOUT_LINK_ERROR_S * 1000
        ):
            self._error_sent = True
            self._error_cb("Too many packets lost")

    def get_status(self) -> str:
        return "simulated Crazyflie (in-process)"

    def get_name(self) -> str:
        return "sim"

    def scan_interface(self, address: Any = None) -> list[list[str]]:
        return [["sim://0", "simulated Crazyflie 2.1"]]

    def enum(self) -> list[list[str]]:
        return self.scan_interface()

    def get_help(self) -> str:
        return "sim://[ID][?profile=cf21|paper&seed=N&speed=1|lockstep&wall_x=M&loss=P...]"

    def close(self) -> None:
        v, dl = self.vehicle, self._downlink
        self._downlink = None
        if v is not None and dl is not None:
            v.detach_link(dl)
            if v.downlink is None:
                v.stop_realtime()
