"""The comparison of the laws (`smart-beam compare`): its records, its bar, its limit columns."""

import json
import subprocess
import sys

import numpy as np
import pytest
from smart_beam_core.compare import (all_cases, BAR, compare, LAWS, limit_available, NOMINAL,
                                     RECORD_KEYS, settling_time, with_actuator_gain)
from smart_beam_core.plant import BeamPlant

LIMIT_MISSING = ('smart_beam_core.limit (issue 7 item 3, built on another branch) is not in '
                 'this tree: this test runs against it once it is merged')
requires_limit = pytest.mark.skipif(not limit_available(), reason=LIMIT_MISSING)

FEW = [c for c in all_cases() if c.name in (NOMINAL, 'noise_1pct', 'delay_1', 'gain_0.8')]


def test_settling_time_is_none_for_a_run_that_ends_outside_the_band():
    t = np.linspace(0.0, 1.0, 11)
    assert settling_time(t, np.full(11, 1e-3)) is None
    assert settling_time(t, np.zeros(11)) == 0.0
    tip = np.where(t < 0.45, 1e-3, 1e-5)
    assert settling_time(t, tip) == pytest.approx(0.4)
    tip[3] = np.nan   # a NaN is outside the band
    assert settling_time(t, tip) == pytest.approx(0.4)
    tip[-1] = np.nan
    assert settling_time(t, tip) is None


def test_cases_are_the_grid_and_the_four_extra_cases():
    cases = all_cases()
    assert len(cases) == 19 and sum(c.on_grid for c in cases) == 15
    extra = {c.name: c for c in cases if not c.on_grid}
    assert extra['noise_1pct'].noise_fraction == 0.01
    assert extra['delay_1'].extra_delay_periods == 1
    assert extra['gain_0.8'].actuator_gain_scale == 0.8
    assert extra['gain_1.2'].actuator_gain_scale == 1.2


def test_the_actuator_gain_scales_the_input_only(model):
    strong = with_actuator_gain(model, 1.2)
    np.testing.assert_array_equal(strong.B, 1.2 * model.B)
    np.testing.assert_array_equal(strong.A, model.A)
    np.testing.assert_array_equal(strong.C, model.C)


@pytest.fixture(scope='module')
def small():
    return compare(['dvf', 'modal_smc', 'smc_state'], FEW, duration=3.0, jobs=1)


def test_records_have_exactly_the_issues_keys_and_types(small):
    records = small['records']
    assert len(records) == 3 * len(FEW)
    types = {'law': str, 'sensor_only': bool, 'case': str, 'extra_delay_periods': int}
    for r in records:
        assert tuple(r) == RECORD_KEYS
        for key, value in r.items():
            if key in types:
                assert isinstance(value, types[key]), (key, value)
            elif value is not None:
                assert isinstance(value, float), (key, value)
    assert {(r['law'], r['case']) for r in records} == {(law, c.name) for law in
                                                        ('dvf', 'modal_smc', 'smc_state')
                                                        for c in FEW}
    by = {(r['law'], r['case']): r for r in records}
    assert by['smc_state', NOMINAL]['sensor_only'] is False
    assert by['dvf', 'delay_1']['extra_delay_periods'] == 1
    assert by['dvf', 'gain_0.8']['actuator_gain_scale'] == 0.8
    json.loads(json.dumps(small))   # plain JSON (no NaN, no numpy scalars)


def test_the_limit_columns_are_null_without_the_limit_and_say_so(small):
    if small['limit_available']:
        for r in small['records']:
            if r['limit_ratio'] is not None:
                assert r['limit_ratio'] == pytest.approx(
                    r['settling_time_0p2mm_s'] / r['limit_settling_time_0p2mm_s'], rel=1e-12)
    else:
        assert all(r['limit_settling_time_0p2mm_s'] is None and r['limit_ratio'] is None
                   for r in small['records'])
        assert any('limit' in n for n in small['notes'])


