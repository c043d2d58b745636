"""Integration tests of the ROS 2 node suite: real processes over real DDS.

Faults (controller killed, plant restarted, garbage, bad parameters, a killed logger) are
in test_ros_faults.py. Each test leases its own ROS domain, starts the nodes it needs as subprocesses, and
observes them through a probe node in its own rclpy context (see ros_harness.py). Waits
are "until n messages arrive, within a generous timeout": this VM stalls for tens of ms.
"""
import json
import math
import pathlib
import signal
import time

import numpy as np
import pytest
import yaml

from ros_harness import (domain_id, node_logs, offline_simulation, probe,  # noqa: F401
                         realtime_bar, requires_ros, supervisor, status_where, values)

pytestmark = requires_ros

# Parameters of nodes started alone (no peers to wait for).
ALONE = {'wait_for_controller': False, 'wait_for_logger': False}


def _bringup(capsys, *args):
    from smart_beam.bringup import main
    code = main(list(args) + ['--json'])
    out = capsys.readouterr().out
    return code, json.loads(out) if out.strip().startswith('{') else out


def test_controller_answers_a_sensor_sample(supervisor, probe):
    from std_msgs.msg import Float64
    supervisor.start('controller', {'mode': 'lockstep', 'feedback': 'observer'})
    pub = probe.publisher('sensor_voltage', Float64)
    answers = probe.subscribe('actuator_voltage', Float64)
    sliding = probe.subscribe('sliding_variable', Float64)
    assert probe.spin_until(lambda: pub.get_subscription_count() >= 1 and
                            len(probe.node.get_publishers_info_by_topic(
                                '/smart_beam/actuator_voltage')) >= 1, 60.0), \
        node_logs(supervisor)
    probe.spin_for(0.5)  # let the controller's side of the match settle
    samples = [2.5, 1.0, -0.5, float('nan'), 0.2]
    for i, y in enumerate(samples):
        pub.publish(Float64(data=y))
        assert probe.spin_until(lambda: len(answers) > i, 20.0), node_logs(supervisor)
    u = [m.data for _, m in answers]
    assert len(u) == len(samples)
    assert all(math.isfinite(v) and abs(v) <= 200.0 for v in u)
    assert u[3] == u[2], 'a NaN sample is answered by holding the last command'
    assert probe.spin_until(lambda: len(sliding) >= 4, 10.0)  # one s per valid sample


def test_a_realtime_controller_answers_the_first_sample_of_a_restarted_run(supervisor, probe):
    """The plant publishes each sample before its /clock. At a restart the new run's t = 0
    sample therefore arrives before the /clock that shows the restart, and the controller
    must answer it after its reset, as it answered t = 0 of the first run (it used to drop
    it, and the restarted run's first command came one period late)."""
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64

    from smart_beam.interfaces import time_from_seconds
    supervisor.start('controller', {'mode': 'realtime', 'feedback': 'observer'})
    diag = probe.diagnostics()
    y = probe.publisher('sensor_voltage', Float64)
    clock = probe.publisher('/clock', Clock)
    answers = probe.subscribe('actuator_voltage', Float64)
    assert probe.spin_until(lambda: y.get_subscription_count() >= 1 and
                            clock.get_subscription_count() >= 1 and
                            len(probe.node.get_publishers_info_by_topic(
                                '/smart_beam/actuator_voltage')) >= 1, 60.0), \
        node_logs(supervisor)
    probe.spin_for(0.5)

    def sample_then_clock(value, t_s):
        n = len(answers)
        y.publish(Float64(data=value))
        probe.spin_for(0.2)  # the sample is in before its clock, as from the plant
        sec, nanosec = time_from_seconds(t_s)
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = sec, nanosec
        clock.publish(msg)
        assert probe.spin_until(lambda: len(answers) > n, 10.0), (t_s, node_logs(supervisor))
        return answers[-1][1].data
    first = sample_then_clock(1.5, 0.0)
    sample_then_clock(0.7, 0.0025)
    again = sample_then_clock(1.5, 0.0)  # the plant restarted
    assert again == first, 'the reset observer answers the same first sample alike'
    assert status_where(probe, diag, 'controller', lambda v: int(v['restarts']) == 1, 10.0)


