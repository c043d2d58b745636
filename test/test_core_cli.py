"""The smart-beam CLI: design and simulate, as a user runs them."""

import csv
import json
import re
import subprocess
import sys

from conftest import CONFIG_DIR
import numpy as np
import pytest
from smart_beam_core import paper


def run_cli(*args, timeout=300):
    proc = subprocess.run([sys.executable, '-m', 'smart_beam_core', *args], capture_output=True,
                          text=True, timeout=timeout)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_design_json_has_the_tables():
    d = json.loads(run_cli('design', '--json'))
    f = d['natural_frequencies_hz']
    assert len(f) == 12 and f == sorted(f) and f[0] == pytest.approx(11.878, rel=1e-4)
    assert len(d['open_loop_eigenvalues']) == 24 and len(d['closed_loop_eigenvalues']) == 24
    hsv = d['hankel_singular_values']
    assert len(hsv) == 24 and hsv == sorted(hsv, reverse=True)
    assert d['G'] == [4.5552, -2.5701]
    # R^C and R^O as condition (72) defines them on the eigenvalues printed beside them
    # (smallest |real part|, the structural zero of A + BH left out), and the paper's values
    # (tolerances as in test_core_paper_tables.py).
    ol = np.array([complex(*z) for z in d['open_loop_eigenvalues']])
    cl = np.array([complex(*z) for z in d['closed_loop_eigenvalues']])
    nonzero = np.delete(cl, np.argmin(np.abs(cl)))
    assert d['RO'] == pytest.approx(np.min(np.abs(ol.real)), rel=1e-12)
    assert d['RC'] == pytest.approx(np.min(np.abs(nonzero.real)), rel=1e-12)
    assert d['RO'] == pytest.approx(paper.PAPER_RO, rel=1e-5)
    assert d['RC'] == pytest.approx(paper.PAPER_RC, rel=3e-3)


def _table_rows(text, title):
    """Rows of one table of the design report: (index, model, paper or None, rest of line)."""
    block = text.split(title, 1)[1].split('\n\n', 1)[0].splitlines()[2:]
    rows = []
    for line in block:
        fields = line.split(maxsplit=4)
        paper_value = float(fields[2]) if len(fields) > 2 else None
        rows.append((int(fields[0]), float(fields[1]), paper_value, ' '.join(fields[3:])))
    return rows


def test_design_text_shows_paper_values_beside_the_model():
    out = run_cli('design')
    d = json.loads(run_cli('design', '--json'))
    # Each printed value is the design's to the 5 significant digits printed (5e-5), beside
    # the paper's printed value.
    f = _table_rows(out, 'Table 2')
    assert [r[0] for r in f] == list(range(1, 13))
    np.testing.assert_allclose([r[1] for r in f], d['natural_frequencies_hz'], rtol=5e-5)
    assert [r[2] for r in f[:4]] == list(paper.TABLE2_FREQUENCIES_HZ)
    assert all(r[2] is None for r in f[4:])
    assert [('typo' in r[3]) for r in f] == [i == 3 for i in range(12)]
    assert '376.77 Hz' in f[3][3]  # the value Table 4's pair gives
    hsv = _table_rows(out, 'Table 3')
    assert [r[0] for r in hsv] == list(range(1, 25))
    np.testing.assert_allclose([r[1] for r in hsv], d['hankel_singular_values'], rtol=5e-5)
    assert [r[2] for r in hsv[:14]] == list(paper.TABLE3_HANKEL_SINGULAR_VALUES)
    assert 'Table 4' in out
    m = re.search(r'R\^C = (\S+) \(paper (\S+)\),\s+R\^O = (\S+) \(paper (\S+)\)', out)
    assert m, out
    assert float(m[1]) == pytest.approx(d['RC'], rel=5e-5) and float(m[2]) == paper.PAPER_RC
    assert float(m[3]) == pytest.approx(d['RO'], rel=5e-5) and float(m[4]) == paper.PAPER_RO


def test_simulate_json_and_files(tmp_path):
    out = json.loads(run_cli('simulate', '--json', '--feedback', 'state', '--switching', 'atan',
                             '--out', str(tmp_path)))
    for key in ('tip_peak_2p4_2p6_mm', 'settling_time_0p2mm_s', 'u_rms_4_5_V',
                'saturation_fraction'):
        assert key in out
    assert out['tip_peak_2p4_2p6_mm'] <= 0.25
    names = {p.name for p in tmp_path.iterdir()}
    assert {'closed_loop.csv', 'open_loop.csv', 'tip.png', 'voltage.png', 'sliding_variable.png',
            'bode.png'} <= names
    with open(tmp_path / 'closed_loop.csv') as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 10001 and float(rows[0]['tip_displacement_m']) == pytest.approx(0.015)


def test_simulate_open_loop(tmp_path):
    out = json.loads(run_cli('simulate', '--json', '--open-loop', '--no-figures', '--out',
                             str(tmp_path)))
    assert 3.3 <= out['tip_peak_2p4_2p6_mm'] <= 3.7 and out['saturation_fraction'] == 0.0


def test_bad_option_is_a_usage_error():
    proc = subprocess.run([sys.executable, '-m', 'smart_beam_core', 'simulate', '--period', '-1'],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and 'allowed > 0' in proc.stderr and 'Traceback' not in proc.stderr


def test_robustness_takes_a_controller_file_and_names_a_bad_one(tmp_path):
    bad = tmp_path / 'controller_bad.yaml'
    text = (CONFIG_DIR / 'controller.yaml').read_text().replace('mode_process_noise: [',
                                                                'mode_process_noise: [-1.0, ')
    bad.write_text(text)
    proc = subprocess.run([sys.executable, '-m', 'smart_beam_core', 'robustness', '--controller',
                           str(bad)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and 'Traceback' not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and 'controller_bad.yaml: observer.mode_process_noise:' in lines[0]
    assert 'negative entry -1.0' in lines[0]


def test_simulate_with_a_disturbance_schedule(tmp_path):
    schedule = tmp_path / 'tap.csv'
    schedule.write_text('t_s,tip_force_N,tip_impulse_Ns\n0.5,0.5,0.004\n1.0,0,0\n')
    run_cli('simulate', '--json', '--no-figures', '--duration', '1.5', '--disturbance',
            str(schedule), '--out', str(tmp_path))
    with open(tmp_path / 'closed_loop.csv') as f:
        rows = list(csv.DictReader(f))
    force = [float(r['tip_force_N']) for r in rows]
    assert force[999] == 0.0 and force[1000] == 0.5 and force[2000] == 0.0  # 0.5 ms steps
    schedule.write_text('t_s,tip_force_N\n0.5,inf\n')
    proc = subprocess.run([sys.executable, '-m', 'smart_beam_core', 'simulate', '--no-figures',
                           '--disturbance', str(schedule), '--out', str(tmp_path)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and 'tap.csv: row 1: tip_force_N' in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
