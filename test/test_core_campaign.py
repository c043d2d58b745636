"""
``smart-beam campaign`` (issue 18): tolerance file, samples, records, statistics, resumption.

Each figure is checked against an independent computation: a record against ``simulate`` of
a plant built here from the record's parameters, ``p_meets`` and its interval against a
direct count and the Wilson formula written out, the drivers against the correlation of
ranks, the limit against ``physical_limit`` of the plant.
"""

import csv
import dataclasses
import json
import math
import signal
import subprocess
import sys
import time

from conftest import CONFIG_DIR
import numpy as np
import pytest
from scipy.stats import rankdata
from smart_beam_core.campaign import campaign, resolve_campaign_laws
from smart_beam_core.compare_runner import LAWS
from smart_beam_core.config import ConfigError
from smart_beam_core.controller import build_controller
from smart_beam_core.experiment import simulate
from smart_beam_core.linear_loop import spectral_radius
from smart_beam_core.model import build_beam_model
from smart_beam_core.plant import BeamPlant
from smart_beam_core.tolerances import draw_sample, load_tolerances, PARAMETERS
import yaml

TOLERANCES = CONFIG_DIR / 'tolerances.yaml'
PLUGIN = 'smart_beam_core.examples.bandpass_damper:BandpassDamper'
SPEC = yaml.safe_load(TOLERANCES.read_text())['spec']


@pytest.fixture(scope='module')
def plan(model_cfg):
    return load_tolerances(TOLERANCES, model_cfg)


@pytest.fixture(scope='module')
def small(tmp_path_factory):
    """4 samples, 2 laws and the plug-in, 5 s runs, the limit on sample 0 only."""
    out = tmp_path_factory.mktemp('campaign')
    summary = campaign(4, 7, ['modal_smc', 'smc', PLUGIN], out=out, duration=5.0,
                       limit_samples=1, batch=3, scheduler='inline')
    with (out / 'campaign.csv').open() as f:
        rows = list(csv.DictReader(f))
    return summary, rows, out


def _value(text):
    if text == '':
        return None
    if text in ('true', 'false'):
        return text == 'true'
    try:
        return float(text)
    except ValueError:
        return text


# ----------------------------------------------------------------------------- tolerance file


def test_the_shipped_file_states_a_distribution_and_a_source_for_each_tolerance(plan):
    raw = yaml.safe_load(TOLERANCES.read_text())['parameters']
    assert list(raw) == plan.names
    # every physical parameter of beam.yaml a maker's tolerance applies to, and the noise
    assert set(plan.names) == set(PARAMETERS)
    for t in plan.tolerances:
        assert t.source and t.distribution in ('normal', 'uniform', 'lognormal')
        lo, hi = t.bounds()
        assert lo < t.nominal < hi or (t.parameter == 'sensor_noise_std' and lo == 0 < hi)


def _error(tmp_path, model_cfg, text):
    path = tmp_path / 'tol.yaml'
    path.write_text(text)
    with pytest.raises(ConfigError) as exc:
        load_tolerances(path, model_cfg)
    message = str(exc.value)
    assert '\n' not in message and message.startswith('tol.yaml: ')
    return message


ENTRY = 'distribution: normal, relative_sd: 0.02, source: a maker'


