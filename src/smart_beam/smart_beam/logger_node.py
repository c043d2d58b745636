"""Logger node: records a run to CSV and to a rosbag2-style MCAP bag, then summarises it.

Subscribes ``tip_displacement``, ``sensor_voltage``, ``actuator_voltage`` and
``sliding_variable`` (relative to the namespace). Files, in ``output_dir``:

``log.csv``
    every message, see :mod:`smart_beam.recorder`;
``bag/``
    the same messages as a rosbag2 directory (``bag_0.mcap`` and ``metadata.yaml``);
``summary.json``
    written at the end: :func:`smart_beam_core.experiment.summarize` of the logged data
    (tip peak over 2.4-2.6 s, settling time to 0.2 mm, rms voltage over 4-5 s, saturation
    fraction) plus the gap count and the message counts;
``tip.png``, ``voltage.png``, ``sliding.png``
    figures of the logged series.

Both files are flushed every ``flush_period`` wall seconds; on SIGINT or SIGTERM the node
first takes every message still queued, then closes both files (the MCAP footer, the final
``metadata.yaml``) and writes the summary. Sim time going back (a restarted plant) closes
the current segment and starts ``segment_<n>/`` beside it, so that runs are never mixed
(voltage messages of the new run taken before its first tip sample still go to the old
segment: a few at most, at the end of it).

A logger that was killed (SIGKILL, power loss) cannot close its files. The CSV then holds
every row up to the last flush; the bag lacks its MCAP footer. The next logger started on
the same ``output_dir`` finds that run (no ``summary.json`` or a bag not marked closed),
moves it to ``interrupted_<n>/``, rewrites its bag into a readable one
(:func:`smart_beam.recorder.recover_bag`), summarises it, and reports it under
``previous_run_interrupted`` in its own summary. A previous run that ended cleanly is
replaced (its extra segments too).
"""
from __future__ import annotations

import json
import math
import pathlib
import shutil
import sys
import time
from typing import Optional

from geometry_msgs.msg import PointStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64

from . import diagnostics as diag
from .interfaces import (ACTUATOR_VOLTAGE, LOGGER_NODE, NAMESPACE, SENSOR_VOLTAGE, SLIDING_VARIABLE,
                         TIP_DISPLACEMENT, data_qos, seconds_from_stamp)
from .params import (ParamSpec, declare_all, existing_file_or_empty, in_range,
                     install_runtime_validation, one_of, resolve_config_path)
from .recorder import (BagWriter, CsvLog, GapCounter, bag_is_closed, read_csv, recover_bag,
                       wall_time)
from .runner import StartupError, run_node

PARAMS = [
    ParamSpec('output_dir', 'out/ros_log', 'directory for log.csv, bag/, summary.json and the '
              'figures; created if missing', lambda v: None if v else 'must not be empty'),
    ParamSpec('flush_period', 0.5, 'wall time between flushes of the CSV and the bag, s '
              '(at most this much is lost if the logger is killed)', in_range(0.01, 1.0),
              read_only=False),
    ParamSpec('plant_step', 0.0005, 'expected sim time between tip samples, s; a longer step '
              'than 1.5 times this counts as a gap', in_range(1e-6, 0.1)),
    ParamSpec('controller_config', '', 'controller file of smart_beam_core, for the voltage '
              'limit (V) used by the saturation fraction and the control period (s) that '
              'stamps the commands; "" = config/controller.yaml',
              existing_file_or_empty),
    ParamSpec('drain_timeout', 5.0, 'on SIGINT/SIGTERM, the longest wall time spent taking '
              'the messages still queued before closing, s (draining also ends after '
              '0.3 s without a message)', in_range(0.0, 600.0)),
    ParamSpec('bag_split_duration', 60.0, 'sim time per bag file, s: the bag is split into '
              'bag_0.mcap, bag_1.mcap, ... (bounds the MCAP index the writer keeps in '
              'memory); 0 = one file', in_range(0.0, 86400.0)),
    ParamSpec('mode', 'realtime', "the plant's pacing, realtime or lockstep: how commands "
              'and s (unstamped Float64) are stamped with sim time', one_of('realtime', 'lockstep')),
    ParamSpec('write_figures', True, 'write tip.png, voltage.png and sliding.png at the end, bool'),
]

