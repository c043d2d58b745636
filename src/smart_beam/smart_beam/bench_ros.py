"""Benchmark of the ROS 2 node suite: real time at 400 Hz, and lock-step throughput.

``python -m smart_beam.bench_ros [--duration 60] [--lockstep-duration 10]`` runs

1. the real-time closed loop (plant, controller, logger as processes) for ``--duration``
   seconds, with a bare Python loop sleeping to a 400 Hz schedule running beside it in a
   process of its own, so that the VM's own jitter is measured in the same run;
2. the lock-step closed loop for ``--lockstep-duration`` seconds of beam time, at the
   default plant step (0.5 ms) and at a plant step equal to the control period (2.5 ms,
   one tip sample per round trip), which shows what the round trip alone allows,

and prints a markdown table: achieved control rate, deadline misses, sensor-to-actuator
latency p50/p99 (measured by the plant: from publishing the sample of a control instant
to receiving the next command), drift of sim time against wall time, CPU per node
(psutil), the bare loop's period errors, and the lock-step throughput in beam-seconds per
wall-second.
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import sys
import time
from typing import Dict, Optional

RATE_HZ = 400.0


# ----------------------------------------------------------------------------- bare loop

def bare_loop(duration_s: float, rate_hz: float = RATE_HZ) -> dict:
    """Sleep to a fixed-rate schedule for ``duration_s``; return period-error statistics.

    The period error of a wake-up is ``|actual interval - nominal period|``; the loop
    keeps its absolute schedule (no accumulation) like a real-time loop should.
    """
    import numpy as np
    period = 1.0 / rate_hz
    t0 = time.monotonic()
    next_t = t0 + period
    stamps = []
    while True:
        now = time.monotonic()
        if now - t0 >= duration_s:
            break
        delay = next_t - now
        if delay > 0:
            time.sleep(delay)
        stamps.append(time.monotonic())
        next_t += period
        if next_t < time.monotonic() - period:  # fell behind by more than one period
            next_t = time.monotonic() + period
    d = np.diff(np.asarray(stamps))
    err = np.abs(d - period)
    return {'rate_hz': float(len(d) / (stamps[-1] - stamps[0])),
            'err_p50_ms': float(np.percentile(err, 50) * 1e3),
            'err_p99_ms': float(np.percentile(err, 99) * 1e3),
            'err_max_ms': float(err.max() * 1e3),
            'misses': int(np.sum(d > 1.5 * period))}


# ----------------------------------------------------------------------------- helpers

class DiagWatch:
    """A probe node that keeps the newest diagnostic values of each smart_beam node."""

    def __init__(self, domain_id: int) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        from .interfaces import diagnostics_qos
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = Node('bench_probe', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.latest: Dict[str, Dict[str, str]] = {}
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on, diagnostics_qos())

    def _on(self, msg) -> None:
        for st in msg.status:
            self.latest[st.name.split('/')[-1]] = {kv.key: kv.value for kv in st.values}

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)

    def get(self, node: str, key: str, default=None):
        return self.latest.get(node, {}).get(key, default)

    def close(self) -> None:
        import rclpy
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def _cpu_seconds(pid: int) -> float:
    import psutil
    t = psutil.Process(pid).cpu_times()
    return t.user + t.system


def run_suite(domain_id: int, out: pathlib.Path, mode: str, duration: float,
              bare: bool = False, plant_step: Optional[float] = None) -> dict:
    """Run plant, controller and logger for ``duration`` s of sim time; return the measures."""
    from .bringup import default_params_file
    from .recorder import read_csv, sim_wall_drift
    from .supervisor import Supervisor

    os.environ['FASTDDS_BUILTIN_TRANSPORTS'] = 'UDPv4'
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    watch = DiagWatch(domain_id)
    res: dict = {'mode': mode, 'duration_s': duration}
    bare_proc: Optional[subprocess.Popen] = None
    with Supervisor(domain_id, out / 'logs', str(default_params_file())) as sup:
        step = {} if plant_step is None else {'plant_step': plant_step}
        sup.start('logger', dict(step, output_dir=str(out)))
        sup.start('controller', {'mode': mode})
        plant = sup.start('plant', dict(step, mode=mode, duration=duration))
        while plant.running() and watch.get('plant', 'started') != 'True':
            watch.spin(0.02)
        if bare:
            bare_proc = subprocess.Popen(
                [sys.executable, '-m', 'smart_beam.bench_ros', '--bare-loop', str(duration)],
                stdout=subprocess.PIPE, text=True)
        pids = {n: p.pid for n, p in sup.procs.items()}
        cpu0 = {n: _cpu_seconds(pid) for n, pid in pids.items()}
        w0 = time.monotonic()
        while plant.running():
            watch.spin(0.2)
            if time.monotonic() - w0 > 5 * duration + 120:
                raise RuntimeError('the plant did not finish')
            try:
                cpu1 = {n: _cpu_seconds(pid) for n, pid in pids.items()}
                w1 = time.monotonic()
            except Exception:  # noqa: BLE001 - the plant exited between the checks
                pass
        watch.spin(1.5)  # the plant's final status and the controller's next one
        res['cpu_percent'] = {n: 100.0 * (cpu1[n] - cpu0[n]) / (w1 - w0) for n in pids}
        res['plant'] = dict(watch.latest.get('plant', {}))
        res['controller'] = dict(watch.latest.get('controller', {}))
        sup.stop_all(timeout=120.0)
    watch.close()
    if bare_proc is not None:
        res['bare_loop'] = json.loads(bare_proc.communicate(timeout=duration + 60)[0])
    summary = json.loads((out / 'summary.json').read_text())
    res['summary'] = summary
    if mode == 'realtime':
        tip = read_csv(out / 'log.csv')['tip_displacement']
        res['log_drift_s'], res['log_elapsed_s'] = sim_wall_drift(tip['t'], tip['wall'])
    return res


def _lockstep_row(ls: dict, label: str):
    rate = float(ls['plant']['sim_time_s']) / float(ls['plant']['wall_elapsed_s'])
    cpu = ls['cpu_percent']
    return (label, f'{rate:.2f} beam-s per wall-s',
            f"{ls['duration_s']:.0f} s of beam time in {float(ls['plant']['wall_elapsed_s']):.1f} s "
            f"(goal >= 10); round trip p50 {float(ls['plant']['latency_p50_ms']):.2f} ms, plant "
            f"work per period p50 {float(ls['plant']['work_p50_ms']):.2f} ms; CPU plant "
            f"{cpu['plant']:.0f} %, controller {cpu['controller']:.0f} %, logger "
            f"{cpu['logger']:.0f} %; gaps {ls['summary']['gaps']}")


def table(rt: dict, ls: dict, ls_coarse: Optional[dict] = None) -> str:
    """Format the results as a markdown table."""
    p, c, b = rt['plant'], rt['controller'], rt['bare_loop']
    wall = float(p['wall_elapsed_s'])
    updates = int(c['updates'])
    periods = int(round(rt['duration_s'] / 0.0025))
    cpu = rt['cpu_percent']
    rows = [
        ('real-time run', f"{rt['duration_s']:.0f} s at 400 Hz control, 2 kHz plant, "
                          'observer feedback, logger recording', ''),
        ('achieved control rate', f'{updates / wall:.1f} Hz', f'{updates} updates of {periods} '
                                                              'periods'),
        ('deadline misses (controller)', f"{c['deadline_misses']}",
         'control periods of sim time without an update'),
        ('periods without a fresh command (plant)', f"{p['missed_commands']}",
         f"{100.0 * int(p['missed_commands']) / periods:.2f} % of periods"),
        ('sensor-to-actuator latency p50 / p99 / max',
         f"{float(p['latency_p50_ms']):.2f} / {float(p['latency_p99_ms']):.2f} / "
         f"{float(p['latency_max_ms']):.1f} ms", f"{p['latency_samples']} samples"),
        ('bare Python 400 Hz loop: period error p50 / p99 / max',
         f"{b['err_p50_ms']:.3f} / {b['err_p99_ms']:.2f} / {b['err_max_ms']:.1f} ms",
         f"same run, {b['rate_hz']:.1f} Hz achieved, {b['misses']} late wake-ups > 1.5 periods"),
        ('sim time vs wall time', f"{float(p['sim_per_wall']):.5f} sim s per wall s",
         f"final drift {float(p['drift_s']) * 1e3:.2f} ms, max |drift| "
         f"{float(p['max_abs_drift_s']) * 1e3:.1f} ms (plant)"),
        ('drift from the log (receive-time envelope)', f"{rt['log_drift_s'] * 1e3:.2f} ms",
         f"over {rt['log_elapsed_s']:.1f} s"),
        ('plant ticks caught up (overruns)', f"{p['overruns']}",
         f"max lag {float(p['max_lag_s']) * 1e3:.1f} ms"),
        ('CPU per node (% of one core)', f"plant {cpu['plant']:.0f}, controller "
                                         f"{cpu['controller']:.0f}, logger {cpu['logger']:.0f}",
         '2-core VM'),
        ('logger gaps in the tip series', f"{rt['summary']['gaps']}",
         f"{rt['summary']['samples'].get('tip_displacement', 0)} samples"),
        ('tip peak 2.4-2.6 s (real time)', f"{rt['summary']['tip_peak_2p4_2p6_mm']:.3f} mm", ''),
        _lockstep_row(ls, 'lock-step throughput (plant step 0.5 ms, 5 tip samples per period)'),
    ]
    if ls_coarse is not None:
        rows.append(_lockstep_row(ls_coarse, 'lock-step throughput (plant step 2.5 ms, '
                                             '1 tip sample per period)'))
    lines = ['| quantity | value | note |', '| --- | --- | --- |']
    lines += [f'| {a} | {v} | {n} |' for a, v, n in rows]
    return '\n'.join(lines)


def main(argv=None) -> int:
    """Entry point of ``python -m smart_beam.bench_ros``."""
    ap = argparse.ArgumentParser(prog='python -m smart_beam.bench_ros', description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--duration', type=float, default=60.0, help='real-time run, s (default 60)')
    ap.add_argument('--lockstep-duration', type=float, default=10.0,
                    help='lock-step run, s of beam time (default 10)')
    ap.add_argument('--domain-id', type=int, default=None)
    ap.add_argument('--out', default='out/bench_ros', help='output directory')
    ap.add_argument('--json', action='store_true', help='also print the raw results as JSON')
    ap.add_argument('--bare-loop', type=float, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.bare_loop is not None:
        print(json.dumps(bare_loop(args.bare_loop)))
        return 0
    from .supervisor import allocate_domain_id
    out = pathlib.Path(args.out).resolve()
    with allocate_domain_id(args.domain_id) as lease:
        print(f'bench_ros: real time {args.duration} s, lock-step {args.lockstep_duration} s, '
              f'ROS domain {lease.domain_id}, output {out}', file=sys.stderr)
        rt = run_suite(lease.domain_id, out / 'realtime', 'realtime', args.duration, bare=True)
        ls = run_suite(lease.domain_id, out / 'lockstep', 'lockstep', args.lockstep_duration)
        ls2 = run_suite(lease.domain_id, out / 'lockstep_2p5ms', 'lockstep',
                        args.lockstep_duration, plant_step=0.0025)
    if args.json:
        print(json.dumps({'realtime': rt, 'lockstep': ls, 'lockstep_2p5ms': ls2}, indent=2,
                         default=str))
    print(table(rt, ls, ls2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
