"""The driver's UDP socket without ROS: delivery as datagrams arrive, sending, the read bound.

Real sockets on 127.0.0.1 only; every count and wait is bounded.
"""

import math
import socket
import sys
import threading
import time

import pytest

from mrfdct_ros.driver.udp_link import SWITCH_INTERVAL_S, UdpLink

PERIOD_S = 0.002


@pytest.fixture
def bench():
    """A plain socket standing in for the bench controller."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(('127.0.0.1', 0))
        sock.settimeout(2.0)
        yield sock


class Received:
    def __init__(self):
        self.datagrams, self.times, self.errors = [], [], []
        self.thread_started = threading.Event()
        self.lock = threading.Lock()

    def on_datagram(self, data):
        with self.lock:
            self.datagrams.append(data)
            self.times.append(time.monotonic())

    def wait_for(self, count, timeout_s=5.0):
        deadline = time.monotonic() + timeout_s
        while len(self.datagrams) < count and time.monotonic() < deadline:
            time.sleep(0.001)
        return len(self.datagrams) >= count


@pytest.fixture
def link(bench):
    received = Received()
    udp = UdpLink(('127.0.0.1', 0), bench.getsockname(), PERIOD_S, max_per_period=8,
                  on_datagram=received.on_datagram, on_error=received.errors.append,
                  on_thread_start=received.thread_started.set)
    udp.start()
    yield udp, received
    udp.close()


def test_datagrams_are_delivered_as_they_arrive_and_commands_reach_the_bench(bench, link):
    udp, received = link
    assert received.thread_started.wait(2.0)
    assert sys.getswitchinterval() <= SWITCH_INTERVAL_S
    # a daemon thread: a node that dies without close() still exits
    assert udp._thread.daemon and udp._thread.name == 'udp_receive'
    assert udp.sent_at == -math.inf  # nothing sent yet: the keep-alive is due at once
    local = udp.sock.getsockname()
    sent_at = []
    for k in range(5):
        sent_at.append(time.monotonic())
        bench.sendto(b'feedback %d' % k, local)
        assert received.wait_for(k + 1)
    assert received.datagrams == [b'feedback %d' % k for k in range(5)]
    # each one within a few ms of its sending, not on a timer's tick
    delays = [got - sent for got, sent in zip(received.times, sent_at, strict=True)]
    assert max(delays) < 0.05, delays
    before = time.monotonic()
    udp.send(b'command 1')
    assert before <= udp.sent_at <= time.monotonic()
    data, source = bench.recvfrom(256)
    assert data == b'command 1' and source == local
    assert received.errors == []
    # a quiet spell longer than the thread's 0.1 s select timeout: it still listens
    time.sleep(0.35)
    bench.sendto(b'after a pause', local)
    assert received.wait_for(6) and received.datagrams[-1] == b'after a pause'


def test_reading_is_bounded_to_max_per_period(bench, link):
    """2000 datagrams at once: read at most 8 per 2 ms period (4000/s), 8 at once."""
    udp, received = link
    assert received.thread_started.wait(2.0)
    udp.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
    local = udp.sock.getsockname()
    started = time.monotonic()
    for k in range(2000):
        bench.sendto(b'%06d' % k, local)
    assert received.wait_for(400, timeout_s=10.0)
    with received.lock:
        times = list(received.times)
    elapsed_s = times[-1] - started
    # a bucket of 8 at 4000/s: n datagrams need at least (n - 8) / 4000 s (no upper bound:
    # a loaded machine may run the thread late)
    assert elapsed_s >= (len(times) - 8) * PERIOD_S / 8 * 0.95, (len(times), elapsed_s)
    # and in no stretch more than the bucket (8) beyond the rate: 8 + 40 take 40 / 4000 s.
    # Less one period: these are the callback's times, not the limiter's, and a callback run
    # late shortens the stretch it starts (a loaded fresh-clone run: 9.47 ms against 9.5 with
    # 5 % off). A limit of twice the rate would give 5 ms.
    spans = [times[k + 48] - times[k] for k in range(len(times) - 48)]
    assert min(spans) >= 40 * PERIOD_S / 8 - PERIOD_S, min(spans)


def test_close_stops_the_thread_promptly(bench):
    """Also right after traffic: the reads never block once the socket is drained."""
    received = Received()
    udp = UdpLink(('127.0.0.1', 0), bench.getsockname(), PERIOD_S, 8, received.on_datagram,
                  received.errors.append)
    udp.start()
    for k in range(3):
        bench.sendto(b'%d' % k, udp.sock.getsockname())
    assert received.wait_for(3)
    started = time.monotonic()
    udp.close()
    # the thread polls its stop flag every 0.1 s; close() gives up on it after 2 s
    assert time.monotonic() - started < 1.0
    assert not udp._thread.is_alive()
    assert udp.sock.fileno() == -1


def test_a_send_error_goes_to_on_error_not_up(bench):
    received = Received()
    udp = UdpLink(('127.0.0.1', 0), ('127.0.0.1', 0), PERIOD_S, 8, received.on_datagram,
                  received.errors.append)  # port 0: sendto fails with an OSError
    try:
        udp.send(b'command')
        assert len(received.errors) == 1 and isinstance(received.errors[0], OSError)
    finally:
        udp.close()
