"""
Logger node: records a run to CSV and to a rosbag2-style MCAP bag, then summarises it.

Subscribes ``beam_samples`` (every plant step: written to the CSV as ``tip_displacement``
and ``sensor_voltage`` rows at their sim times; the plant's control-instant
``tip_displacement`` and ``sensor_voltage`` carry the same values and are not taken),
``actuator_voltage``, ``sliding_variable``, the disturbances
``tip_force`` and ``tip_impulse``, ``run_event``, and, from a plant with an excitation,
``applied_voltage``, relative to the namespace. Every data subscription is raw: the bag
gets the bytes DDS delivered, and only what the CSV needs is decoded. Files, in
``output_dir``:

``log.csv``
    every message, see :mod:`smart_beam.recorder`;
``bag/``
    the same messages as a rosbag2 directory (``bag_0.mcap`` and ``metadata.yaml``);
``summary.json``
    written at the end: :func:`smart_beam_core.experiment.summarize` of the logged data
    (tip peak over 2.4-2.6 s, settling time to 0.2 mm, rms voltage over 4-5 s, saturation
    fraction), each release with its own settling time (``releases``), the sim time of the
    plant's ``end`` (``run_end_s``), the gap count and the message counts; written last,
    after the figures: once it is there, the run is closed;
``tip.png``, ``voltage.png``, ``sliding.png``
    figures of the logged series.

Both files are flushed every ``flush_period`` wall seconds. The plant's ``end`` (on
``run_event``, when it has covered its ``duration``) closes the run without stopping the
node: once every message the end announced is in (tips to the end's sim time, the sensor
voltages and commands it counted: :func:`smart_beam.recorder.expected_counts`) and 0.1 s
passed without a message (or 5 s without one, when some never come), both files are
closed (the MCAP footer, the final ``metadata.yaml``) and the figures and the summary
written; the node goes on, and the next run goes to ``segment_<n>/`` beside it, from its
first tip sample (messages taken between the two runs, before that tip, are held for it).
On SIGINT or SIGTERM the node first takes every message still queued (unless the run was
closed at its end), then closes the run the same way. Sim time going back (a plant
restarted without its ``end``) also closes the current segment and starts
``segment_<n>/``, so that runs are never mixed (voltage messages of the new run taken
before its first tip sample then still go to the old segment: a few at most, at the end of
it). A ``release`` on ``run_event`` is a CSV row and a bag message of the run it belongs to.

A logger that was killed (SIGKILL, power loss) cannot close its files. The CSV then holds
every row up to the last flush; the bag lacks its MCAP footer. The next logger started on
the same ``output_dir`` finds that run (no ``summary.json`` or a bag not marked closed),
moves it to ``interrupted_<n>/``, rewrites its bag into a readable one
(:func:`smart_beam.recorder.recover_bag`), summarises it, and reports it under
``previous_run_interrupted`` in its own summary. A previous run that ended cleanly is
replaced (its extra segments too).
"""
from __future__ import annotations

import collections
import math
import pathlib
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Float64, Float64MultiArray, String

from . import diagnostics as diag
from .interfaces import (ACTUATOR_VOLTAGE, APPLIED_VOLTAGE, beam_sample_rows, BEAM_SAMPLES,
                         data_qos, DIAGNOSTICS, diagnostics_qos,
                         DISTURBANCE_DEPTH, LOGGER_DEPTH,
                         LOGGER_NODE, LoggerStatus, NAMESPACE, parse_run_event, RUN_EVENT,
                         RUN_EVENT_END, run_event_qos, SENSOR_VOLTAGE, SLIDING_VARIABLE,
                         TIP_DISPLACEMENT, TIP_FORCE, TIP_IMPULSE)
from .meters import RateMeter
from .node_config import load_node_config, LOGGER_PARAMS as PARAMS
from .params import install_runtime_validation
from .run_csv import wall_time
from .run_summary import preload_figure_modules, write_figures
from .runner import exit_process, run_node, StartupError
from .segments import expected_counts, preserve_interrupted_run, RUN_END_GIVE_UP_S, Segment

