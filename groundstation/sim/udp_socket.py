"""The UDP server's socket: bound, non-blocking, with kernel buffers sized for bursts.

A burst is what cflib's link test sends: 1000 CRTP packets back to back, one datagram each.
The kernel charges a small datagram far more than its payload (its buffer's true size, about
1 KB on loopback), so the default 208 KiB receive buffer holds only about 250 of them; the
rest are dropped before the server ever sees them. :func:`open_socket` asks for
:data:`BUFFER_BYTES` each way and reports what the kernel granted (capped by
``net.core.rmem_max`` / ``wmem_max``, and reported doubled by Linux for its bookkeeping).
"""

from __future__ import annotations

import contextlib
import select
import socket
import time
from dataclasses import dataclass

BUFFER_BYTES = 4 * 1024 * 1024
"""Requested SO_RCVBUF and SO_SNDBUF, bytes: some 4000 small datagrams each way."""
MAX_DATAGRAM = 2048
"""Receive size: any datagram longer than a CRTP packet is read whole and then ignored."""


@dataclass(frozen=True)
class SocketBuffers:
    """What the kernel granted, bytes, as ``getsockopt`` reads it back."""

    rcvbuf: int
    sndbuf: int
    forced: bool
    """True if the process's privilege raised a buffer past the sysctl cap (SO_*BUFFORCE)."""


def _size(sock: socket.socket, opt: int, force_opt: int | None, want: int) -> tuple[int, bool]:
    with contextlib.suppress(OSError):
        sock.setsockopt(socket.SOL_SOCKET, opt, want)
    got = sock.getsockopt(socket.SOL_SOCKET, opt)
    if got >= want or force_opt is None:
        return got, False
    try:  # privileged (CAP_NET_ADMIN): past net.core.[rw]mem_max
        sock.setsockopt(socket.SOL_SOCKET, force_opt, want)
    except OSError:
        return got, False
    return sock.getsockopt(socket.SOL_SOCKET, opt), True


def open_socket(host: str, port: int, want: int = BUFFER_BYTES) -> tuple[socket.socket,
                                                                         SocketBuffers]:
    """A non-blocking UDP socket bound to (host, port), buffers sized; raises OSError if the
    address cannot be bound."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        rcv, f1 = _size(sock, socket.SO_RCVBUF, getattr(socket, "SO_RCVBUFFORCE", None), want)
        snd, f2 = _size(sock, socket.SO_SNDBUF, getattr(socket, "SO_SNDBUFFORCE", None), want)
        sock.bind((host, port))
        sock.setblocking(False)
    except OSError:
        sock.close()
        raise
    return sock, SocketBuffers(rcv, snd, f1 or f2)


def _wait(sock: socket.socket, writable: bool, timeout_s: float) -> bool:
    """True once ``sock`` is readable (or writable); poll, not select (no 1024-fd limit)."""
    try:
        if hasattr(select, "poll"):
            p = select.poll()
            p.register(sock, select.POLLOUT if writable else select.POLLIN)
            return bool(p.poll(timeout_s * 1000.0))
        r, w, _ = select.select([] if writable else [sock], [sock] if writable else [], [],
                                timeout_s)
        return bool(w if writable else r)
    except (OSError, ValueError):  # closed under us: let the caller look at its stop flag
        time.sleep(timeout_s)
        return False


def wait_readable(sock: socket.socket, timeout_s: float) -> bool:
    return _wait(sock, False, timeout_s)


def wait_writable(sock: socket.socket, timeout_s: float) -> bool:
    return _wait(sock, True, timeout_s)


def drain(sock: socket.socket, limit: int) -> list[tuple[bytes, tuple[str, int]]]:
    """Every datagram pending on the socket now, up to ``limit``, without blocking."""
    out: list[tuple[bytes, tuple[str, int]]] = []
    recv = sock.recvfrom
    try:
        while len(out) < limit:
            out.append(recv(MAX_DATAGRAM))
    except (BlockingIOError, InterruptedError):
        pass
    except OSError:  # closed, or an ICMP error reported on the socket: end of this drain
        pass
    return out


DOWNLINK_RATE_HZ = 5000.0
"""Datagrams per second the server sends at most, sustained: over three times what cflib's
USB link test asks (1500/s), a sixth of the rate at which a cflib client in another process
on a loaded 2-core box began to lose echoes (32 000/s)."""
DOWNLINK_BURST = 16
"""Datagrams the server may send back to back before the rate applies. cflib's udp driver
leaves its socket's buffer at the system default (Linux: 208 KiB, about 250 small
datagrams), so its reader may stall (250 - 16) / 5000 ≈ 47 ms (a loaded machine's
scheduling) before its kernel drops one."""


class Pacer:
    """A token bucket: :meth:`wait` returns when one more datagram may go out.

    UDP has no flow control and cflib's udp driver no acks, so the sender must not outrun
    the receiver: the client's kernel silently drops what its socket buffer cannot hold.
    """

    def __init__(self, rate_hz: float = DOWNLINK_RATE_HZ, burst: int = DOWNLINK_BURST) -> None:
        if not rate_hz > 0 or burst < 1:
            raise ValueError(f"downlink pacing needs a rate > 0 and a burst >= 1, got "
                             f"{rate_hz}/s and {burst}")
        self.rate_hz = rate_hz
        self.burst = float(burst)
        self._tokens = float(burst)
        self._t = time.perf_counter()

    def wait(self) -> None:
        now = time.perf_counter()
        self._tokens = min(self.burst, self._tokens + (now - self._t) * self.rate_hz)
        self._t = now
        if self._tokens < 1.0:
            time.sleep((1.0 - self._tokens) / self.rate_hz)
            now = time.perf_counter()
            self._tokens = min(self.burst, self._tokens + (now - self._t) * self.rate_hz)
            self._t = now
        self._tokens -= 1.0
