"""
Controller node: any control law of the core over ROS 2.

The law (``law:`` in the controller file: the paper's SMC with its observer by default, or
dvf, ppf, lqg, modal_smc, super_twisting) is built by
:func:`smart_beam_core.controller.build_controller`; this node feeds it samples and
publishes its output.

Topics (relative to the namespace)
----------------------------------
subscribes ``sensor_voltage`` (Float64, V; every law but the SMC with state feedback) or
``state`` (Float64MultiArray; state feedback); publishes ``actuator_voltage`` (Float64, V,
already saturated to the voltage limit), ``sliding_variable`` (Float64: the sliding variable
s of the laws that have one, smc, modal_smc and super_twisting, one per command; nothing for
dvf, ppf and lqg) and ``/diagnostics``;
subscribes ``run_event`` (the plant's ``release`` and ``end``), which it logs.

Run events
----------
A release again (``release``) changes nothing here: the plant is the same system, whose
state jumped, and the observer follows it as it followed the release at t = 0 (offline,
resetting the observer at a release changed that release's settling time by at most
0.04 s, and not at all once the beam had settled). ``end``: the run is over; the node
keeps serving, and the next run (sim time back to 0) resets the observer as a restart does.

Modes
-----
realtime
    Driven by sim time: each ``/clock`` message (the plant publishes one per control
    instant, after that instant's sample) that reaches a new control instant (every
    2.5 ms) updates the controller with the latest sample, and its voltage is held until
    the next: a zero-order hold.
lockstep
    Every sample received is answered with exactly one command; the plant waits for it.
"""
from __future__ import annotations

import math
import time

import numpy as np
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64, Float64MultiArray, String

from . import diagnostics as diag
from .interfaces import (ACTUATOR_VOLTAGE, CLOCK, clock_qos, CONTROLLER_NODE,
                         CONTROLLER_PUBLISH_DEPTH, CONTROLLER_SAMPLE_DEPTH, ControllerStatus,
                         data_qos, NAMESPACE, parse_run_event, RUN_EVENT, RUN_EVENT_END,
                         run_event_qos, RUN_EVENT_RELEASE, SENSOR_VOLTAGE, SLIDING_VARIABLE, STATE)
from .meters import LatencyHistogram, RateMeter
from .node_config import CONTROLLER_PARAMS as PARAMS, load_node_config
from .params import install_runtime_validation
from .runner import exit_process, run_node