# Draining stops after this much wall time without a message.
DRAIN_IDLE_S = 0.3
# Stamps from float seconds may fall a few ns short of a control instant.
STAMP_TOLERANCE_NS = 1000
# Sim time by which a command's count-based stamp may trail the latest tip before it is
# taken for the first of a restarted controller (which takes seconds to start), s; the
# logger's lag between topics stays well below it in realtime.
RESTART_LAG_S = 0.5
# Wall time between the checks whether a run that ended can be closed, s.
RUN_END_POLL_S = 0.05
# Most messages held between two runs (a few are expected; the oldest go first).
HELD_MAX = 10_000


class LoggerNode(Node):
    """Recorder of a smart-beam run (see the module docstring)."""

    def __init__(self, context=None, cli_args=None) -> None:
        # /smart_beam unless remapped (-r __ns:=...), also under a bare `ros2 run`.
        super().__init__(LOGGER_NODE, namespace=NAMESPACE, context=context, cli_args=cli_args)
        config = load_node_config(self, PARAMS)
        self.params = params = config.params
        ctrl_cfg = config.controller
        self.voltage_limit = float(ctrl_cfg.voltage_limit)
        self.period_ns = int(round(ctrl_cfg.period * 1e9))
        self.lockstep = params['mode'] == 'lockstep'
        self.plant_step_ns = int(round(params['plant_step'] * 1e9))
        self.out = pathlib.Path(params['output_dir']).expanduser()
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

        qos = data_qos(LOGGER_DEPTH)
        self.sub_samples = self.create_subscription(Float64MultiArray, BEAM_SAMPLES,
                                                    self._on_samples, qos, raw=True)
        self.topic_of = {BEAM_SAMPLES: self.sub_samples.topic_name}
        for key in (ACTUATOR_VOLTAGE, SLIDING_VARIABLE):
            sub = self.create_subscription(Float64, key, self._on_float(key), qos, raw=True)
            self.topic_of[key] = sub.topic_name
        self.topics = [(self.topic_of[BEAM_SAMPLES], 'std_msgs/msg/Float64MultiArray')] + [
            (self.topic_of[k], 'std_msgs/msg/Float64')
            for k in (ACTUATOR_VOLTAGE, SLIDING_VARIABLE)]
        # Only a plant with an excitation sends these: in a segment's bag from its first on.
        sub = self.create_subscription(Float64, APPLIED_VOLTAGE,
                                       self._on_float(APPLIED_VOLTAGE, lazy=True), qos,
                                       raw=True)
        self.topic_of[APPLIED_VOLTAGE] = sub.topic_name
        # Disturbances come now and then: in a segment's bag from its first message on.
        for key in (TIP_FORCE, TIP_IMPULSE):
            sub = self.create_subscription(Float64, key, self._on_disturbance(key),
                                           data_qos(DISTURBANCE_DEPTH), raw=True)
            self.topic_of[key] = sub.topic_name
        self.sub_event = self.create_subscription(String, RUN_EVENT, self._on_run_event,
                                                  run_event_qos())
        # The scheduling policy each node reports (1 Hz), for the run's summary.
        self.scheduling = {}
        self.sub_diagnostics = self.create_subscription(
            DiagnosticArray, DIAGNOSTICS, self._on_diagnostics, diagnostics_qos())
        self.rejected_events = 0
        # Between two runs (the last one closed at its end): messages taken before the
        # next run's first tip, kept as (callback, message) for its segment.
        self.held = collections.deque(maxlen=HELD_MAX)
        self.end_timer = None
        self.segment_index = 0
        self.seg = Segment(self.out, self.topics, params['plant_step'],
                           params['bag_split_duration'])
        self.last_tip_ns = None  # stamp of the latest tip sample, sim ns
        self.messages = RateMeter()
        self.flushes = 0
        self.last_msg_wall = time.monotonic()
        self.closed = False
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.flush_timer = self.create_timer(params['flush_period'], self._flush, clock=steady)
        if params['write_figures']:
            # The figures are drawn at the end of a run, between its last message and its
            # summary: import the plotting library now, while the run has not begun.
            threading.Thread(target=preload_figure_modules, daemon=True).start()
        self.diag = diag.DiagnosticsPublisher(self, self._collect)
        self.get_logger().info(f'logging to {self.out}')

    def _on_params(self, changed) -> None:
        if 'flush_period' in changed:
            self.flush_timer.timer_period_ns = int(changed['flush_period'] * 1e9)
            self.flush_timer.reset()

    # ------------------------------------------------------------------ recording
    def _record(self, key: str, t_s: float, t_ns: int, value: float, cdr: bytes) -> None:
        self.seg.csv.write(t_s, wall_time(), key, value)
        self._record_message(key, t_ns, cdr)

    def _record_message(self, key: str, t_ns: int, cdr: bytes) -> None:
        """Write the serialised ``cdr`` of topic ``key`` to the bag at ``t_ns``; count it."""
        seg = self.seg
        seg.bag.write(self.topic_of[key], cdr, t_ns)
        seg.counts[self.topic_of[key]] += 1
        self.messages.tick()
        self.last_msg_wall = time.monotonic()

    def _on_samples(self, cdr: bytes) -> None:
        """Log one ``beam_samples`` message: a tip and a sensor CSV row per plant step."""
        rows = beam_sample_rows(deserialize_message(cdr, Float64MultiArray).data)
        if not rows:
            return
        next_run = self.seg.closed  # the first step after a run that ended
        if next_run:
            self._open_segment('next run')
        seg, wall = self.seg, wall_time()
        first_ns = rows[0][0]
        for t_ns, tip_m, sensor_V in rows:
            # The CSV's tip stamps are those of a PointStamped stamped with this time.
            t_s = t_ns // 1_000_000_000 + (t_ns % 1_000_000_000) * 1e-9
            if seg.gaps.add(t_s):
                # Sim time went back: a restarted plant, whose first message is t = 0 alone.
                self._new_segment()
                seg = self.seg
                seg.gaps.add(t_s)
            if seg.first_tip_ns is None:
                seg.first_tip_ns = t_ns
            seg.csv.write(t_s, wall, TIP_DISPLACEMENT, tip_m)
            seg.csv.write(t_ns * 1e-9, wall, SENSOR_VOLTAGE, sensor_V)
        self.last_tip_ns = rows[-1][0]
        self._record_message(BEAM_SAMPLES, first_ns, cdr)
        if next_run:
            # Stamped as any message of this run after its first step (from t = 0 when the
            # logger saw it start, which the plant waits for).
            held, self.held = list(self.held), collections.deque(maxlen=HELD_MAX)
            for callback, held_msg in held:
                callback(held_msg)

    def _grid_stamp(self, key: str, step_ns: int, pausable: bool) -> int:
        """
        Return the sim-time stamp of the next message of ``key``, on its grid, ns.

        Float64 carries no stamp, and the messages of different topics are not taken in
        the order they were sent when the logger lags behind its queues, nor can this
        node's /clock stamp them (rclpy keeps only the newest /clock). But every sample
        is delivered (reliable, deep queues) on the grid of control instants: the sensor
        voltages, commands, s and the applied voltages. So the n-th message of a run is
        stamped n control periods after its first, which is t = 0 when the logger saw the
        run start, else the latest plant step. ``pausable`` (commands and s in realtime):
        a message stamped so more than RESTART_LAG_S behind the latest step follows a
        pause (a restarted controller) and is anchored afresh, on the grid instant at or
        before the latest step. (In lockstep the plant waits for every command.)
        """
        seg = self.seg
        t_ns = seg.next_ns.get(key)
        paused = (pausable and t_ns is not None and self.last_tip_ns is not None
                  and self.last_tip_ns - t_ns > int(RESTART_LAG_S * 1e9))
        if t_ns is None or paused:
            if seg.first_tip_ns == 0 and t_ns is None:
                t_ns = 0
            else:  # the latest step; before any step of this segment, /clock
                latest = (self.last_tip_ns if seg.first_tip_ns is not None
                          else self.get_clock().now().nanoseconds)
                t_ns = (latest + STAMP_TOLERANCE_NS) // step_ns * step_ns
        seg.next_ns[key] = t_ns + step_ns
        return t_ns

    def _on_float(self, key: str, lazy: bool = False):
        """
        Return the raw callback of a Float64 topic on the control grid.

        ``lazy``: registered in the bag at its first message.
        """
        pausable = key in (ACTUATOR_VOLTAGE, SLIDING_VARIABLE) and not self.lockstep

        def callback(cdr: bytes) -> None:
            if self.seg.closed:
                self.held.append((callback, cdr))
                return
            if lazy:
                self.seg.add_topic(self.topic_of[key], 'std_msgs/msg/Float64')
            t_ns = self._grid_stamp(key, self.period_ns, pausable)
            self._record(key, t_ns * 1e-9, t_ns, deserialize_message(cdr, Float64).data, cdr)
        return callback

    def _on_disturbance(self, key: str):
        # Not on a grid, so not stamped by count: stamped with this node's sim time when it
        # takes the message (the newest /clock; the latest step without one), which trails
        # the plant's by the logger's lag. The plant logs the exact instant it applied it.
        def callback(cdr: bytes) -> None:
            if self.seg.closed:  # between runs: for the next run's segment, like the others
                self.held.append((callback, cdr))
                return
            clock = self.get_clock()
            t_ns = clock.now().nanoseconds if clock.ros_time_is_active else 0
            if t_ns <= 0:
                t_ns = self.last_tip_ns or 0
            self.seg.add_topic(self.topic_of[key], 'std_msgs/msg/Float64')
            value = deserialize_message(cdr, Float64).data
            self._record(key, t_ns * 1e-9, t_ns, value, cdr)
        return callback

    def _on_run_event(self, msg: String) -> None:
        try:
            event = parse_run_event(msg.data)
        except ValueError as exc:
            self.rejected_events += 1
            self.get_logger().warn(f'{exc}: not logged')
            return
        name, t_s = event['event'], event['t_s']
        if self.seg.closed:
            if name == RUN_EVENT_END:  # a second end of the run just closed: nothing to do
                self.get_logger().warn(f'run event end at t = {t_s:.4f} s after its run '
                                       'was closed: ignored')
            else:  # a release of the next run, taken before its first tip
                self.held.append((self._on_run_event, msg))
            return
        expected = expected_counts(event, self.topic_of) if name == RUN_EVENT_END else None
        if name == RUN_EVENT_END and isinstance(event.get('realtime'), dict):
            self.seg.realtime = event['realtime']
        self.seg.record_event(self.sub_event.topic_name, name, t_s, wall_time(),
                              serialize_message(msg), expected)
        self.messages.tick()
        self.last_msg_wall = time.monotonic()
        self.get_logger().info(f'run event {name} at t = {t_s:.4f} s')
        if name == RUN_EVENT_END and self.end_timer is None:
            steady = Clock(clock_type=ClockType.STEADY_TIME)
            self.end_timer = self.create_timer(RUN_END_POLL_S, self._close_if_ended,
                                               clock=steady)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            for pair in status.values:
                if pair.key == 'scheduling' and pair.value:
                    self.scheduling[status.name.rsplit('/', 1)[-1]] = pair.value

    def _close_if_ended(self) -> None:
        """After the plant's ``end``: close the run once its messages are in (see Segment)."""
        seg = self.seg
        verdict = seg.end_reached(time.monotonic() - self.last_msg_wall)
        if verdict is None and not seg.closed and seg.end_s is not None:
            return
        self.destroy_timer(self.end_timer)
        self.end_timer = None
        if verdict is None:
            return  # closed meanwhile (a restart, a signal)
        if verdict == 'incomplete':
            self.get_logger().warn(
                f'the run ended at t = {seg.end_s:.4f} s, but after '
                f'{RUN_END_GIVE_UP_S:g} s without a message its tips stop at '
                f'{seg.gaps.last} s and it lacks {seg.missing()}: closing it anyway')
        self._close_segment(seg)
        self.get_logger().info('waiting for the next run')

    def _open_segment(self, why: str) -> None:
        self.segment_index += 1
        directory = self.out / f'segment_{self.segment_index}'
        self.get_logger().info(f'{why}: new segment {directory}')
        self.seg = Segment(directory, self.topics, self.params['plant_step'],
                           self.params['bag_split_duration'])

    def _new_segment(self) -> None:
        """Sim time went back: close this run's files and start the next segment."""
        self._close_segment(self.seg)
        self.get_logger().warn('sim time went back (plant restart)')
        self._open_segment('plant restart')

    def _flush(self) -> None:
        if not self.seg.closed:
            self.seg.flush()
        self.flushes += 1

    # ------------------------------------------------------------------ shutdown
    def drain(self, executor) -> None:
        """
        Take every message still queued (the tail of the run) before closing.

        Not after a run closed at its end: it had every message it announced.
        """
        if self.seg.closed:
            return
        t_end = time.monotonic() + self.params['drain_timeout']
        self.last_msg_wall = time.monotonic()
        while time.monotonic() < t_end and time.monotonic() - self.last_msg_wall < DRAIN_IDLE_S:
            executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        """Close the files and write the summary and figures; idempotent."""
        if self.closed:
            return
        self.closed = True
        if self.held:
            self.get_logger().warn(f'{len(self.held)} messages came after the end of the last '
                                   'run and before any tip of a next one: not logged')
        if not self.seg.closed:
            self._close_segment(self.seg)

    def _close_segment(self, seg: Segment) -> None:
        extra = {'segment': self.segment_index, 'scheduling': dict(self.scheduling)}
        if self.previous_interrupted is not None:
            extra['previous_run_interrupted'] = self.previous_interrupted
        t0 = time.monotonic()
        seg.close()
        if self.params['write_figures']:
            try:
                write_figures(seg.dir)
            except Exception as exc:  # figures are a convenience; the data is safe already
                self.get_logger().error(f'figures not written: {exc}')
        summary = seg.close_and_summarize(self.voltage_limit, extra)  # last: the run is closed
        ended = ('ended' if summary.get('run_end_s') is not None else 'stopped before its end')
        self.get_logger().info(f'closed {seg.dir} (run {ended}): {seg.csv.rows} rows, '
                               f'{seg.gaps.gaps} gaps, {len(summary["releases"]) - 1} releases '
                               f'again; files written in {time.monotonic() - t0:.2f} s')

    # ------------------------------------------------------------------ diagnostics
    def _collect(self):
        seg, key = self.seg, LoggerStatus
        level = diag.WARN if seg.gaps.gaps else diag.OK
        if seg.closed:
            message = 'run closed at its end; waiting for the next run'
        elif seg.end_s is not None:
            message = f'run ended at t = {seg.end_s:.4f} s; taking the rest of its messages'
        else:
            message = 'gaps in the tip series' if seg.gaps.gaps else 'recording'
        values = {
            key.OUTPUT_DIR: str(seg.dir),
            key.SEGMENT: self.segment_index,
            key.MESSAGES: self.messages.total,
            key.MESSAGE_RATE_HZ: self.messages.roll(),
            key.TIP_SAMPLES: seg.gaps.count,
            key.LAST_TIP_STAMP_S: seg.gaps.last if seg.gaps.last is not None else math.nan,
            key.GAPS: seg.gaps.gaps,
            key.MISSING_SAMPLES: seg.gaps.missing,
            key.FLUSHES: self.flushes,
            key.CSV_ROWS: seg.csv.rows,
        }
        return level, message, values


def main(argv=None) -> int:
    """Run the logger node (``ros2 run smart_beam logger``); return the exit code."""
    exit_process(run_node(lambda ctx: LoggerNode(context=ctx), LOGGER_NODE, argv))


if __name__ == '__main__':
    main()
