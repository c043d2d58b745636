"""
Benchmark: exact-discretisation closed loop against scipy's solve_ivp, in the same run.

5 s of beam time at a 2.5 ms hold with the observer-based SMC. The baseline is how a user
would write it without exact discretisation: ``solve_ivp(method="LSODA")`` restarted at every
hold with the held voltage. Prints wall times, their ratio, the real-time factor and the cost
of one plant step; the figures of record go in src/smart_beam/doc/benchmarks.md.

Beside it the batched run (:mod:`.batch`): ``batch`` plants (stiffness x0.9-1.1, damping
x0.5-2, one law designed on the nominal model) released together on the 0.5 ms plant-step grid
of ``compare`` and ``campaign``, in beam-seconds per CPU-second (``time.process_time``, the
building of the plants' matrices included) beside the single run's.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from scipy.integrate import solve_ivp

from .cli_args import UsageError
from .config import default_config_path, load_controller_config, load_model_config
from .constants import PLANT_STEP_S
from .controller import build_controller
from .experiment import simulate
from .model import build_beam_model


def _lsoda_closed_loop(model, cfg, duration: float, rtol: float, atol: float):
    controller = build_controller(model, cfg)
    A, b, c = model.A, model.B.ravel(), model.C.ravel()
    x = model.x0.copy()
    n = round(duration / cfg.period)
    tips = np.empty(n + 1)
    tips[0] = model.tip_row @ x
    for k in range(n):
        u = controller.update(sensor_voltage=float(c @ x)).voltage
        sol = solve_ivp(lambda t, x: A @ x + b * u, (k * cfg.period, (k + 1) * cfg.period), x,
                        method='LSODA', rtol=rtol, atol=atol)
        x = sol.y[:, -1]
        tips[k + 1] = model.tip_row @ x
    return tips


def batch_benchmark(model_cfg, model, cfg, duration: float, batch: int) -> dict:
    """Release ``batch`` mismatched plants together under one law; CPU time and throughput."""
    from .batch import BatchPlants

    stiffness = np.linspace(0.9, 1.1, batch)
    damping = np.geomspace(0.5, 2.0, batch)[::-1]
    law = build_controller(model, cfg)
    c0, w0 = time.process_time(), time.perf_counter()
    plants = BatchPlants([build_beam_model(model_cfg, stiffness_scale=k, damping_scale=d)
                          for k, d in zip(stiffness, damping)], cfg.period, PLANT_STEP_S)
    c1 = time.process_time()
    plants.run(law, duration)
    c2, w2 = time.process_time(), time.perf_counter()
    return {
        'batch_size': batch,
        'batch_plant_step_s': PLANT_STEP_S,
        'batch_wall_s': w2 - w0,
        'batch_cpu_s': c2 - c0,
        'batch_build_cpu_s': c1 - c0,
        'batch_beam_s_per_cpu_s': batch * duration / (c2 - c0),
    }


def run_benchmark(duration: float = 5.0, repeats: int = 3, rtol: float = 1e-8,
                  atol: float = 1e-12, batch: int = 200) -> dict:
    """
    Time both loops and the batch.

    The exact loop best of ``repeats``, the baseline once (it is slow), the batch of
    ``batch`` plants once (0: not run).
    """
    model = build_beam_model(load_model_config(default_config_path('beam.yaml')))
    cfg = load_controller_config(default_config_path('controller.yaml')).replace(
        feedback='observer')
    best = best_cpu = float('inf')
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        res = simulate(model, cfg, duration, plant_dt=cfg.period)
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    # The plant step alone, without controller and logging.
    from .plant import BeamPlant

    plant = BeamPlant(model)
    plant.step(0.0, cfg.period)
    steps = 20000
    t0 = time.perf_counter()
    for _ in range(steps):
        plant.step(1.0, cfg.period)
    us_per_step = (time.perf_counter() - t0) / steps * 1e6
    t0 = time.perf_counter()
    tips_ref = _lsoda_closed_loop(model, cfg, duration, rtol, atol)
    lsoda = time.perf_counter() - t0
    tips_exact = res.tip
    batched = batch_benchmark(load_model_config(default_config_path('beam.yaml')), model, cfg,
                              duration, batch) if batch else {}
    return {
        'beam_time_s': duration,
        'control_period_s': cfg.period,
        'exact_wall_s': best,
        'lsoda_wall_s': lsoda,
        'speedup': lsoda / best,
        'real_time_factor': duration / best,
        'us_per_plant_step': us_per_step,
        'max_tip_difference_m': float(np.max(np.abs(tips_exact - tips_ref))),
        'lsoda_tolerances': {'rtol': rtol, 'atol': atol},
        'single_beam_s_per_cpu_s': duration / best_cpu,
        **batched,
    }


def format_benchmark(r: dict) -> str:
    """Return a markdown table of :func:`run_benchmark`'s result."""
    return '\n'.join([
        f"| {r['beam_time_s']:g} s beam time, {r['control_period_s'] * 1e3:g} ms hold, "
        'observer SMC | value |',
        '| --- | --- |',
        f"| exact discretisation loop, wall | {r['exact_wall_s']:.3f} s |",
        f"| solve_ivp LSODA restarted per hold (rtol {r['lsoda_tolerances']['rtol']:g}, "
        f"atol {r['lsoda_tolerances']['atol']:g}), wall | {r['lsoda_wall_s']:.2f} s |",
        f"| speed-up over LSODA | {r['speedup']:.0f} x |",
        f"| real-time factor of the exact loop | {r['real_time_factor']:.0f} x |",
        f"| one 24-state plant step | {r['us_per_plant_step']:.2f} us |",
        f"| max tip difference exact vs LSODA | {r['max_tip_difference_m']:.2e} m |",
        f"| single run ({r['control_period_s'] * 1e3:g} ms plant step), beam-s per CPU-s | "
        f"{r['single_beam_s_per_cpu_s']:.0f} |",
    ] + ([
        f"| batch of {r['batch_size']} plants, one law, {r['batch_plant_step_s'] * 1e3:g} ms "
        f"plant step, beam-s per CPU-s (CPU {r['batch_cpu_s']:.2f} s, of which building "
        f"{r['batch_build_cpu_s']:.2f} s) | {r['batch_beam_s_per_cpu_s']:.0f} |",
    ] if 'batch_size' in r else []))


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``smart-beam bench`` and its options; return its parser."""
    parser = subparsers.add_parser('bench', description=__doc__)
    parser.add_argument('--duration', type=float, default=5.0, help='beam time, s (default 5)')
    parser.add_argument('--batch', type=int, default=200,
                        help='plants of the batched run (default 200; 0: none)')
    parser.add_argument('--json', action='store_true', help='print one JSON object')
    return parser


def run(args) -> int:
    """``smart-beam bench``: print the benchmark table (``--json`` for the raw numbers)."""
    if args.batch < 0:
        raise UsageError(f'--batch: {args.batch}; allowed >= 0')
    r = run_benchmark(args.duration, batch=args.batch)
    print(json.dumps(r) if args.json else format_benchmark(r))
    return 0