# Deep queues: the logger may be descheduled for seconds on this VM (or lag behind a
# lock-step run); the reader cache holds the backlog instead of dropping it.
LOG_DEPTH = 200_000
# Draining stops after this much wall time without a message.
DRAIN_IDLE_S = 0.3
# Stamps from float seconds may fall a few ns short of a control instant.
STAMP_TOLERANCE_NS = 1000
# Sim time by which a command's count-based stamp may trail the latest tip before it is
# taken for the first of a restarted controller (which takes seconds to start), s; the
# logger's lag between topics stays well below it in realtime.
RESTART_LAG_S = 0.5


class Segment:
    """The files of one run (one plant start): CSV, bag and gap counter."""

    def __init__(self, directory: pathlib.Path, topics, plant_step_s: float,
                 bag_split_s: float = 0.0) -> None:
        self.dir = directory
        self.dir.mkdir(parents=True, exist_ok=True)
        self.csv = CsvLog(self.dir / 'log.csv')
        self.bag = BagWriter(self.dir / 'bag', split_duration_s=bag_split_s)
        for topic, msg_type in topics:
            self.bag.add_topic(topic, msg_type)
        self.gaps = GapCounter(plant_step_s)
        self.counts = {t: 0 for t, _ in topics}
        self.first_tip_ns = None  # sim ns: 0 when the logger saw the run start
        self.next_ns = {}         # per Float64 topic: stamp of its next message, sim ns
        self.closed = False

    def flush(self) -> None:
        self.csv.flush()
        self.bag.flush()

    def close(self) -> None:
        if not self.closed:
            self.csv.close()
            self.bag.close()
            self.closed = True