@pytest.mark.parametrize('text,expected', [
    ('parameters: {beam.thicknes: {%s}}' % ENTRY, 'parameters.beam.thicknes: unknown parameter'),
    ('parameters: {piezo.position: {%s}}' % ENTRY, 'not a tolerance here: the mesh'),
    ('parameters: {beam.width: {distribution: gauss, sd: 1.0e-4, source: x}}',
     "distribution: 'gauss'; allowed: normal, uniform, lognormal"),
    ('parameters: {beam.width: {distribution: normal, sd: 1.0e-4}}', 'source: missing'),
    ('parameters: {beam.width: {distribution: normal, sd: 1.0e-4, relative_sd: 0.1, '
     'source: x}}', 'give exactly one of sd, relative_sd'),
    ('parameters: {beam.width: {distribution: normal, relative_sd: 0.5, source: x}}',
     'draws reach -0.0165 m; allowed > 0 m'),
    ('parameters: {beam.width: {distribution: uniform, low: 0.03, source: x}}',
     'high: missing'),
    ('parameters: {beam.width: {distribution: normal, sd: -1, source: x}}',
     'sd: -1 is out of range; allowed > 0'),
    ('parameters: {sensor_noise_std: {distribution: lognormal, sigma: 0.3, source: x}}',
     'the nominal value is 0'),
    ('spec: {settling_time: 2.0}\nparameters: {beam.width: {%s}}' % ENTRY,
     'spec.settling_time: unknown key'),
    ('parameters: {}', 'parameters: missing'),
    ('parameters: [1, 2', 'not valid YAML'),
])
def test_a_bad_tolerance_file_is_one_line_naming_file_key_and_value(
        tmp_path, model_cfg, text, expected):
    assert expected in _error(tmp_path, model_cfg, text)


