"""Plant node: the smart beam's 24-state model, propagated exactly, over ROS 2.

The physics is :class:`smart_beam_core.plant.BeamPlant` (exact zero-order-hold steps);
this node only paces it, applies commands, and publishes.

Topics (relative to the node's namespace, ``/smart_beam`` by default)
--------------------------------------------------------------------
publishes ``sensor_voltage`` (Float64, V), ``tip_displacement`` (PointStamped, m, sim-time
stamp; point.x = beam length, point.z = deflection), ``state`` (Float64MultiArray, only
with ``publish_state``), ``/clock`` and ``/diagnostics``; subscribes ``actuator_voltage``
(Float64, V).

Modes
-----
realtime
    A steady-clock timer ticks every control period (``tick_period``) of wall time; each
    tick advances the whole control periods (in plant steps) that bring sim time to one
    period behind ``(wall - wall_start) * real_time_factor``, so a stall of the VM is
    caught up instead of turning into drift (:mod:`smart_beam.pacing`: one period per
    answer of the controller, or held on the last command in chunks of ``max_catch_up``; a
    backlog beyond ``max_lag`` is given up and reported as a slip).
    ``tip_displacement`` and ``sensor_voltage`` go out at every plant step, ``/clock`` at
    every control instant (2.5 ms of sim time).
lockstep
    The plant publishes the sample of control instant ``t_k`` (``/clock``, then ``state``
    if enabled and ``sensor_voltage``), waits for the next ``actuator_voltage`` message
    (the controller answers every sample), then advances one control period in
    ``period / plant_step`` sub-steps, publishing ``tip_displacement`` at each. In this
    mode ``sensor_voltage`` is published only at control instants, because a bare
    Float64 carries no stamp: each message is then exactly one sample to answer.
"""
from __future__ import annotations

import math
import sys
import time
from typing import Optional

import numpy as np
from geometry_msgs.msg import PointStamped
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64, Float64MultiArray

from . import diagnostics as diag
from .interfaces import (ACTUATOR_VOLTAGE, CLAMP_FRAME, CLOCK, CONTROLLER_NODE, LOGGER_NODE,
                         NAMESPACE, PLANT_NODE, SENSOR_VOLTAGE, STATE, TIP_DISPLACEMENT,
                         clock_qos, data_qos, time_from_seconds)
from .pacing import AnsweredCatchUp, RealtimePacer
from .params import (ParameterError, ParamSpec, declare_all, existing_file_or_empty, in_range,
                     install_runtime_validation, non_negative, one_of, positive,
                     resolve_config_path)
from .runner import run_node

