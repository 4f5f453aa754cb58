"""The driver's UDP socket to the bench controller: feedback read as it arrives (no ROS).

A thread blocks on the socket and hands every datagram to a callback at once, so a feedback
sample does not wait for a timer tick before it is published. Commands are sent by the caller
whenever it has one. At most max_per_period datagrams are read per period: a flood then
waits in the socket buffer (the kernel drops what does not fit) instead of taking the CPU the
command path needs (a token bucket: the bound holds however late the thread runs).
"""

from __future__ import annotations

import select
import socket
import sys
import threading
import time
from collections.abc import Callable

__all__ = ['SWITCH_INTERVAL_S', 'UdpLink']

SWITCH_INTERVAL_S = 0.0002


class UdpLink:
    """A bound, non-blocking UDP socket with a receive thread."""

    def __init__(self, local: tuple[str, int], bench: tuple[str, int], period_s: float,
                 max_per_period: int, on_datagram: Callable[[bytes], None],
                 on_error: Callable[[OSError], None],
                 on_thread_start: Callable[[], None] = lambda: None):
        """Bind to local; on_datagram and on_error are called from the receive thread."""
        self.bench = bench
        self.period_s, self.max_per_period = period_s, max_per_period
        self.on_datagram, self.on_error, self.on_thread_start = on_datagram, on_error, \
            on_thread_start
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(local)
        self.sock.setblocking(False)
        self.sent_at = -float('inf')  # time.monotonic() of the latest datagram sent
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._receive, name='udp_receive', daemon=True)

    def start(self) -> None:
        """Start reading.

        The thread shares the interpreter lock with the executor: a datagram that arrives
        while a callback runs waits for the lock's switch interval (5 ms by default), so it
        is cut to SWITCH_INTERVAL_S for this process.
        """
        sys.setswitchinterval(min(sys.getswitchinterval(), SWITCH_INTERVAL_S))
        self._thread.start()

    def send(self, datagram: bytes) -> None:
        """Send one datagram to the bench (an OSError goes to on_error)."""
        self.sent_at = time.monotonic()
        try:
            self.sock.sendto(datagram, self.bench)
        except OSError as exc:
            self.on_error(exc)

    def close(self) -> None:
        """Stop the thread (within 0.1 s) and close the socket."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        self.sock.close()

    def _receive(self) -> None:
        self.on_thread_start()
        # A token bucket: at most max_per_period datagrams per period on average, and never
        # more than one period's worth at once, however late this thread was scheduled (a
        # per-batch limit let a thread that was late on a loaded machine read on unbounded).
        rate = self.max_per_period / self.period_s
        tokens, refilled = float(self.max_per_period), time.monotonic()
        while not self._stop.is_set():
            # the timeout only bounds how long close() waits
            readable, _, _ = select.select([self.sock], [], [], 0.1)
            if not readable:
                continue
            now = time.monotonic()
            tokens = min(float(self.max_per_period), tokens + (now - refilled) * rate)
            refilled = now
            if tokens < 1.0:
                time.sleep((1.0 - tokens) / rate)
                continue
            for _ in range(int(tokens)):
                try:
                    data = self.sock.recv(256)
                except BlockingIOError:
                    break
                except OSError as exc:  # e.g. ICMP port unreachable reported on the socket
                    self.on_error(exc)
                    break
                tokens -= 1.0
                self.on_datagram(data)