class LoggerNode(Node):
    """Recorder of a smart-beam run (see the module docstring)."""

    def __init__(self, context=None, cli_args=None) -> None:
        # /smart_beam unless remapped (-r __ns:=...), also under a bare `ros2 run`.
        super().__init__(LOGGER_NODE, namespace=NAMESPACE, context=context, cli_args=cli_args)
        from smart_beam_core.config import load_controller_config

        p = declare_all(self, PARAMS)
        self.p = p
        ctrl_cfg = load_controller_config(resolve_config_path(p['controller_config'],
                                                              'controller.yaml'))
        self.voltage_limit = float(ctrl_cfg.voltage_limit)
        self.period_ns = int(round(ctrl_cfg.period * 1e9))
        self.lockstep = p['mode'] == 'lockstep'
        self.plant_step_ns = int(round(p['plant_step'] * 1e9))
        self.out = pathlib.Path(p['output_dir']).expanduser()
        try:
            self.out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise StartupError(f"parameter 'output_dir' = {str(self.out)!r}: {exc.strerror}")
        self.previous_interrupted = preserve_interrupted_run(self.out, self.voltage_limit)
        if self.previous_interrupted is not None:
            self.get_logger().warn(
                'the previous run in this directory was not closed (its logger was killed): '
                f"moved to {self.previous_interrupted['directory']}, "
                f"{self.previous_interrupted['csv_rows']} CSV rows and "
                f"{self.previous_interrupted['bag_messages']} bag messages recovered")
        install_runtime_validation(self, PARAMS, self._on_params)

        qos = data_qos(LOG_DEPTH)
        self.sub_tip = self.create_subscription(PointStamped, TIP_DISPLACEMENT, self._on_tip, qos)
        self.sub_y = self.create_subscription(Float64, SENSOR_VOLTAGE, self._on_float(SENSOR_VOLTAGE), qos)
        self.sub_u = self.create_subscription(Float64, ACTUATOR_VOLTAGE, self._on_float(ACTUATOR_VOLTAGE), qos)
        self.sub_s = self.create_subscription(Float64, SLIDING_VARIABLE, self._on_float(SLIDING_VARIABLE), qos)
        self.topic_of = {TIP_DISPLACEMENT: self.sub_tip.topic_name,
                         SENSOR_VOLTAGE: self.sub_y.topic_name,
                         ACTUATOR_VOLTAGE: self.sub_u.topic_name,
                         SLIDING_VARIABLE: self.sub_s.topic_name}
        self.topics = [(self.sub_tip.topic_name, 'geometry_msgs/msg/PointStamped')] + [
            (self.topic_of[k], 'std_msgs/msg/Float64')
            for k in (SENSOR_VOLTAGE, ACTUATOR_VOLTAGE, SLIDING_VARIABLE)]
        self.segment_index = 0
        self.seg = Segment(self.out, self.topics, p['plant_step'], p['bag_split_duration'])
        self.segments = []
        self.last_tip_ns = None  # stamp of the latest tip sample, sim ns
        self.messages = diag.RateMeter()
        self.flushes = 0
        self.last_msg_wall = time.monotonic()
        self.closed = False
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.flush_timer = self.create_timer(p['flush_period'], self._flush, clock=steady)
        self.diag = diag.DiagnosticsPublisher(self, self._collect)
        self.get_logger().info(f'logging to {self.out}')

    def _on_params(self, changed) -> None:
        if 'flush_period' in changed:
            self.flush_timer.timer_period_ns = int(changed['flush_period'] * 1e9)
            self.flush_timer.reset()

    # ------------------------------------------------------------------ recording
    def _record(self, key: str, t_s: float, t_ns: int, value: float, msg) -> None:
        seg = self.seg
        seg.csv.write(t_s, wall_time(), key, value)
        seg.bag.write(self.topic_of[key], serialize_message(msg), t_ns)
        seg.counts[self.topic_of[key]] += 1
        self.messages.tick()
        self.last_msg_wall = time.monotonic()

    def _on_tip(self, msg: PointStamped) -> None:
        t_s = seconds_from_stamp(msg.header.stamp)
        if self.seg.gaps.add(t_s):
            self._new_segment()
            self.seg.gaps.add(t_s)
        t_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        self.last_tip_ns = t_ns
        if self.seg.first_tip_ns is None:
            self.seg.first_tip_ns = t_ns
        self._record(TIP_DISPLACEMENT, t_s, t_ns, msg.point.z, msg)

    def _on_float(self, key: str):
        # Float64 carries no stamp, and the messages of different topics are not taken in
        # the order they were sent when the logger lags behind its queues (sensor samples
        # were seen 0.5 s behind the tips), nor can this node's /clock stamp them (rclpy
        # keeps only the newest /clock). But every sample is delivered (reliable, deep
        # queues) on a fixed grid: the sensor voltage at every plant step (realtime) or
        # control instant (lockstep), commands and s at every control instant. So the
        # n-th message of a run is stamped n grid steps after its first, which is t = 0
        # when the logger saw the run start, else the latest tip stamp. In realtime, a
        # command stamped so more than RESTART_LAG_S behind the latest tip follows a
        # pause (a restarted controller): it is anchored afresh, on the control instant
        # at or before the latest tip. (In lockstep the plant waits for every command.)
        control = key in (ACTUATOR_VOLTAGE, SLIDING_VARIABLE)
        step_ns = self.period_ns if (control or self.lockstep) else self.plant_step_ns
        restart_lag_ns = int(RESTART_LAG_S * 1e9)

        def callback(msg: Float64) -> None:
            seg = self.seg
            t_ns = seg.next_ns.get(key)
            paused = (control and not self.lockstep and t_ns is not None
                      and self.last_tip_ns is not None
                      and self.last_tip_ns - t_ns > restart_lag_ns)
            if t_ns is None or paused:
                if seg.first_tip_ns == 0 and t_ns is None:
                    t_ns = 0
                else:  # the latest tip; before any tip of this segment, /clock
                    latest = (self.last_tip_ns if seg.first_tip_ns is not None
                              else self.get_clock().now().nanoseconds)
                    t_ns = (latest + STAMP_TOLERANCE_NS) // step_ns * step_ns
            seg.next_ns[key] = t_ns + step_ns
            self._record(key, t_ns * 1e-9, t_ns, msg.data, msg)
        return callback

    def _new_segment(self) -> None:
        """Sim time went back: close this run's files and start the next segment."""
        self._close_segment(self.seg)
        self.segment_index += 1
        directory = self.out / f'segment_{self.segment_index}'
        self.get_logger().warn(f'sim time went back (plant restart): new segment {directory}')
        self.seg = Segment(directory, self.topics, self.p['plant_step'],
                           self.p['bag_split_duration'])

    def _flush(self) -> None:
        self.seg.flush()
        self.flushes += 1

    # ------------------------------------------------------------------ shutdown
    def drain(self, executor) -> None:
        """Take every message still queued (the tail of the run) before closing."""
        t_end = time.monotonic() + self.p['drain_timeout']
        self.last_msg_wall = time.monotonic()
        while time.monotonic() < t_end and time.monotonic() - self.last_msg_wall < DRAIN_IDLE_S:
            executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        """Close the files and write the summary and figures; idempotent."""
        if self.closed:
            return
        self.closed = True
        self._close_segment(self.seg)

    def _close_segment(self, seg: Segment) -> None:
        seg.close()
        summary = summarize_log(seg.dir, self.voltage_limit)
        summary.update({
            'gaps': seg.gaps.gaps,
            'missing_samples': seg.gaps.missing,
            'expected_step_s': seg.gaps.step,
            'bag_messages': seg.bag.count,
            'csv_rows': seg.csv.rows,
            'segment': self.segment_index,
        })
        if self.previous_interrupted is not None:
            summary['previous_run_interrupted'] = self.previous_interrupted
        (seg.dir / 'summary.json').write_text(json.dumps(summary, indent=2, sort_keys=True) + '\n')
        if self.p['write_figures']:
            try:
                write_figures(seg.dir)
            except Exception as exc:  # figures are a convenience; the data is safe already
                self.get_logger().error(f'figures not written: {exc}')
        self.get_logger().info(f'closed {seg.dir}: {seg.csv.rows} rows, {seg.gaps.gaps} gaps')

    # ------------------------------------------------------------------ diagnostics
    def _collect(self):
        seg = self.seg
        level = diag.WARN if seg.gaps.gaps else diag.OK
        values = {
            'output_dir': str(seg.dir),
            'segment': self.segment_index,
            'messages': self.messages.total,
            'message_rate_hz': self.messages.roll(),
            'tip_samples': seg.gaps.count,
            'last_tip_stamp_s': seg.gaps.last if seg.gaps.last is not None else math.nan,
            'gaps': seg.gaps.gaps,
            'missing_samples': seg.gaps.missing,
            'flushes': self.flushes,
            'csv_rows': seg.csv.rows,
        }
        return level, ('gaps in the tip series' if seg.gaps.gaps else 'recording'), values