def test_plant_clamps_and_rejects_commands_and_validates_runtime_parameters(supervisor, probe):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    from std_msgs.msg import Float64, Float64MultiArray
    # A long watchdog window: this test is about clamping, and a stall of the test process
    # > 20 ms between its commands would otherwise put 0 V in the statuses it reads.
    supervisor.start('plant', dict(ALONE, publish_state=True, watchdog_periods=400.0))
    diag = probe.diagnostics()
    states = probe.subscribe('state', Float64MultiArray)
    cmd = probe.publisher('actuator_voltage', Float64)
    assert probe.spin_until(lambda: len(states) > 50 and cmd.get_subscription_count() >= 1,
                            60.0), node_logs(supervisor)
    probe.spin_for(0.3)
    bad = [1e6, -1e6, float('nan'), float('inf'), -float('inf')]
    t_end = time.monotonic() + 2.5
    while time.monotonic() < t_end:  # hold +1e6 V with garbage mixed in, for > 1 diag period
        for v in bad + [1e6]:
            cmd.publish(Float64(data=v))
        probe.spin_for(0.01)
    st = status_where(probe, diag, 'plant',
                       lambda v: int(v['commands_clamped']) >= 100 and
                       int(v['commands_rejected']) >= 150, 20.0)
    assert st is not None, node_logs(supervisor)
    seen = [values(s) for _, s in diag if s.name == 'smart_beam/plant']
    assert all(abs(float(v['applied_voltage_V'])) <= 200.0 for v in seen)
    assert any(float(v['applied_voltage_V']) == 200.0 for v in seen), seen[-1]
    assert all(v['state_finite'] == 'True' for v in seen)
    assert all(np.all(np.isfinite(m.data)) for _, m in states)

    # Runtime parameters: an invalid value is refused with a reason, a valid one is taken.
    client = probe.node.create_client(SetParameters, '/smart_beam/plant/set_parameters')
    assert client.wait_for_service(timeout_sec=30.0)

    def set_param(name, value):
        req = SetParameters.Request(parameters=[Parameter(name=name, value=ParameterValue(
            type=ParameterType.PARAMETER_DOUBLE, double_value=value))])
        fut = client.call_async(req)
        assert probe.spin_until(fut.done, 30.0)
        return fut.result().results[0]
    refused = set_param('watchdog_periods', -3.0)
    assert not refused.successful and 'watchdog_periods' in refused.reason
    assert set_param('watchdog_periods', 8.0).successful
    read_only = set_param('plant_step', 0.001)
    assert not read_only.successful