def test_the_metrics_are_those_of_the_run(model, ctrl_cfg, small):
    from smart_beam_core.experiment import simulate
    r = simulate(model, ctrl_cfg.replace(law='modal_smc'), 3.0, plant_dt=5e-4)
    rec = {(x['law'], x['case']): x for x in small['records']}['modal_smc', NOMINAL]
    # compare steps a period at a time (test below): equal to round-off.
    assert rec['tip_peak_2p4_2p6_mm'] == pytest.approx(r.summary()['tip_peak_2p4_2p6_mm'],
                                                       rel=1e-9)
    assert rec['settling_time_0p2mm_s'] == r.summary()['settling_time_0p2mm_s']
    last = r.t >= 2.0 - 1e-9
    assert rec['late_peak_mm'] == pytest.approx(np.max(np.abs(r.tip[last])) * 1e3, rel=1e-6)
    u_last = r.u_control[r.t_control >= 2.0 - 1e-9]
    assert rec['u_rms_last_s_V'] == pytest.approx(np.sqrt(np.mean(u_last ** 2)), rel=1e-6)


@pytest.fixture(scope='module')
def modal_smc_full():
    """Return the robust SMC on every case, 10 s (the bar's runs)."""
    return compare(['modal_smc'], duration=10.0, jobs=2)


def test_the_robust_smc_meets_the_bar_apart_from_the_limit(modal_smc_full):
    v = modal_smc_full['bar']['modal_smc']
    assert v['sensor_only']
    assert v['max_grid_late_peak_mm'] <= BAR['late_peak_mm']
    assert v['nominal_tip_peak_mm'] <= BAR['nominal_tip_peak_mm']
    assert v['extra_cases_bounded'] is True
    assert not v['grid_cases_never_settled']
    assert all(r['spectral_radius'] < 1.0 for r in modal_smc_full['records'])


@requires_limit
def test_the_robust_smc_settles_within_1p5_times_the_limit_on_the_whole_grid(modal_smc_full):
    v = modal_smc_full['bar']['modal_smc']
    assert v['worst_grid_ratio'] is not None and v['worst_grid_ratio'] <= BAR['limit_ratio']
    assert v['meets'] is True


@requires_limit
def test_the_limit_is_never_above_what_any_law_achieves():
    nominal_and_soft = [c for c in all_cases() if c.name in (NOMINAL, 'k0.8_d0.5', 'gain_0.8')]
    result = compare(list(LAWS), nominal_and_soft, duration=10.0, jobs=2)
    limits = {(x['stiffness_scale'], x['damping_scale'], x['actuator_gain_scale']): x
              for x in result['limits']}
    for r in result['records']:
        lim = limits[r['stiffness_scale'], r['damping_scale'], r['actuator_gain_scale']]
        if r['extra_delay_periods'] == 0 and r['noise_fraction'] == 0:
            if r['settling_time_0p2mm_s'] is not None:
                # One plant step (0.5 ms): the grid both settling times are measured on.
                assert lim['min_settling_time_0p2mm_s'] <= r['settling_time_0p2mm_s'] + 5e-4, r
            assert lim['min_tip_peak_2p4_2p6_mm'] <= r['tip_peak_2p4_2p6_mm'] * (1 + 1e-6), r


def _cli(*args, timeout=300):
    return subprocess.run([sys.executable, '-m', 'smart_beam_core', 'compare', *args],
                          capture_output=True, text=True, timeout=timeout)