def summarize_log(directory, voltage_limit_V: float) -> dict:
    """Summarise the CSV of a segment with :func:`smart_beam_core.experiment.summarize`.

    Parameters
    ----------
    directory : path-like
        Segment directory holding ``log.csv``.
    voltage_limit_V : float
        Actuator limit, V.

    Returns
    -------
    dict
        The core's summary keys plus per-topic sample counts (``samples``).
    """
    import numpy as np
    from smart_beam_core.experiment import summarize

    data = read_csv(pathlib.Path(directory) / 'log.csv')
    empty = {'t': [], 'value': []}
    tip = data.get(TIP_DISPLACEMENT, empty)
    u = data.get(ACTUATOR_VOLTAGE, empty)
    s = data.get(SLIDING_VARIABLE, empty)
    t_tip = np.asarray(tip['t'], dtype=float)
    out = {'samples': {k: len(v['t']) for k, v in data.items()}}
    if t_tip.size:
        t_u = np.asarray(u['t'], dtype=float)
        u_v = np.asarray(u['value'], dtype=float)
        if not t_u.size:  # open loop: the plant held 0 V throughout
            t_u, u_v = t_tip, np.zeros_like(t_tip)
        s_v = np.asarray(s['value'], dtype=float) if s['t'] else None
        summary = summarize(t_tip, np.asarray(tip['value'], dtype=float), t_u, u_v, s_v,
                            voltage_limit=voltage_limit_V)
        out.update({k: (float(v) if isinstance(v, (int, float, np.floating)) else v)
                    for k, v in summary.items()})
    return out


def _segment_dirs(directory: pathlib.Path):
    """The run in ``directory``: itself, then ``segment_1``, ``segment_2``, ..."""
    extra = [d for d in directory.glob('segment_*') if d.name[8:].isdigit()]
    return [directory] + sorted(extra, key=lambda d: int(d.name[8:]))