def test_lockstep_run_matches_the_offline_simulation_and_the_bag_is_complete(
        capsys, domain_id, tmp_path):
    from rosbags.highlevel import AnyReader

    from smart_beam.recorder import read_csv
    out = tmp_path / 'run'
    code, summary = _bringup(capsys, '--mode', 'lockstep', '--duration', '2.5',
                             '--domain-id', str(domain_id), '--out', str(out))
    assert code == 0, summary
    assert summary['gaps'] == 0 and summary['missing_samples'] == 0
    for key in ('tip_peak_2p4_2p6_mm', 'settling_time_0p2mm_s', 'u_rms_4_5_V',
                'saturation_fraction', 'gaps'):
        assert key in summary

    ref = offline_simulation(2.5)
    log = read_csv(out / 'log.csv')
    t = np.array(log['tip_displacement']['t'])
    tip = np.array(log['tip_displacement']['value'])
    assert t.shape == ref.t.shape  # every plant step, t = 0 included
    np.testing.assert_allclose(t, ref.t, rtol=0, atol=1e-9)
    scale = np.max(np.abs(ref.tip))
    assert np.max(np.abs(tip - ref.tip)) <= 1e-9 * scale
    u = np.array(log['actuator_voltage']['value'])
    np.testing.assert_allclose(u, ref.u_control, rtol=1e-9, atol=1e-9 * 200)
    y = np.array(log['sensor_voltage']['value'])
    np.testing.assert_allclose(y, ref.sensor_voltage[:-1:5], rtol=1e-9, atol=1e-12)
    # The logger stamps the (unstamped) Float64 messages with the sim time of their sample.
    for topic in ('sensor_voltage', 'actuator_voltage', 'sliding_variable'):
        np.testing.assert_allclose(log[topic]['t'], ref.t_control, rtol=0, atol=1e-9,
                                   err_msg=topic)

    # The logger was stopped with SIGINT by the bringup: the bag is complete and readable.
    with AnyReader([out / 'bag']) as reader:
        counts = {c.topic.rsplit('/', 1)[-1]: c.msgcount for c in reader.connections}
        z = np.array([reader.deserialize(raw, c.msgtype).point.z
                      for c, _, raw in reader.messages()
                      if c.topic.endswith('/tip_displacement')])
    assert counts == {k: len(v['t']) for k, v in log.items()}
    np.testing.assert_array_equal(z, tip)
    for fig in ('tip.png', 'voltage.png', 'sliding.png'):
        assert (out / fig).stat().st_size > 1000


@realtime_bar
def test_realtime_run_with_observer_feedback_suppresses_the_vibration(capsys, domain_id, tmp_path):
    from smart_beam.recorder import read_csv, sim_wall_drift
    out = tmp_path / 'run'
    code, summary = _bringup(capsys, '--duration', '3', '--feedback', 'observer',
                             '--domain-id', str(domain_id), '--out', str(out))
    assert code == 0, summary
    assert summary['tip_peak_2p4_2p6_mm'] <= 0.3, summary
    assert summary['samples']['tip_displacement'] == 6001 and summary['gaps'] == 0
    tip = read_csv(out / 'log.csv')['tip_displacement']
    drift, elapsed = sim_wall_drift(tip['t'], tip['wall'])
    assert elapsed > 2.0
    assert abs(drift) <= 0.01 * elapsed, (drift, elapsed)


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_logger_closes_csv_and_bag_cleanly_on_a_signal_mid_run(supervisor, probe, tmp_path, signum):
    from rosbags.highlevel import AnyReader

    from smart_beam.recorder import CSV_HEADER, read_csv
    out = tmp_path / 'log'
    logger = supervisor.start('logger', {'output_dir': str(out), 'drain_timeout': 1.0})
    supervisor.start('plant', {'wait_for_controller': False})
    diag = probe.diagnostics()
    busy = status_where(probe, diag, 'logger', lambda v: int(v['tip_samples']) > 1500, 60.0)
    assert busy is not None, node_logs(supervisor)
    logger.send_signal(signum)  # the plant is still publishing
    assert logger.wait(60.0) == 0, node_logs(supervisor)

    text = (out / 'log.csv').read_text()
    assert text.endswith('\n') and text.splitlines()[0] == ','.join(CSV_HEADER)
    log = read_csv(out / 'log.csv')
    rows = sum(len(v['t']) for v in log.values())
    assert rows == len(text.splitlines()) - 1  # every line parses
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['csv_rows'] == rows == summary['bag_messages']
    assert summary['gaps'] == 0
    with AnyReader([out / 'bag']) as reader:
        counts = {c.topic.rsplit('/', 1)[-1]: c.msgcount for c in reader.connections if c.msgcount}
        n_read = sum(1 for _ in reader.messages())
    assert counts == {k: len(v['t']) for k, v in log.items()}
    assert n_read == rows
    meta = yaml.safe_load((out / 'bag' / 'metadata.yaml').read_text())
    assert meta['rosbag2_bagfile_information']['custom_data']['closed'] == 'true'
    assert meta['rosbag2_bagfile_information']['message_count'] == rows
    assert pathlib.Path(out / 'tip.png').exists()
