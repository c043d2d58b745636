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
the current segment and starts ``segment_<n>/`` beside it, so that runs are never mixed.
"""
from __future__ import annotations

import json
import math
import pathlib
import sys
import time

from geometry_msgs.msg import PointStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64

from . import diagnostics as diag
from .interfaces import (ACTUATOR_VOLTAGE, LOGGER_NODE, SENSOR_VOLTAGE, SLIDING_VARIABLE,
                         TIP_DISPLACEMENT, data_qos, seconds_from_stamp)
from .params import (ParamSpec, declare_all, existing_file_or_empty, in_range,
                     install_runtime_validation, resolve_config_path)
from .recorder import BagWriter, CsvLog, GapCounter, read_csv, wall_time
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
              'limit (V) used by the saturation fraction; "" = config/controller.yaml',
              existing_file_or_empty),
    ParamSpec('drain_timeout', 5.0, 'on SIGINT/SIGTERM, the longest wall time spent taking '
              'the messages still queued before closing, s (draining also ends after '
              '0.3 s without a message)', in_range(0.0, 600.0)),
    ParamSpec('write_figures', True, 'write tip.png, voltage.png and sliding.png at the end, bool'),
]

# Deep queues: the logger may be descheduled for seconds on this VM (or lag behind a
# lock-step run); the reader cache holds the backlog instead of dropping it.
LOG_DEPTH = 200_000
# Draining stops after this much wall time without a message.
DRAIN_IDLE_S = 0.3


class Segment:
    """The files of one run (one plant start): CSV, bag and gap counter."""

    def __init__(self, directory: pathlib.Path, topics, plant_step_s: float) -> None:
        self.dir = directory
        self.dir.mkdir(parents=True, exist_ok=True)
        self.csv = CsvLog(self.dir / 'log.csv')
        self.bag = BagWriter(self.dir / 'bag')
        for topic, msg_type in topics:
            self.bag.add_topic(topic, msg_type)
        self.gaps = GapCounter(plant_step_s)
        self.counts = {t: 0 for t, _ in topics}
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
        super().__init__(LOGGER_NODE, context=context, cli_args=cli_args)
        from smart_beam_core.config import load_controller_config

        p = declare_all(self, PARAMS)
        self.p = p
        self.voltage_limit = float(load_controller_config(
            resolve_config_path(p['controller_config'], 'controller.yaml')).voltage_limit)
        self.out = pathlib.Path(p['output_dir']).expanduser()
        try:
            self.out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise StartupError(f"parameter 'output_dir' = {str(self.out)!r}: {exc.strerror}")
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
        self.seg = Segment(self.out, self.topics, p['plant_step'])
        self.segments = []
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
        self._record(TIP_DISPLACEMENT, t_s, t_ns, msg.point.z, msg)

    def _on_float(self, key: str):
        def callback(msg: Float64) -> None:
            t_ns = self.get_clock().now().nanoseconds
            self._record(key, t_ns * 1e-9, t_ns, msg.data, msg)
        return callback

    def _new_segment(self) -> None:
        """Sim time went back: close this run's files and start the next segment."""
        self._close_segment(self.seg)
        self.segment_index += 1
        directory = self.out / f'segment_{self.segment_index}'
        self.get_logger().warn(f'sim time went back (plant restart): new segment {directory}')
        self.seg = Segment(directory, self.topics, self.p['plant_step'])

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