class ControllerNode(Node):
    """ROS wrapper of the core's controller (see the module docstring)."""

    def __init__(self, context=None, cli_args=None) -> None:
        # /smart_beam unless remapped (-r __ns:=...), also under a bare `ros2 run`.
        super().__init__(CONTROLLER_NODE, namespace=NAMESPACE, context=context, cli_args=cli_args)
        from smart_beam_core.controller import build_controller
        from smart_beam_core.law_registry import describe_input
        from smart_beam_core.model import build_beam_model

        config = load_node_config(self, PARAMS)
        self.params = params = config.params
        cfg = config.controller
        if params['law']:
            cfg = cfg.replace(law=params['law'])
        if params['feedback']:
            cfg = cfg.replace(feedback=params['feedback'])
        self.cfg = cfg
        self.feedback = cfg.feedback
        self.period = float(cfg.period)
        t0 = time.monotonic()
        self.model = build_beam_model(config.beam)
        self.ctrl = build_controller(self.model, cfg)
        self.design_time_s = time.monotonic() - t0
        self.law = self.ctrl.name
        self.feedback = 'observer' if self.ctrl.sensor_only else 'state'
        self.lockstep = params['mode'] == 'lockstep'
        install_runtime_validation(self, PARAMS, lambda changed: None)
        # run_node asks for it once the node is built (smart_beam.realtime).
        self.realtime_priority = params['sched_priority'] if not self.lockstep else 0
        self.realtime = None

        out_qos = data_qos(CONTROLLER_PUBLISH_DEPTH)
        self.pub_u = self.create_publisher(Float64, ACTUATOR_VOLTAGE, out_qos)
        self.pub_s = self.create_publisher(Float64, SLIDING_VARIABLE, out_qos)
        in_qos = data_qos(CONTROLLER_SAMPLE_DEPTH)
        if self.feedback == 'state':
            self.sub = self.create_subscription(Float64MultiArray, STATE, self._on_state, in_qos)
        else:
            self.sub = self.create_subscription(Float64, SENSOR_VOLTAGE, self._on_sensor, in_qos)

        self.latest = None          # newest sample (float V, or state ndarray)
        self.fresh = False          # a sample arrived since the last update
        self.samples = RateMeter()
        self.updates = RateMeter()
        self.rejected_samples = 0
        self.saturated = 0
        self.deadline_misses = 0
        self.stale_updates = 0
        self.restarts = 0
        self.last_out = None
        self.compute = LatencyHistogram()
        self.last_sample_wall = None

        self.last_k = None          # index of the last control instant updated at
        self.last_clock_ns = None   # newest /clock received, sim ns
        self.sample_since_clock = False  # a sample came after the newest /clock
        # The sim-time "timer" is /clock itself, on a subscription of our own: each
        # message that reaches a new control instant triggers one update (realtime), and
        # one that goes back means the plant restarted (both modes). Not an rclpy timer on
        # sim time, which fired up to a period late here (its wait runs on the steady
        # clock); not the node clock's jump callbacks either: rclpy's /clock subscription
        # keeps only the newest message, so the bursts a catching-up plant publishes
        # skipped control instants (3 % of them in a 5 s run), and each skip left the
        # observer a period behind. This queue is deep and reliable: no instant is lost.
        self.sub_clock = self.create_subscription(ClockMsg, CLOCK, self._on_clock, clock_qos())
        self.run_ended_at = None  # sim time of the last run's end, s, until the next run
        self.sub_event = self.create_subscription(String, RUN_EVENT, self._on_run_event,
                                                  run_event_qos())
        self.diag = diag.DiagnosticsPublisher(self, self._collect)
        self.get_logger().info(
            f'{params["mode"]} controller ready: law {self.law}, reads '
            f'{describe_input(cfg)}, '
            f'period {self.period} s, '
            f'design {self.design_time_s:.3f} s')

    # ------------------------------------------------------------------ samples
    def _accept(self, value) -> bool:
        self.samples.tick()
        self.last_sample_wall = time.monotonic()
        self.latest = value
        self.fresh = True
        self.sample_since_clock = True
        return True

    def _on_sensor(self, msg: Float64) -> None:
        if not math.isfinite(msg.data):
            self.rejected_samples += 1
            self._answer_rejected()
            return
        self._accept(float(msg.data))
        if self.lockstep:
            self._update()

    def _on_state(self, msg: Float64MultiArray) -> None:
        x = np.asarray(msg.data, dtype=float)
        if x.shape != (self.model.n_states,) or not np.all(np.isfinite(x)):
            self.rejected_samples += 1
            self._answer_rejected()
            return
        self._accept(x)
        if self.lockstep:
            self._update()

    def _answer_rejected(self) -> None:
        # In lockstep the plant waits for one answer per sample: hold the last command.
        if self.lockstep:
            v = self.last_out.voltage if self.last_out is not None else 0.0
            self.pub_u.publish(Float64(data=float(v)))

    # ------------------------------------------------------------------ control
    def _on_clock(self, msg: ClockMsg) -> None:
        t_ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
        if self.last_clock_ns is not None and t_ns < self.last_clock_ns:
            self._on_restart()
        if self.run_ended_at is not None and t_ns * 1e-9 < self.run_ended_at - 1e-6:
            self.run_ended_at = None  # sim time before the end: the next run has begun
        self.last_clock_ns = t_ns
        self.sample_since_clock = False
        if self.lockstep:
            return  # every sample is answered as it comes
        k = int(math.floor(t_ns * 1e-9 / self.period + 1e-6))
        if self.last_k is not None and k <= self.last_k:
            return  # still within the current hold period
        if self.last_k is not None and k > self.last_k + 1:
            self.deadline_misses += k - self.last_k - 1
        self.last_k = k
        if self.latest is None:
            return
        if not self.fresh:
            self.stale_updates += 1
        self._update()

    def _update(self) -> None:
        t0 = time.perf_counter()
        if self.feedback == 'state':
            out = self.ctrl.update(state=self.latest)
        else:
            out = self.ctrl.update(sensor_voltage=self.latest)
        self.compute.add(time.perf_counter() - t0)
        self.fresh = False
        self.last_out = out
        self.updates.tick()
        if out.saturated:
            self.saturated += 1
        self.pub_u.publish(Float64(data=float(out.voltage)))
        if self.ctrl.has_sliding_variable:
            self.pub_s.publish(Float64(data=float(out.sliding_variable)))

    def _on_run_event(self, msg: String) -> None:
        log = self.get_logger()
        try:
            event = parse_run_event(msg.data)
        except ValueError as exc:
            log.warn(f'{exc}: ignored')
            return
        t_s = event['t_s']
        if event['event'] == RUN_EVENT_RELEASE:
            log.info(f'release again at t = {t_s:.4f} s: the beam was put back to its initial '
                     'deflection; the observer and the law go on (same plant)')
        elif event['event'] == RUN_EVENT_END:
            self.run_ended_at = t_s
            log.info(f'the run ended at t = {t_s:.4f} s; waiting for the next run')

    def _on_restart(self) -> None:
        """Sim time went back: the plant restarted, so start the law afresh."""
        self.restarts += 1
        self.ctrl.reset()
        # In realtime the plant publishes a sample before its /clock, so a sample that came
        # after the old run's last /clock is the new run's t = 0 one: keep it, and answer it
        # at this clock as the first run's t = 0 was. (In lockstep the plant sends /clock
        # first, so nothing of the new run has come yet.)
        if not self.sample_since_clock:
            self.latest = None
        self.last_k = None
        self.run_ended_at = None
        self.get_logger().warn('sim time jumped back (plant restart): controller reset')

    # ------------------------------------------------------------------ diagnostics
    def _collect(self):
        silent = (self.last_sample_wall is not None
                  and time.monotonic() - self.last_sample_wall > 1.0)
        if self.run_ended_at is not None:
            level, message = diag.OK, (f'the run ended at t = {self.run_ended_at:.4f} s; '
                                       'waiting for the next run')
        elif silent:
            level, message = diag.WARN, 'no samples for more than 1 s'
        elif self.latest is None:
            level, message = diag.OK, 'waiting for samples'
        else:
            level, message = diag.OK, 'running'
        n, key = self.updates.total, ControllerStatus
        return level, message, {
            key.MODE: self.params['mode'],
            key.LAW: self.law,
            key.FEEDBACK: self.feedback,
            key.PERIOD_S: self.period,
            key.SIM_TIME_S: self.get_clock().now().nanoseconds * 1e-9,
            key.SAMPLES: self.samples.total,
            key.SAMPLE_RATE_HZ: self.samples.roll(),
            key.UPDATES: n,
            key.UPDATE_RATE_HZ: self.updates.roll(),
            key.DEADLINE_MISSES: self.deadline_misses,
            key.STALE_UPDATES: self.stale_updates,
            key.REJECTED_SAMPLES: self.rejected_samples,
            key.SATURATED: self.saturated,
            key.SATURATION_FRACTION: self.saturated / n if n else 0.0,
            key.LAST_VOLTAGE_V: self.last_out.voltage if self.last_out is not None else 0.0,
            key.LAST_SLIDING_VARIABLE: (self.last_out.sliding_variable
                                        if self.last_out is not None else 0.0),
            key.COMPUTE_P50_MS: self.compute.percentile(50) * 1e3,
            key.COMPUTE_P99_MS: self.compute.percentile(99) * 1e3,
            key.RESTARTS: self.restarts,
            key.DESIGN_TIME_S: self.design_time_s,
            key.SCHEDULING: self.realtime.summary if self.realtime else '',
        }


def main(argv=None) -> int:
    """Run the controller node (``ros2 run smart_beam controller``); return the exit code."""
    exit_process(run_node(lambda ctx: ControllerNode(context=ctx), CONTROLLER_NODE, argv))


if __name__ == '__main__':
    main()