def preserve_interrupted_run(out: pathlib.Path, voltage_limit_V: float) -> Optional[dict]:
    """Move a run whose logger was killed out of ``out`` and make its files readable.

    Parameters
    ----------
    out : pathlib.Path
        The logger's output directory, possibly holding an earlier run.
    voltage_limit_V : float
        Actuator limit, V, for the recovered summary.

    Returns
    -------
    dict or None
        None when ``out`` holds no run or one that was closed cleanly (it is replaced:
        its extra segment directories are removed so that runs never mix). Otherwise
        ``directory`` (where the run now is), ``csv_rows`` and ``bag_messages`` (what was
        recovered, over all its segments) and ``last_tip_stamp_s`` (sim time, s, of the
        last tip sample kept; rows after the last flush before the kill are lost).
    """
    segs = [d for d in _segment_dirs(out) if (d / 'log.csv').exists()]
    if not segs:
        return None
    if all((d / 'summary.json').exists() and bag_is_closed(d / 'bag') for d in segs):
        for d in segs[1:]:
            shutil.rmtree(d)
        return None
    n = 1
    while (out / f'interrupted_{n}').exists():
        n += 1
    dest = out / f'interrupted_{n}'
    dest.mkdir()
    for d in segs[1:]:
        shutil.move(str(d), str(dest / d.name))
    for name in ('log.csv', 'bag', 'summary.json', 'tip.png', 'voltage.png', 'sliding.png'):
        if (out / name).exists():
            shutil.move(str(out / name), str(dest / name))
    report = {'directory': str(dest), 'csv_rows': 0, 'bag_messages': 0,
              'last_tip_stamp_s': None}
    for d in _segment_dirs(dest):
        if not (d / 'log.csv').exists():
            continue
        bag = None
        if (d / 'bag').is_dir() and not bag_is_closed(d / 'bag'):
            try:
                bag = recover_bag(d / 'bag')
            except (OSError, ValueError) as exc:
                bag = {'error': str(exc), 'messages': 0}
        summary_path = d / 'summary.json'
        if summary_path.exists():
            summary = json.loads(summary_path.read_text())
        else:
            summary = summarize_log(d, voltage_limit_V)
            summary['csv_rows'] = sum(summary['samples'].values())
            summary['recovered_after_kill'] = True
        if bag is not None:
            summary['bag_messages'] = bag['messages']
            summary['bag_recovery'] = bag
        summary_path.write_text(json.dumps(summary, indent=2, sort_keys=True) + '\n')
        report['csv_rows'] += int(summary.get('csv_rows', 0))
        report['bag_messages'] += int(summary.get('bag_messages', 0))
        tip = read_csv(d / 'log.csv').get(TIP_DISPLACEMENT)
        if tip and tip['t']:
            report['last_tip_stamp_s'] = tip['t'][-1]
    return report


def write_figures(directory) -> None:
    """Write ``tip.png``, ``voltage.png`` and ``sliding.png`` of a segment's CSV."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    directory = pathlib.Path(directory)
    data = read_csv(directory / 'log.csv')
    panels = [
        ('tip.png', [(TIP_DISPLACEMENT, 1e3, 'tip deflection')], 'tip deflection, mm'),
        ('voltage.png', [(ACTUATOR_VOLTAGE, 1.0, 'actuator'), (SENSOR_VOLTAGE, 1.0, 'sensor')],
         'voltage, V'),
        ('sliding.png', [(SLIDING_VARIABLE, 1.0, 's')], 'sliding variable s'),
    ]
    for name, series, ylabel in panels:
        fig, ax = plt.subplots(figsize=(7, 3.2), dpi=110)
        for key, scale, label in series:
            if key in data:
                ax.plot(data[key]['t'], [v * scale for v in data[key]['value']], lw=0.7,
                        label=label)
        ax.set_xlabel('sim time, s')
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        if len(series) > 1:
            ax.legend(loc='upper right')
        fig.tight_layout()
        fig.savefig(directory / name)
        plt.close(fig)


def main(argv=None) -> int:
    """Run the logger node (``ros2 run smart_beam logger``); return the exit code."""
    sys.exit(run_node(lambda ctx: LoggerNode(context=ctx), LOGGER_NODE, argv))


if __name__ == '__main__':
    main()