def test_the_cli_says_a_bad_tolerance_file_in_one_line(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('parameters: {beam.width: {distribution: normal, sd: 1.0e-4}}\n')
    proc = subprocess.run([sys.executable, '-m', 'smart_beam_core', 'campaign', '--samples', '2',
                           '--tolerances', str(bad), '--out', str(tmp_path / 'c'),
                           '--scheduler', 'inline'],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        'smart-beam campaign: error: bad.yaml: parameters.beam.width.source: missing; say '
        'where the figure comes from']


def test_a_sample_depends_on_its_seed_only_and_stays_within_its_tolerances(plan):
    a = [draw_sample(plan, s) for s in (5, 6, 7)]
    b = [draw_sample(plan, s) for s in (7, 6, 5)][::-1]
    assert a == b and a[0] != a[1]
    draws = [draw_sample(plan, s) for s in range(200)]
    for t in plan.tolerances:
        lo, hi = t.bounds()
        x = np.array([d[t.parameter] for d in draws])
        assert np.all((x >= lo) & (x <= hi)), t.parameter
        if t.distribution == 'normal':   # mean and sd of the truncated normal, loosely
            assert abs(x.mean() - t.nominal) < 4 * t.a / math.sqrt(200)
            assert 0.7 * t.a < x.std() < 1.1 * t.a


# ----------------------------------------------------------------------------- the records


def _plant_of(row, model_cfg):
    """Build the sample's beam here from the CSV row (not with the campaign's code)."""
    beam = {k.split('.')[1]: float(row[k]) for k in row if k.startswith('beam.')}
    piezo = {k.split('.')[1]: float(row[k]) for k in row if k.startswith('piezo.')}
    scale = beam['length'] / model_cfg.beam.length
    piezo.update(position=model_cfg.piezo.position * scale, length=model_cfg.piezo.length * scale)
    cfg = dataclasses.replace(model_cfg, beam=dataclasses.replace(model_cfg.beam, **beam),
                              piezo=dataclasses.replace(model_cfg.piezo, **piezo),
                              alpha=float(row['damping.alpha']), beta=float(row['damping.beta']))
    return build_beam_model(cfg)


def test_every_record_is_simulate_of_its_plant(small, model_cfg, model, ctrl_cfg):
    """Each (sample, law) row against simulate() of the plant built from the row's values."""
    summary, rows, _ = small
    assert len(rows) == 4 * 3 and summary['samples'] == 4 and summary['seed'] == 7
    for row in rows:
        law = row['law']
        cfg = ctrl_cfg.replace(**(LAWS[law] if law in LAWS else {'law': PLUGIN}))
        plant_model = _plant_of(row, model_cfg)
        assert int(row['seed']) == 7 + int(row['index'])
        ref = simulate(model, cfg, 5.0, plant_dt=5e-4, controller=build_controller(model, cfg),
                       plant=BeamPlant(plant_model, sensor_noise_std=float(row['sensor_noise_std']),
                                       seed=int(row['seed'])))
        s = ref.summary()
        if s['settling_time_0p2mm_s'] is None:
            assert row['settling_time_0p2mm_s'] == ''
        else:
            assert float(row['settling_time_0p2mm_s']) == pytest.approx(
                s['settling_time_0p2mm_s'], abs=1e-9)
        assert float(row['tip_peak_2p4_2p6_mm']) == pytest.approx(s['tip_peak_2p4_2p6_mm'],
                                                                  rel=1e-9)
        last = ref.t >= 4.0 - 1e-9
        assert float(row['late_peak_mm']) == pytest.approx(
            np.max(np.abs(ref.tip[last])) * 1e3, rel=1e-7, abs=1e-12)
        rho = spectral_radius(plant_model, build_controller(model, cfg))
        assert float(row['spectral_radius']) == pytest.approx(rho, abs=1e-9)
        meets = (s['settling_time_0p2mm_s'] is not None
                 and s['settling_time_0p2mm_s'] <= SPEC['settling_time_s']
                 and s['tip_peak_2p4_2p6_mm'] <= SPEC['tip_peak_2p4_2p6_mm']
                 and np.max(np.abs(ref.tip[last])) * 1e3 <= SPEC['late_peak_mm'] and rho < 1)
        assert (row['meets'] == 'true') == meets


def test_the_limit_and_the_ratio_are_those_of_the_samples_plant(small, model_cfg):
    from smart_beam_core.limit import physical_limit

    summary, rows, _ = small
    assert summary['limit_samples'] == 1 and 'first 1 samples' in summary['limit_subsample_reason']
    row = next(r for r in rows if r['index'] == '0' and r['law'] == 'modal_smc')
    lim = physical_limit(_plant_of(row, model_cfg), duration=5.0)
    assert float(row['limit_settling_time_0p2mm_s']) == lim.min_settling_time_0p2mm_s
    assert float(row['settling_ratio']) == pytest.approx(
        float(row['settling_time_0p2mm_s']) / lim.min_settling_time_0p2mm_s, rel=1e-12)
    assert all(r['settling_ratio'] == '' for r in rows if r['index'] != '0')


def test_p_meets_and_its_wilson_interval_from_a_direct_count(small):
    summary, rows, _ = small
    z = 1.959963984540054
    for law, s in summary['laws'].items():
        n = sum(r['law'] == law for r in rows)
        k = sum(r['law'] == law and r['meets'] == 'true' for r in rows)
        p = k / n
        centre = (p + z * z / (2 * n)) / (1 + z * z / n)
        half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
        assert (s['samples'], s['meets'], s['p_meets']) == (n, k, p)
        assert s['ci95'] == pytest.approx([centre - half, centre + half], abs=1e-12)


def test_the_drivers_are_rank_correlations_with_the_settling_time(small, plan):
    summary, rows, _ = small
    for law, s in summary['laws'].items():
        mine = [r for r in rows if r['law'] == law]
        settle = [math.inf if r['settling_time_0p2mm_s'] == '' else
                  float(r['settling_time_0p2mm_s']) for r in mine]
        got = {d['parameter']: d['rank_correlation'] for d in s['drivers']}
        assert set(got) == set(plan.names)
        for name in plan.names:
            x = [float(r[name]) for r in mine]
            expected = np.corrcoef(rankdata(x), rankdata(settle))[0, 1]
            assert got[name] == pytest.approx(expected, abs=1e-12)
        values = [abs(d['rank_correlation']) for d in s['drivers']]
        assert values == sorted(values, reverse=True)


def test_the_worst_samples_rerun_with_simulate(small, model_cfg, ctrl_cfg):
    """The rerun command of a worst sample prints the campaign's settling time and peak."""
    summary, _, out = small
    worst = summary['laws']['modal_smc']['worst'][0]
    assert set(draw_sample(load_tolerances(TOLERANCES, model_cfg), worst['seed'])) <= set(worst)
    words = worst['rerun'].split()
    assert words[:2] == ['smart-beam', 'simulate'] and '--plant-beam' in words
    words[words.index('--duration') + 1] = '5'
    proc = subprocess.run([sys.executable, '-m', 'smart_beam_core', *words[1:], '--json'],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout)
    assert got['settling_time_0p2mm_s'] == pytest.approx(worst['settling_time_0p2mm_s'],
                                                         abs=1e-9)
    assert got['tip_peak_2p4_2p6_mm'] == pytest.approx(worst['tip_peak_2p4_2p6_mm'], rel=1e-9)


def test_outputs_and_the_json_of_the_issue(small):
    summary, _, out = small
    for name in ('campaign.csv', 'campaign.json', 'settling_ratio_hist.png', 'failure_map.png'):
        assert (out / name).is_file()
    assert set(summary['laws']) == {'modal_smc', 'smc', 'bandpass_damper'}
    assert summary['beam_s_per_cpu_s'] > 0
    for s in summary['laws'].values():
        assert {'p_meets', 'ci95', 'settling_ratio_median', 'settling_ratio_p95', 'worst',
                'drivers'} <= set(s)
        assert {'parameter', 'rank_correlation'} <= set(s['drivers'][0])
        assert 'settling_ratio' in s['worst'][0] and 'beam.youngs_modulus' in s['worst'][0]
    stored = json.loads((out / 'campaign.json').read_text())
    assert stored['laws']['smc']['p_meets'] == summary['laws']['smc']['p_meets']


def test_every_law_by_default_includes_the_plug_in_laws(ctrl_cfg):
    assert list(resolve_campaign_laws(None, ctrl_cfg))[:len(LAWS)] == list(LAWS)
    with_plugin = resolve_campaign_laws(None, ctrl_cfg.replace(law=PLUGIN))
    assert 'bandpass_damper' in with_plugin and set(LAWS) <= set(with_plugin)


# ----------------------------------------------------------------------------- long work


def test_a_rerun_continues_and_another_seed_is_refused(small):
    summary, rows, out = small
    again = campaign(5, 7, ['modal_smc', 'smc', PLUGIN], out=out, duration=5.0,
                     limit_samples=1, batch=3, scheduler='inline', figures=False)
    assert again['tasks_run'] == 3            # sample 4 of each law; nothing else again
    with (out / 'campaign.csv').open() as f:
        new = [r for r in csv.DictReader(f) if r['index'] != '4']
    assert new == rows
    with pytest.raises(ConfigError, match='holds a campaign with another seed'):
        campaign(4, 8, ['modal_smc'], out=out, duration=5.0, scheduler='inline')


def test_the_progress_bars_show_rate_and_time_left(tmp_path, capsys):
    campaign(2, 0, ['dvf'], out=tmp_path, duration=3.0, limit_samples=1, batch=1,
             scheduler='inline', progress=True, figures=False)
    err = capsys.readouterr().err
    assert 'limits' in err and 'runs' in err and '2/2' in err
    assert '<' in err and ('run/s' in err or 's/run' in err)   # tqdm: elapsed<left, rate


def _wait_for(predicate, timeout):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.05)
    return False


def test_ctrl_c_keeps_what_is_done_and_the_same_command_continues(tmp_path):
    out = tmp_path / 'c'
    cmd = [sys.executable, '-m', 'smart_beam_core', 'campaign', '--samples', '3', '--laws',
           'dvf', '--duration', '3', '--batch', '1', '--out', str(out), '--scheduler', 'inline',
           '--no-figures', '--json']
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert _wait_for(lambda: len(list((out / 'parts').glob('limits-*.json'))) >= 1, 120)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    parts = sorted(p.name for p in (out / 'parts').glob('*.json'))
    assert proc.returncode == 130, err
    assert 'interrupted' in err and 'run the same command again to continue' in err
    assert 1 <= len(parts) < 6
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert summary['tasks_run'] == 6 - len(parts)
    fresh = subprocess.run(cmd[:cmd.index('--out') + 1] + [str(tmp_path / 'fresh')]
                           + cmd[cmd.index('--out') + 2:], capture_output=True, text=True,
                           timeout=300)
    assert fresh.returncode == 0, fresh.stderr
    assert (out / 'campaign.csv').read_text() == (tmp_path / 'fresh' / 'campaign.csv').read_text()
