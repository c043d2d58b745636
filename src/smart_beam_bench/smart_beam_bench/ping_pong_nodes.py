"""
The two nodes of the bare ping-pong of :mod:`smart_beam_bench.bench_ros`: ping and echo.

A module of its own so that ``bench_ros`` imports rclpy only where a ping-pong runs
(its bare-loop baseline is a process of that module and must stay bare).
"""
from __future__ import annotations

import time
from typing import List

from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from smart_beam.interfaces import data_qos
from smart_beam_core.constants import CONTROL_PERIOD_S
from std_msgs.msg import Float64

# Topics of their own (absolute, outside the nodes' namespace): the ping-pong runs on the
# benchmark's domain after the suite has stopped, and must not be mistaken for node traffic.
PING_TOPIC = '/smart_beam_bench/ping'
PONG_TOPIC = '/smart_beam_bench/pong'
#: Wall time after both endpoints are matched before the first ping (as the plant's
#: SETTLE_S: the reverse direction of the reliable handshake can lag by milliseconds).
PING_SETTLE_S = 0.3
#: A ping unanswered for this long is taken as lost and sent again (counted).
PING_RESEND_S = 1.0


class Echo(Node):
    """Answer every ping with a pong carrying the same number; a negative one ends it."""

    def __init__(self, context) -> None:
        super().__init__('bench_echo', context=context)
        qos = data_qos()  # the nodes' data QoS: RELIABLE, KEEP_LAST 1000, VOLATILE
        self.pub = self.create_publisher(Float64, PONG_TOPIC, qos)
        self.create_subscription(Float64, PING_TOPIC, self._on_ping, qos)
        self.wants_exit = False
        self.n = 0
        self.wall0 = self.cpu0 = None
        self.wall1 = self.cpu1 = None

    def _on_ping(self, msg) -> None:
        if msg.data < 0:
            self.wall1, self.cpu1 = time.perf_counter(), time.process_time()
            self.wants_exit = True
            return
        if self.wall0 is None:
            self.wall0, self.cpu0 = time.perf_counter(), time.process_time()
        self.n += 1
        self.pub.publish(Float64(data=msg.data))

    def result(self) -> dict:
        """Return the pings echoed and the CPU spent while echoing."""
        if self.wall0 is None or self.wall1 is None:
            return {'echoed': self.n, 'error': 'no complete exchange'}
        busy = self.wall1 - self.wall0
        return {'echoed': self.n, 'active_s': busy,
                'cpu_percent': 100.0 * (self.cpu1 - self.cpu0) / busy}


class Ping(Node):
    """
    Send a ping, send the next one from the callback of its pong: a lock-step loop.

    Parameters
    ----------
    context : rclpy.context.Context
        The context of :func:`smart_beam.runner.run_node`.
    duration_s : float
        Wall time of the measured round trips, s.
    warmup_s : float
        Wall time of round trips before them, not measured, s.
    start_timeout_s : float
        Wall time to wait for the echo to be matched, s; then the node exits with 1.

    """

    def __init__(self, context, duration_s: float, warmup_s: float,
                 start_timeout_s: float) -> None:
        super().__init__('bench_ping', context=context)
        qos = data_qos()
        self.pub = self.create_publisher(Float64, PING_TOPIC, qos)
        self.sub = self.create_subscription(Float64, PONG_TOPIC, self._on_pong, qos)
        # Start-up, loss recovery and the start timeout on a steady wall-clock timer,
        # so that the measured loop itself is nothing but the two callbacks.
        self.create_timer(0.05, self._on_timer, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.wants_exit = False
        self.exit_code = 0
        self.t_created = time.monotonic()
        self.settle_until = None
        self.started = False
        self.seq = 0
        self.sent_at = 0.0
        self.resent = 0
        self.warm_until = None
        self.meas0 = None       # (wall, cpu) at the start of the measured window
        self.meas1 = None
        self.rtt_s: List[float] = []
        self.duration_s, self.warmup_s = duration_s, warmup_s
        self.start_timeout_s = start_timeout_s

    def _send(self) -> None:
        self.seq += 1
        self.sent_at = time.perf_counter()
        self.pub.publish(Float64(data=float(self.seq)))

    def _on_timer(self) -> None:
        now = time.monotonic()
        if self.wants_exit:
            return
        if not self.started:
            matched = (self.pub.get_subscription_count() >= 1
                       and self.sub.get_publisher_count() >= 1)
            if matched and self.settle_until is None:
                self.settle_until = now + PING_SETTLE_S
            elif self.settle_until is not None and now >= self.settle_until:
                self.started = True
                self.warm_until = time.perf_counter() + self.warmup_s
                self._send()
            elif now - self.t_created > self.start_timeout_s:
                self.get_logger().error('the echo was not matched in time')
                self.exit_code = 1
                self.wants_exit = True
            return
        if time.perf_counter() - self.sent_at > PING_RESEND_S:
            self.resent += 1
            self.seq -= 1  # send the same number again
            self._send()

    def _on_pong(self, msg) -> None:
        if self.wants_exit or msg.data != float(self.seq):
            return  # a late answer to a ping that was sent again
        now = time.perf_counter()
        if self.meas0 is not None:
            self.rtt_s.append(now - self.sent_at)
            if now - self.meas0[0] >= self.duration_s:
                self.meas1 = (now, time.process_time())
                self.pub.publish(Float64(data=-1.0))  # ends the echo
                self.wants_exit = True
                return
        elif now >= self.warm_until:
            self.meas0 = (now, time.process_time())
        self._send()

    def drain(self, _executor) -> None:
        """Wait (2 s at most) until the echo has the stop message."""
        # The stop message must reach the echo before this participant goes away.
        self.pub.wait_for_all_acked(Duration(seconds=2.0))

    def result(self) -> dict:
        """Return the round trips, their rate and times, the resent pings and the CPU."""
        import numpy as np
        if self.meas1 is None:
            return {'error': 'no measurement (echo not matched?)'}
        wall = self.meas1[0] - self.meas0[0]
        rtt = np.asarray(self.rtt_s)
        rate = len(rtt) / wall
        return {'round_trips': len(rtt), 'wall_s': wall,
                'round_trips_per_s': rate,
                'ceiling_beam_s_per_wall_s': rate * CONTROL_PERIOD_S,
                'rtt_p50_ms': float(np.percentile(rtt, 50) * 1e3),
                'rtt_p99_ms': float(np.percentile(rtt, 99) * 1e3),
                'rtt_max_ms': float(rtt.max() * 1e3),
                'resent': self.resent,
                'cpu_percent': 100.0 * (self.meas1[1] - self.meas0[1]) / wall}
