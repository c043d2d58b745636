"""Diagnostics helpers: rate meters, a latency histogram and the 1 Hz publisher.

Every node publishes one ``diagnostic_msgs/DiagnosticStatus`` named
``smart_beam/<node>`` on ``/diagnostics`` about once per wall-clock second, with its
achieved rates and counters as key/value pairs (numbers as strings, units in the keys).
"""
from __future__ import annotations

import bisect
import math
import time
from typing import Callable, Dict, Tuple

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType

from .interfaces import DIAGNOSTICS, diagnostics_qos

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR
HARDWARE_ID = 'smart_beam'


class RateMeter:
    """Count events and report the achieved rate over the last report interval (wall clock)."""

    def __init__(self) -> None:
        self.total = 0
        self._window = 0
        self._t0 = time.monotonic()
        self.rate_hz = 0.0

    def tick(self, n: int = 1) -> None:
        """Record ``n`` events."""
        self.total += n
        self._window += n

    def roll(self) -> float:
        """Close the current window; return and remember its rate in Hz."""
        now = time.monotonic()
        dt = now - self._t0
        self.rate_hz = self._window / dt if dt > 0 else 0.0
        self._window = 0
        self._t0 = now
        return self.rate_hz


class LatencyHistogram:
    """Fixed-bin histogram of durations (s), so cumulative percentiles cost O(1) memory.

    Bins are 20 us wide up to 20 ms, then geometric (5 % wide) up to 10 s.
    """

    def __init__(self) -> None:
        edges = [i * 20e-6 for i in range(1001)]
        while edges[-1] < 10.0:
            edges.append(edges[-1] * 1.05)
        self._edges = edges
        self._counts = [0] * (len(edges) + 1)
        self.count = 0
        self.max_s = 0.0

    def add(self, seconds: float) -> None:
        """Record one duration in seconds."""
        self._counts[bisect.bisect_right(self._edges, seconds)] += 1
        self.count += 1
        if seconds > self.max_s:
            self.max_s = seconds

    def percentile(self, q: float) -> float:
        """Return the ``q``-th percentile (0-100) in seconds (upper bin edge), NaN if empty."""
        if self.count == 0:
            return math.nan
        rank = q / 100.0 * self.count
        seen = 0
        for i, c in enumerate(self._counts):
            seen += c
            if seen >= rank and c:
                return self._edges[min(i, len(self._edges) - 1)]
        return self.max_s


def fmt(value) -> str:
    """Format a diagnostic value: floats with 6 significant digits, others with str()."""
    if isinstance(value, float):
        return f'{value:.6g}'
    return str(value)


def status_values(status: DiagnosticStatus) -> Dict[str, str]:
    """Return a status' key/value pairs as a dict (for tests and the benchmark)."""
    return {kv.key: kv.value for kv in status.values}


class DiagnosticsPublisher:
    """Publish a node's status on ``/diagnostics`` about once per wall second.

    Parameters
    ----------
    node : rclpy.node.Node
        The node; its (sim) clock stamps the array.
    collect : callable
        ``collect() -> (level, message, values)``; ``level`` is one of :data:`OK`,
        :data:`WARN`, :data:`ERROR` (bytes, as in the message); ``values`` is a dict of key to number
        or string. Called from the timer and by :meth:`publish_now`.
    period_s : float
        Wall-clock period in s. A steady clock drives it so that diagnostics also flow
        before the first ``/clock`` message and when sim time stops.
    """

    def __init__(self, node, collect: Callable[[], Tuple[bytes, str, Dict[str, object]]],
                 period_s: float = 1.0) -> None:
        self._node = node
        self._collect = collect
        self._pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS, diagnostics_qos())
        self._name = f'{HARDWARE_ID}/{node.get_name()}'
        self.timer = node.create_timer(period_s, self.publish_now,
                                       clock=Clock(clock_type=ClockType.STEADY_TIME))

    def publish_now(self) -> None:
        """Collect and publish one status now."""
        level, message, values = self._collect()
        status = DiagnosticStatus(level=level, name=self._name, message=message,
                                  hardware_id=HARDWARE_ID,
                                  values=[KeyValue(key=k, value=fmt(v)) for k, v in values.items()])
        array = DiagnosticArray(status=[status])
        array.header.stamp = self._node.get_clock().now().to_msg()
        self._pub.publish(array)