PARAMS = [
    ParamSpec('beam_config', '', 'beam model file of smart_beam_core (YAML); "" = the '
              "repository's config/beam.yaml", existing_file_or_empty),
    ParamSpec('controller_config', '', 'controller file of smart_beam_core (YAML); the plant '
              'takes the control period (s) and the voltage limit (V) from it; "" = '
              'config/controller.yaml', existing_file_or_empty),
    ParamSpec('mode', 'realtime', 'pacing: realtime (sim time = wall time x '
              'real_time_factor) or lockstep (one control period per command)',
              one_of('realtime', 'lockstep')),
    ParamSpec('plant_step', 0.0005, 'plant integration step, s; exact zero-order hold; '
              'must divide the control period', in_range(1e-6, 0.1)),
    ParamSpec('real_time_factor', 1.0, 'realtime mode: sim seconds per wall second, '
              'dimensionless', in_range(0.01, 100.0)),
    ParamSpec('tick_period', 0.0, 'realtime mode: wall time between ticks, s; each tick '
              'advances the control periods that are due; 0 = the control period / '
              'real_time_factor', in_range(0.0, 1.0)),
    ParamSpec('max_catch_up', 0.1, 'realtime mode: most sim time one tick advances, s; a '
              'longer backlog (after a stall) is worked off over several ticks, with '
              'commands and diagnostics served in between', in_range(1e-4, 10.0)),
    ParamSpec('catch_up', 'answered', 'realtime mode, after a stall of the plant: answered '
              '(one control period per command, so the controller answers every sample of '
              'the backlog, as a rig whose controller did not share the stall) or held (the '
              'backlog runs on the last command, in max_catch_up chunks)',
              one_of('answered', 'held')),
    ParamSpec('catch_up_wait', 0.002, 'realtime mode, answered catch-up: wall time to wait '
              'for the answer to a sample; a later one lets the rest of the backlog run on '
              'the last command, s',
              in_range(1e-5, 1.0)),
    ParamSpec('max_lag', 1.0, 'realtime mode: a backlog of more sim time than this (the '
              'machine cannot keep real time) is given up, and counted as a slip of sim '
              'time behind wall time, s', in_range(0.01, 3600.0)),
    ParamSpec('watchdog_periods', 8.0, 'control periods of sim time without a valid command '
              'after which the plant applies 0 V and reports WARN, dimensionless',
              in_range(1.0, 1e6), read_only=False),
    ParamSpec('sensor_noise_std', 0.0, 'standard deviation of white noise added to the '
              'published sensor voltage, V', non_negative, read_only=False),
    ParamSpec('noise_seed', 0, 'seed of the sensor-noise generator, integer', non_negative),
    ParamSpec('stiffness_scale', 1.0, "factor on the plant's stiffness (model mismatch; the "
              'controller keeps the nominal design), dimensionless', in_range(0.1, 10.0)),
    ParamSpec('damping_scale', 1.0, "factor on the plant's damping, dimensionless",
              in_range(0.0, 100.0)),
    ParamSpec('publish_state', False, 'publish the model states on state (the paper\'s '
              'state feedback needs them), bool'),
    ParamSpec('duration', 0.0, 'sim time after which the plant stops and exits, s; '
              '0 = run until stopped', non_negative),
    ParamSpec('wait_for_controller', True, 'before t = 0, wait until the node "controller" '
              'is matched on actuator_voltage and on sensor_voltage (or state); also makes '
              'lockstep wait for its answers. false = open loop (0 V), bool'),
    ParamSpec('wait_for_logger', True, 'before t = 0, wait until the node "logger" is '
              'matched on tip_displacement, so that no sample is lost, bool'),
    ParamSpec('start_timeout', 60.0, 'wall time to wait for the peers before exiting with '
              'an error, s', positive),
    ParamSpec('lockstep_timeout', 5.0, 'lockstep: wall time to wait for the command that '
              'answers a sample; then the watchdog applies 0 V and the run goes on, s',
              positive, read_only=False),
]

# Acknowledgements come back about once per heartbeat period, so at the lock-step rate
# (up to 10 k samples/s) a shallow history would overwrite samples not yet acknowledged.
PUBLISH_DEPTH = 50_000
# Commands queued while the plant is busy or descheduled (10 kHz for a 100 ms stall = 1000).
COMMAND_DEPTH = 20_000

# Extra wall time after all peers are matched: matching is reported per endpoint, and the
# other direction (reader to writer) of the handshake can lag by a few milliseconds.
SETTLE_S = 0.3


