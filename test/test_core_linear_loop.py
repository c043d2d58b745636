"""The linearised sampled loop: it is the nonlinear loop near rest, and the nominal one is stable."""

import numpy as np

from smart_beam_core.controller import build_controller
from smart_beam_core.linear_loop import closed_loop_matrix, spectral_radius
from smart_beam_core.model import build_beam_model
from smart_beam_core.plant import BeamPlant


def _compare(model, plant_model, cfg, steps=400):
    ctl = build_controller(model, cfg)
    M = closed_loop_matrix(plant_model, ctl)
    n = plant_model.n_states
    x0 = plant_model.x0 * 1e-9  # 15 pm: atan(10 s) stays linear to 1e-12 (cubic term)
    z = np.concatenate([x0, np.zeros(M.shape[0] - n)])
    plant = BeamPlant(plant_model, x0=x0)
    lin, sim = [], []
    for _ in range(steps):
        out = (ctl.update(state=plant.x) if cfg.feedback == "state"
               else ctl.update(sensor_voltage=plant.sensor_voltage))
        plant.step(out.voltage, cfg.period)
        z = M @ z
        lin.append(plant_model.tip_row @ z[:n])
        sim.append(plant.tip_displacement)
    return np.array(lin), np.array(sim), M


def test_linearised_loop_is_the_loop_near_rest(model, ctrl_cfg):
    for feedback in ("observer", "state"):
        lin, sim, _ = _compare(model, model, ctrl_cfg.replace(feedback=feedback))
        assert np.abs(lin - sim).max() <= 1e-9 * np.abs(sim).max()


def test_linearised_loop_with_a_mismatched_plant(model, ctrl_cfg):
    stiff = build_beam_model(model.config, stiffness_scale=1.05)
    lin, sim, _ = _compare(model, stiff, ctrl_cfg)
    assert np.abs(lin - sim).max() <= 1e-9 * np.abs(sim).max()


def test_nominal_loops_are_asymptotically_stable(model, ctrl_cfg):
    for feedback in ("observer", "state"):
        assert spectral_radius(model, build_controller(model, ctrl_cfg.replace(feedback=feedback))) < 0.99


def test_a_softer_plant_destabilises_the_observer_loop(model, ctrl_cfg):
    # The paper's G is barely inside the stable region; 10 % softer and the loop's linearisation
    # is unstable (the nonlinear loop then ends in a small limit cycle, see README).
    soft = build_beam_model(model.config, stiffness_scale=0.9)
    assert spectral_radius(soft, build_controller(model, ctrl_cfg)) > 1.0