def test_cli_writes_json_markdown_and_a_heat_map_per_metric(tmp_path):
    proc = _cli('--laws', 'dvf,modal_smc', '--duration', '2', '--json', '--no-limit',
                '--out', str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert len(result['records']) == 2 * 19
    assert json.loads((tmp_path / 'compare.json').read_text())['records'] == result['records']
    assert '| modal_smc |' in (tmp_path / 'compare.md').read_text()
    maps = sorted(p.name for p in tmp_path.glob('heatmap_*.png'))
    assert maps == sorted(f'heatmap_{k}.png' for k in ('settling_time_0p2mm_s', 'limit_ratio',
                                                       'tip_peak_2p4_2p6_mm', 'late_peak_mm',
                                                       'u_rms_last_s_V', 'spectral_radius'))
    assert '\r' not in proc.stderr   # no progress bar when stderr is not a terminal


def test_cli_names_a_bad_law_in_one_line():
    proc = _cli('--laws', 'dvf,pid', '--no-limit', timeout=60)
    assert proc.returncode == 2 and 'Traceback' not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "'pid' is not a law" in lines[0]


def test_compare_calls_the_limit_once_per_plant_as_its_contract_says(monkeypatch, model):
    """
    Check the calls of compare to the physical limit.

    The plumbing to :mod:`smart_beam_core.limit`, with a stand-in of its documented
    signature that records its calls (the real LP is tested on its own branch).
    """
    from dataclasses import dataclass
    import types

    calls = []

    @dataclass(frozen=True)
    class FakeLimit:
        min_tip_peak_2p4_2p6_mm: float
        min_settling_time_0p2mm_s: float
        inputs: dict

        def to_json(self):
            return {'min_tip_peak_2p4_2p6_mm': self.min_tip_peak_2p4_2p6_mm,
                    'min_settling_time_0p2mm_s': self.min_settling_time_0p2mm_s,
                    'inputs': self.inputs}

    def physical_limit(plant, *, period=0.0025, voltage_limit=200.0, duration=10.0,
                       plant_step=0.0005, window=(2.4, 2.6), band=2e-4, actuator_gain_scale=1.0):
        k = plant.K[0, 0] / model.K[0, 0]
        calls.append((round(k, 12), actuator_gain_scale, period, voltage_limit, duration,
                      plant_step))
        return FakeLimit(0.01, 1.0 + actuator_gain_scale, {})

    fake = types.ModuleType('smart_beam_core.limit')
    fake.physical_limit = physical_limit
    monkeypatch.setitem(sys.modules, 'smart_beam_core.limit', fake)
    cases = [c for c in all_cases() if c.name in (NOMINAL, 'k0.8_d1', 'delay_1', 'noise_1pct',
                                                  'gain_1.2')]
    result = compare(['dvf', 'modal_smc'], cases, duration=3.0, jobs=1)
    # Nominal (shared by noise and delay), x0.8 stiffness, nominal with x1.2 actuator gain.
    assert sorted(calls) == sorted([(1.0, 1.0, 0.0025, 200.0, 3.0, 0.0005),
                                    (0.8, 1.0, 0.0025, 200.0, 3.0, 0.0005),
                                    (1.0, 1.2, 0.0025, 200.0, 3.0, 0.0005)])
    assert result['limit_available'] and not result['notes']
    for r in result['records']:
        expected = 1.0 + r['actuator_gain_scale']
        assert r['limit_settling_time_0p2mm_s'] == expected
        if r['settling_time_0p2mm_s'] is not None:
            assert r['limit_ratio'] == r['settling_time_0p2mm_s'] / expected


@pytest.mark.parametrize('law,noise,delay', [('smc', 0.0, 0), ('smc_state', 0.0, 1),
                                             ('modal_smc', 0.025, 0), ('lqg', 0.025, 1)])
def test_the_period_stepper_is_simulate(model, ctrl_cfg, law, noise, delay):
    """``compare`` steps the plant a period at a time: the same run as simulate() to round-off."""
    from smart_beam_core.compare import PeriodStepper
    from smart_beam_core.control_law import DelayedLaw
    from smart_beam_core.controller import build_controller
    from smart_beam_core.experiment import simulate
    cfg = ctrl_cfg.replace(**LAWS[law])
    plant_model = build_beam_model_soft(model)
    ctl = build_controller(model, cfg)
    ctl = DelayedLaw(ctl, delay) if delay else ctl
    ref = simulate(model, cfg, 3.0, plant_dt=5e-4, controller=ctl,
                   plant=BeamPlant(plant_model, sensor_noise_std=noise, seed=3))
    t, tip, t_u, u = PeriodStepper(plant_model, 0.0025, 5e-4).run(ctl, 3.0, noise, 3)
    np.testing.assert_array_equal(t, ref.t)   # the same floats: windows select the same samples
    np.testing.assert_array_equal(t_u, ref.t_control)
    # Phi^5 x against five steps of Phi: round-off, amplified a little by the switching.
    assert np.max(np.abs(tip - ref.tip)) <= 1e-9 * np.max(np.abs(ref.tip))
    np.testing.assert_allclose(u, ref.u_control, rtol=0, atol=1e-7)


def build_beam_model_soft(model):
    from smart_beam_core.model import build_beam_model
    return build_beam_model(model.config, stiffness_scale=0.9, damping_scale=0.5)