class PlantNode(Node):
    """ROS wrapper of :class:`smart_beam_core.plant.BeamPlant` (see the module docstring)."""

    def __init__(self, context=None, cli_args=None) -> None:
        # /smart_beam unless remapped (-r __ns:=...), also under a bare `ros2 run`.
        super().__init__(PLANT_NODE, namespace=NAMESPACE, context=context, cli_args=cli_args)
        from smart_beam_core.config import load_controller_config, load_model_config
        from smart_beam_core.model import build_beam_model
        from smart_beam_core.plant import BeamPlant

        p = declare_all(self, PARAMS)
        self.p = p
        model_cfg = load_model_config(resolve_config_path(p['beam_config'], 'beam.yaml'))
        ctrl_cfg = load_controller_config(resolve_config_path(p['controller_config'],
                                                              'controller.yaml'))
        self.period = float(ctrl_cfg.period)
        self.voltage_limit = float(ctrl_cfg.voltage_limit)
        self.dt = p['plant_step']
        self.n_sub = int(round(self.period / self.dt))
        if self.n_sub < 1 or abs(self.n_sub * self.dt - self.period) > 1e-9 * self.period:
            raise ParameterError(
                f"parameter 'plant_step' = {self.dt!r}: must divide the control period "
                f'{self.period!r} s of the controller config')
        self.model = build_beam_model(model_cfg, stiffness_scale=p['stiffness_scale'],
                                      damping_scale=p['damping_scale'])
        self.plant = BeamPlant(self.model, sensor_noise_std=p['sensor_noise_std'],
                               seed=p['noise_seed'])
        self.length_m = float(self.model.length)
        self.watchdog_s = p['watchdog_periods'] * self.period
        self.lockstep = p['mode'] == 'lockstep'
        self.duration = p['duration']
        # As the core's offline simulate: whole control periods covering the duration.
        self.n_periods = (math.ceil(self.duration / self.period - 1e-9)
                          if self.duration > 0 else 0)
        install_runtime_validation(self, PARAMS, self._on_params)

        # A writer keeps each sample until every reader acknowledged it, within its depth:
        # a deep history rides out a logger that is descheduled for seconds.
        out_qos = data_qos(PUBLISH_DEPTH)
        self.pub_tip = self.create_publisher(PointStamped, TIP_DISPLACEMENT, out_qos)
        self.pub_sensor = self.create_publisher(Float64, SENSOR_VOLTAGE, out_qos)
        self.pub_state = (self.create_publisher(Float64MultiArray, STATE, out_qos)
                          if p['publish_state'] else None)
        self.pub_clock = self.create_publisher(ClockMsg, CLOCK, clock_qos())
        # Deep: every command of a flood (a second publisher, garbage) is taken and counted.
        self.sub_cmd = self.create_subscription(Float64, ACTUATOR_VOLTAGE, self._on_command,
                                                data_qos(COMMAND_DEPTH))
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)

        # Command state: the last good voltage is held (zero-order hold) until replaced.
        self.u = 0.0
        self.commands = diag.RateMeter()
        self.clamped = 0
        self.rejected = 0
        self.last_cmd_sim_t = None
        self.last_cmd_wall = None  # monotonic s of the last valid command
        self.prev_tick_wall = None      # monotonic s of the previous realtime tick
        self.plant_resumed_wall = -math.inf  # end of the plant's last stall, monotonic s
        self.watchdog_tripped = False
        self.watchdog_trips = 0
        # Pacing state.
        self.started = False
        self.finished = False
        self.wants_exit = False
        self.exit_code = 0
        self.steps = 0
        self.ticks = diag.RateMeter()
        self.step_meter = diag.RateMeter()
        self.pacer = RealtimePacer(self.period, p['real_time_factor'], p['max_catch_up'],
                                   p['max_lag'], self.n_periods)
        self.wall_start = None
        self.wall_end = None
        self.drift_s = 0.0
        self.max_abs_drift_s = 0.0
        self.t_wait_start = time.monotonic()
        self.settle_until = None
        # Lockstep state.
        self.waiting = False
        self.wait_since = 0.0
        self.lockstep_timeouts = 0
        # Sensor-to-actuator latency: wall time of the last control-instant sample.
        self.sample_wall = None
        self.answered = True
        self.missed_commands = 0
        self.catch_up = AnsweredCatchUp(p['catch_up_wait'])
        self.latency = diag.LatencyHistogram()
        self.work = diag.LatencyHistogram()  # wall time of one tick / one lockstep period

        self.diag = diag.DiagnosticsPublisher(self, self._collect)
        self.next_wait_report = 10.0  # s after t_wait_start: say what the start waits for
        self.start_timer = self.create_timer(0.02, self._try_start, clock=self._steady)
        self.tick_timer = None
        self.get_logger().info(
            f'{p["mode"]} plant ready: {self.model.n_states} states, step {self.dt} s, '
            f'period {self.period} s, tip {self.plant.tip_displacement * 1e3:.3f} mm')

    # ------------------------------------------------------------------ parameters
    def _on_params(self, changed) -> None:
        if 'watchdog_periods' in changed:
            self.watchdog_s = changed['watchdog_periods'] * self.period
        if 'sensor_noise_std' in changed:
            self.plant.sensor_noise_std = changed['sensor_noise_std']

    # ------------------------------------------------------------------ start-up
    def _peers_missing(self) -> Optional[str]:
        """Return what the start still waits for, or None when every peer is matched."""
        def has(infos, node_name):
            return any(i.node_name == node_name for i in infos)

        subs = self.get_subscriptions_info_by_topic
        if self.p['wait_for_logger'] and not has(subs(self.pub_tip.topic_name), LOGGER_NODE):
            return f'the logger on {self.pub_tip.topic_name}'
        if self.p['wait_for_controller']:
            feedback = self.pub_state if self.pub_state is not None else self.pub_sensor
            if not has(subs(feedback.topic_name), CONTROLLER_NODE):
                return f'the controller on {feedback.topic_name}'
            if (not has(self.get_publishers_info_by_topic(self.sub_cmd.topic_name), CONTROLLER_NODE)
                    or self.sub_cmd.get_publisher_count() < 1):
                return f'the controller on {self.sub_cmd.topic_name}'
            # The controller's hold runs on /clock: without it the first commands wait
            # (once for 0.975 s of sim time).
            if not has(subs(self.pub_clock.topic_name), CONTROLLER_NODE):
                return f'the controller on {self.pub_clock.topic_name}'
        # Every subscriber the graph knows of must also be matched by our data writers.
        for pub in (self.pub_tip, self.pub_sensor, self.pub_state):
            if pub is not None:
                known = len(self.get_subscriptions_info_by_topic(pub.topic_name))
                if pub.get_subscription_count() < known:
                    return (f'{known - pub.get_subscription_count()} known subscriber(s) of '
                            f'{pub.topic_name} to match')
        return None

    def _try_start(self) -> None:
        now = time.monotonic()
        if self.settle_until is None:
            missing = self._peers_missing()
            if missing is None:
                self.settle_until = now + SETTLE_S
            elif now - self.t_wait_start > self.p['start_timeout']:
                self.get_logger().error(
                    f'peers not matched within start_timeout = {self.p["start_timeout"]} s: '
                    f'still waiting for {missing}')
                self.exit_code = 1
                self.wants_exit = True
            elif now - self.t_wait_start > self.next_wait_report:
                self.next_wait_report += 10.0
                self.get_logger().info(f'waiting for {missing}')
            return
        if now < self.settle_until:
            return
        self.start_timer.cancel()
        self.started = True
        self.wall_start = time.monotonic()
        self.get_logger().info(f'starting the {self.p["mode"]} run')
        self._publish_tip()
        if self.lockstep:
            self._publish_sample()
            if self.p['wait_for_controller']:
                self.waiting = True
                self.wait_since = time.monotonic()
            self.tick_timer = self.create_timer(0.1 if self.p['wait_for_controller'] else 0.0,
                                                self._lockstep_timer, clock=self._steady)
        else:
            self._publish_sample()
            tick = self.p['tick_period'] or self.period / self.p['real_time_factor']
            self.tick_timer = self.create_timer(tick, self._realtime_tick, clock=self._steady)

    # ------------------------------------------------------------------ publishing
    def _stamp(self, msg_header) -> None:
        msg_header.stamp.sec, msg_header.stamp.nanosec = time_from_seconds(self.plant.t)

    def _tip_msg(self) -> PointStamped:
        msg = PointStamped()
        self._stamp(msg.header)
        msg.header.frame_id = CLAMP_FRAME
        msg.point.x = self.length_m
        msg.point.z = float(self.plant.tip_displacement)
        return msg

    def _publish_tip(self) -> None:
        self.pub_tip.publish(self._tip_msg())

    def _publish_sensor(self) -> None:
        # The core's plant adds the configured white noise at each read.
        self.pub_sensor.publish(Float64(data=float(self.plant.sensor_voltage)))

    def _publish_state(self) -> None:
        if self.pub_state is not None:
            self.pub_state.publish(Float64MultiArray(data=self.plant.x.tolist()))

    def _publish_clock(self) -> None:
        msg = ClockMsg()
        msg.clock.sec, msg.clock.nanosec = time_from_seconds(self.plant.t)
        self.pub_clock.publish(msg)

    def _publish_sample(self) -> None:
        """Publish the control-instant sample (state, sensor voltage) and ``/clock``.

        Realtime: sample first. The ``/clock`` message is what makes the controller update,
        with the latest sample it holds: so that sample must be this instant's, sent
        before it. Lockstep: ``/clock`` first. The controller answers the sample itself
        and reads ``/clock`` only to see a restart (sim time going back), which must reach
        it before the first sample of the new run: else that sample was answered by the
        observer of the old run.
        """
        if self.lockstep:
            self._publish_clock()
        self._publish_state()
        self._publish_sensor()
        if not self.lockstep:
            self._publish_clock()
        self._mark_control_instant()

    def _mark_control_instant(self) -> None:
        if self.sample_wall is not None and not self.answered:
            self.missed_commands += 1
        self.sample_wall = time.monotonic()
        self.answered = False

    # ------------------------------------------------------------------ commands
    def _on_command(self, msg: Float64) -> None:
        v = msg.data
        if not math.isfinite(v):
            self.rejected += 1  # keep the last good value
        else:
            if abs(v) > self.voltage_limit:
                self.clamped += 1
                v = math.copysign(self.voltage_limit, v)
            self.u = v
            self.commands.tick()
            self.last_cmd_sim_t = self.plant.t
            self.last_cmd_wall = time.monotonic()
            if self.watchdog_tripped:
                self.get_logger().info('commands resumed; watchdog cleared')
            self.watchdog_tripped = False
            if not self.answered and self.sample_wall is not None:
                self.latency.add(time.monotonic() - self.sample_wall)
                self.answered = True
            if self.catch_up.in_backlog():
                self._realtime_tick(from_timer=False)  # the next period of the backlog, now
        if self.lockstep and self.waiting:
            self.waiting = False
            t0 = time.perf_counter()
            self._advance_period()
            self.work.add(time.perf_counter() - t0)

    def _check_watchdog(self) -> None:
        """Apply 0 V when no valid command came for ``watchdog_periods`` control periods.

        Realtime: periods of sim time *and* of wall time (times the real-time factor), the
        wall time counted only while the plant itself ran. A tick that catches up after a
        stall steps many periods at once, during which no command can arrive, and when the
        whole VM stalled the controller could not answer either: that is lateness of the
        plant, not silence of the controller (sim time alone tripped the watchdog 83 times
        in a 10-minute soak, wall time from the last command alone 198 times).
        """
        if self.last_cmd_sim_t is None:
            return  # no command yet: the plant holds its initial 0 V anyway
        since = self.plant.t - self.last_cmd_sim_t
        if not self.lockstep and since > self.watchdog_s:
            heard = max(self.last_cmd_wall, self.plant_resumed_wall)
            since = min(since, (time.monotonic() - heard) * self.p['real_time_factor'])
        if since > self.watchdog_s and not self.watchdog_tripped:
            self.watchdog_tripped = True
            self.watchdog_trips += 1
            self.get_logger().warn(f'no valid command for {since:.4f} s of sim time: applying 0 V')
        if self.watchdog_tripped:
            self.u = 0.0

    # ------------------------------------------------------------------ stepping
    def _step(self) -> None:
        self._check_watchdog()
        self.plant.step(self.u, self.dt)
        self.steps += 1
        self.step_meter.tick()

    def _realtime_tick(self, from_timer: bool = True) -> None:
        """Advance the whole control periods that wall time has made due.

        :class:`smart_beam.pacing.RealtimePacer` decides how many: one period behind the
        wall clock, stalls caught up (see :meth:`_catch_up_periods`), a hopeless backlog
        given up as a slip. Each period ends by publishing its control-instant sample.
        Called by the tick timer, and by a command that answers a period of a backlog.
        """
        if self.finished:
            return
        if from_timer:
            self.ticks.tick()
        rtf = self.p['real_time_factor']
        now = time.monotonic()
        if self.prev_tick_wall is not None and (now - self.prev_tick_wall) * rtf > self.watchdog_s:
            self.plant_resumed_wall = now  # the plant was out longer than the watchdog window
        self.prev_tick_wall = now
        slips = self.pacer.slips
        due = self.pacer.due(now - self.wall_start, self.steps // self.n_sub,
                             new_backlog=not self.catch_up.in_backlog())
        if self.pacer.slips > slips:
            self.plant_resumed_wall = now  # the controller could not answer either
            self.get_logger().warn(
                f'more than max_lag = {self.p["max_lag"]} s behind wall time: this machine '
                f'cannot keep real time; sim time now {self.pacer.slipped_s:.3f} s behind '
                f'({self.pacer.slips} slips)')
        if due <= 1:
            self.catch_up.end()
        else:
            due = self._catch_up_periods(due, now)
        if due <= 0:
            return
        t0 = time.perf_counter()
        for _ in range(due):
            for _ in range(self.n_sub):
                self._step()
                self._publish_tip()
                if self.steps % self.n_sub:
                    self._publish_sensor()
                    self._publish_state()
            # /clock advances in control periods: every node follows it (each message
            # costs a callback in each), and the controller needs no finer one.
            self._publish_sample()
        self.work.add(time.perf_counter() - t0)
        self.drift_s = self.pacer.drift_s(self.plant.t, time.monotonic() - self.wall_start)
        self.max_abs_drift_s = max(self.max_abs_drift_s, abs(self.drift_s))
        if self.n_periods and self.steps >= self.n_periods * self.n_sub:
            self._finish()

    def _catch_up_periods(self, due: int, now: float) -> int:
        """Return how many of ``due`` backlog periods to advance now (0 = wait for an answer).

        :class:`smart_beam.pacing.AnsweredCatchUp` decides: one period per answer, so the
        controller answers every sample of the backlog (held instead, a VM stall of 160 ms
        once left the beam 65 periods without control and put a 3 s run at 0.79 mm), or the
        rest held. Float64 commands name no sample: any valid command counts as the answer
        (a second publisher would pace the catch-up).
        """
        closed = (self.p['catch_up'] == 'answered' and self.p['wait_for_controller']
                  and self.last_cmd_sim_t is not None and not self.watchdog_tripped)
        waited = (now - self.sample_wall) if self.sample_wall is not None else math.inf
        return self.catch_up.periods(due, self.pacer.backlog, closed, self.answered, waited)

    def _advance_period(self) -> None:
        """Lockstep: advance one control period in sub-steps, then publish the next sample.

        The sub-steps' tip messages go out before the sample, in time order: the logger
        stamps the (unstamped) Float64 voltages with the latest tip stamp it took, so the
        sample of t_k must follow the tip of t_k. Publishing the sample first, to let the
        controller work while the tips go out, was at most 20 % faster here (noisy).
        """
        for _ in range(self.n_sub):
            self._step()
            self._publish_tip()
        done = bool(self.n_periods and self.steps >= self.n_periods * self.n_sub)
        if not done:
            self._publish_sample()
            if self.p['wait_for_controller']:
                self.waiting = True
                self.wait_since = time.monotonic()
        if done:
            self._publish_clock()
            self._finish()

    def _lockstep_timer(self) -> None:
        if self.finished:
            return
        if not self.p['wait_for_controller']:
            # Open loop: nothing paces the run; advance a few periods per callback.
            for _ in range(4):
                if not self.finished:
                    self._advance_period()
            return
        if not self.waiting:
            return
        if time.monotonic() - self.wait_since > self.p['lockstep_timeout']:
            self.lockstep_timeouts += 1
            self.last_cmd_sim_t = -math.inf  # trips the watchdog in the next step
            self.waiting = False
            self._advance_period()

    def _finish(self) -> None:
        self.finished = True
        self.wall_end = time.monotonic()
        if self.tick_timer is not None:
            self.tick_timer.cancel()
        self.get_logger().info(
            f'finished: t = {self.plant.t:.4f} s in {self.wall_end - self.wall_start:.3f} s wall')
        self.diag.publish_now()
        self.wants_exit = True

    def drain(self, executor) -> None:
        """Before exiting, let the subscribers acknowledge every sample (no lost tail)."""
        for pub in (self.pub_tip, self.pub_sensor, self.pub_state, self.pub_clock):
            if pub is not None:
                pub.wait_for_all_acked(Duration(seconds=5.0))

    # ------------------------------------------------------------------ diagnostics
    def _collect(self):
        now = time.monotonic()
        wall = ((self.wall_end or now) - self.wall_start) if self.wall_start else 0.0
        if self.watchdog_tripped:
            level, message = diag.WARN, 'watchdog: no command, holding 0 V'
        elif not self.started:
            level, message = diag.OK, 'waiting for peers'
        elif self.finished:
            level, message = diag.OK, 'finished'
        else:
            level, message = diag.OK, 'running'
        if self.watchdog_tripped:
            wd = 'tripped'
        elif self.last_cmd_sim_t is None:
            wd = 'waiting' if self.p['wait_for_controller'] else 'open_loop'
        else:
            wd = 'ok'
        ms = lambda s: s * 1e3  # noqa: E731
        return level, message, {
            'mode': self.p['mode'],
            'started': self.started,
            'finished': self.finished,
            'sim_time_s': self.plant.t,
            'wall_elapsed_s': wall,
            'sim_per_wall': self.plant.t / wall if wall > 0 else 0.0,
            'drift_s': self.drift_s,
            'max_abs_drift_s': self.max_abs_drift_s,
            'steps': self.steps,
            'step_rate_hz': self.step_meter.roll(),
            'tick_rate_hz': self.ticks.roll(),
            'overruns': self.pacer.overruns,
            'max_backlog_s': self.pacer.max_backlog_s,
            'slips': self.pacer.slips,
            'slipped_s': self.pacer.slipped_s,
            'commands': self.commands.total,
            'command_rate_hz': self.commands.roll(),
            'commands_clamped': self.clamped,
            'commands_rejected': self.rejected,
            'missed_commands': self.missed_commands,
            'caught_up_answered': self.catch_up.answered,
            'caught_up_held': self.catch_up.held,
            'lockstep_timeouts': self.lockstep_timeouts,
            'applied_voltage_V': self.u,
            'voltage_limit_V': self.voltage_limit,
            'watchdog': wd,
            'watchdog_trips': self.watchdog_trips,
            'latency_p50_ms': ms(self.latency.percentile(50)),
            'latency_p99_ms': ms(self.latency.percentile(99)),
            'latency_max_ms': ms(self.latency.max_s),
            'latency_samples': self.latency.count,
            'work_p50_ms': ms(self.work.percentile(50)),
            'work_p99_ms': ms(self.work.percentile(99)),
            'tip_m': float(self.plant.tip_displacement),
            'state_finite': bool(np.all(np.isfinite(self.plant.x))),
        }


def main(argv=None) -> int:
    """Run the plant node (``ros2 run smart_beam plant``); return the exit code."""
    code = run_node(lambda ctx: PlantNode(context=ctx), PLANT_NODE, argv)
    sys.exit(code)


if __name__ == '__main__':
    main()
