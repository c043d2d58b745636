"""
Honest summaries over ROS: a run that never settles says so, a settled one says when.

The logger's summary.json (``null``) and the bringup's printout (``> T s``), against the
offline simulation of the same run (lock-step is that simulation, message for message).
"""
import json

import pytest
from ros_harness import domain_id, offline_simulation, requires_ros  # noqa: F401

pytestmark = requires_ros


def test_an_open_loop_run_is_reported_not_settled(capsys, domain_id, tmp_path):
    """The open loop is still at 3.5 mm at 2.5 s: 'settling' was once the run's length."""
    from smart_beam.bringup import main
    out = tmp_path / 'open'
    code = main(['--mode', 'lockstep', '--open-loop', '--duration', '1.5',
                 '--domain-id', str(domain_id), '--out', str(out)])
    printed = capsys.readouterr().out
    assert code == 0, printed
    assert 'settling to 0.2 mm : > 1.5 s (not settled)' in printed.splitlines(), printed
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['settling_time_0p2mm_s'] is None and summary['duration_s'] == 1.5
    assert 'null' in (out / 'summary.json').read_text()


def test_a_closed_loop_run_reports_the_settling_time_of_the_offline_run(capsys, domain_id,
                                                                        tmp_path):
    from smart_beam.bringup import main
    out = tmp_path / 'closed'
    code = main(['--mode', 'lockstep', '--duration', '3', '--domain-id', str(domain_id),
                 '--out', str(out)])
    printed = capsys.readouterr().out
    assert code == 0, printed
    ref = offline_simulation(3.0).summary()['settling_time_0p2mm_s']
    assert ref is not None and 2.0 < ref < 2.9  # README: 2.38 s offline over 5 s
    summary = json.loads((out / 'summary.json').read_text())
    # The same samples as offline (test_ros_nodes asserts them to 1e-9): the same time.
    assert summary['settling_time_0p2mm_s'] == pytest.approx(ref, abs=1e-9)
    assert f'settling to 0.2 mm : {ref:.3f} s' in printed.splitlines(), printed


def test_a_second_run_in_the_same_directory_replaces_the_first_cleanly(capsys, domain_id,
                                                                       tmp_path):
    """A run that closed cleanly is replaced, never kept apart as one whose logger was killed."""
    from smart_beam.bringup import main
    out = tmp_path / 'again'
    for duration in ('0.5', '0.75'):
        code = main(['--mode', 'lockstep', '--duration', duration,
                     '--domain-id', str(domain_id), '--out', str(out)])
        assert code == 0, capsys.readouterr().out
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['duration_s'] == 0.75 and 'previous_run_interrupted' not in summary
    assert not list(out.glob('interrupted_*'))
    assert 'not closed' not in (out / 'logs' / 'logger.log').read_text()
