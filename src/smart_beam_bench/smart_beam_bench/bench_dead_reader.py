"""
Benchmark: what a dead reader costs a RELIABLE writer, with Fast DDS's lease and with ours.

``python -m smart_beam_bench.bench_dead_reader [--window 5] [--windows 5] [--json]``

A writer like the plant's (std_msgs/Float64, RELIABLE, KEEP_LAST 50000, published on a
4 kHz schedule: the plant's sensor and tip rate) and one reader in another process. After
``--window`` s the reader is stopped with SIGSTOP (to the writer it is then a node killed
without goodbye: no acknowledgements, no lease announcements) and the writer goes on for
``--windows`` more windows. It prints the writer's CPU time per publish in each window,
first with the suite's Fast DDS profile (``fastdds_loopback_udp.xml``, lease 3 s) and then
with the same profile without its lease settings (Fast DDS's default lease, 20 s), and
the ratio of each window to the live-reader window of the same run.
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import re
import signal
import subprocess
import sys
import tempfile
import time
from typing import Dict, List

from smart_beam.interfaces import data_qos, PLANT_PUBLISH_DEPTH as PUBLISH_DEPTH
from smart_beam.supervisor import allocate_domain_id, FASTDDS_PROFILE, ros_env

MODULE = 'smart_beam_bench.bench_dead_reader'
TOPIC = '/smart_beam_bench/dead_reader'
RATE_HZ = 4000.0


def _reader() -> None:
    """Subscribe and spin until killed (the process the benchmark stops)."""
    import rclpy
    from std_msgs.msg import Float64
    rclpy.init()
    node = rclpy.create_node('bench_dead_reader_sub')
    node.create_subscription(Float64, TOPIC, lambda _msg: None, data_qos(10))
    rclpy.spin(node)


def _cpu_per_publish_us(node, pub, seconds: float) -> float:
    """Publish on a RATE_HZ schedule for ``seconds``; return the CPU time per publish, us."""
    import rclpy
    from std_msgs.msg import Float64
    msg = Float64(data=1.0)
    n = 0
    cpu0 = time.process_time()
    start = time.monotonic()
    while time.monotonic() - start < seconds:
        pub.publish(msg)
        n += 1
        if n % 200 == 0:
            rclpy.spin_once(node, timeout_sec=0.0)
        delay = start + n / RATE_HZ - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    return (time.process_time() - cpu0) / n * 1e6


def _writer(window_s: float, windows: int) -> Dict[str, object]:
    """Run the writer side in this process (its env names the profile); return the figures."""
    import rclpy
    from std_msgs.msg import Float64
    reader = subprocess.Popen([sys.executable, '-m', MODULE, '--role', 'reader'],
                              env=dict(os.environ))
    try:
        rclpy.init()
        node = rclpy.create_node('bench_dead_reader_pub')
        pub = node.create_publisher(Float64, TOPIC, data_qos(PUBLISH_DEPTH))
        end = time.monotonic() + 30.0
        while pub.get_subscription_count() < 1 and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.1)
        if pub.get_subscription_count() < 1:
            raise RuntimeError('the reader was not matched within 30 s')
        time.sleep(1.0)
        live = _cpu_per_publish_us(node, pub, window_s)
        reader.send_signal(signal.SIGSTOP)
        stopped: List[float] = []
        for _ in range(windows):
            stopped.append(_cpu_per_publish_us(node, pub, window_s))
        return {'live_us': live, 'stopped_us': stopped}
    finally:
        reader.kill()
        reader.wait()
        rclpy.try_shutdown()


def _profile_without_lease(directory: pathlib.Path) -> pathlib.Path:
    """Write the suite's profile minus its lease settings; return the file."""
    text = FASTDDS_PROFILE.read_text()
    stripped = re.sub(r'\s*<discovery_config>.*?</discovery_config>', '', text, flags=re.S)
    path = directory / 'fastdds_loopback_udp_default_lease.xml'
    path.write_text(stripped)
    return path


def run(window_s: float, windows: int) -> Dict[str, Dict[str, object]]:
    """Measure both profiles, each writer in a fresh process; return their figures."""
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        profiles = {'lease 3 s (suite profile)': FASTDDS_PROFILE,
                    'lease 20 s (Fast DDS default)': _profile_without_lease(pathlib.Path(tmp))}
        for label, profile in profiles.items():
            lease = allocate_domain_id(lo=20, hi=101)
            try:
                env = ros_env(lease.domain_id)
                env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(profile)
                env['FASTDDS_DEFAULT_PROFILES_FILE'] = str(profile)
                out = subprocess.run(
                    [sys.executable, '-m', MODULE, '--role', 'writer', '--window',
                     str(window_s), '--windows', str(windows), '--json'],
                    env=env, capture_output=True, text=True, timeout=120 + window_s * windows)
            finally:
                lease.release()
            if out.returncode != 0:
                raise RuntimeError(f'{label}: writer failed\n{out.stderr[-2000:]}')
            results[label] = json.loads(out.stdout.strip().splitlines()[-1])
    return results


def table(results: Dict[str, Dict[str, object]], window_s: float) -> str:
    """Markdown table of :func:`run`'s figures."""
    n = len(next(iter(results.values()))['stopped_us'])
    head = ['profile', 'reader live'] + [
        f'stopped {i * window_s:.0f}-{(i + 1) * window_s:.0f} s' for i in range(n)]
    lines = ['| ' + ' | '.join(head) + ' |', '|' + ' --- |' * len(head)]
    for label, r in results.items():
        live = r['live_us']
        cells = [f'{live:.1f} us'] + [f'{v:.1f} us ({v / live:.1f}x)' for v in r['stopped_us']]
        lines.append(f'| {label} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def main(argv=None) -> int:
    """Entry point of ``python -m smart_beam_bench.bench_dead_reader``."""
    ap = argparse.ArgumentParser(prog='python -m smart_beam_bench.bench_dead_reader',
                                 description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--window', type=float, default=5.0, help='length of each window, s')
    ap.add_argument('--windows', type=int, default=5, help='windows after the reader stops')
    ap.add_argument('--json', action='store_true', help='print the figures as JSON')
    ap.add_argument('--role', choices=('bench', 'writer', 'reader'), default='bench',
                    help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.role == 'reader':
        _reader()
        return 0
    if args.role == 'writer':
        print(json.dumps(_writer(args.window, args.windows)))
        return 0
    print(f'bench_dead_reader: {RATE_HZ:.0f} Hz Float64, RELIABLE, depth {PUBLISH_DEPTH}; '
          f'reader SIGSTOPped after {args.window} s', file=sys.stderr)
    results = run(args.window, args.windows)
    print(json.dumps(results, indent=2) if args.json else table(results, args.window))
    return 0


if __name__ == '__main__':
    sys.exit(main())
