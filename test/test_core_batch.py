"""A batch of plants under one law (:mod:`smart_beam_core.batch`) against ``simulate`` per plant."""

import numpy as np
import pytest
from smart_beam_core.batch import batch_law, BatchPlants, is_vectorised, run_batch
from smart_beam_core.compare_runner import LAWS
from smart_beam_core.controller import build_controller
from smart_beam_core.experiment import simulate
from smart_beam_core.model import build_beam_model
from smart_beam_core.plant import BeamPlant

PLUGIN = 'smart_beam_core.examples.bandpass_damper:BandpassDamper'
#: (stiffness, damping, sensor noise V, seed) of the members of the test batch.
MEMBERS = ((0.85, 0.5, 0.0, 1), (1.15, 2.0, 0.025, 2), (1.0, 1.0, 0.01, 3))


@pytest.fixture(scope='module')
def plants(model_cfg):
    return [build_beam_model(model_cfg, stiffness_scale=k, damping_scale=d)
            for k, d, _, _ in MEMBERS]


@pytest.mark.parametrize('law', [*LAWS, PLUGIN])
def test_every_member_of_a_batch_is_its_own_simulate_run(model, ctrl_cfg, plants, law):
    """
    Each member equals ``simulate`` of its own plant, noise and seed, sample by sample.

    The reference is the plain loop: a fresh law per plant, ``BeamPlant`` stepped every
    0.5 ms and read at each step. Tolerance: 1e-9 of the run's peak tip (the period map
    Phi^5 against five steps, round-off amplified a little by the switching), as for
    ``compare``'s PeriodStepper.
    """
    cfg = ctrl_cfg.replace(**(LAWS[law] if law in LAWS else {'law': law}))
    noise = [m[2] for m in MEMBERS]
    seeds = [m[3] for m in MEMBERS]
    batch = run_batch(plants, build_controller(model, cfg), 2.0, 5e-4, noise, seeds)
    assert batch.tip.shape[0] == len(MEMBERS)
    for b, plant_model in enumerate(plants):
        ref = simulate(model, cfg, 2.0, plant_dt=5e-4, controller=build_controller(model, cfg),
                       plant=BeamPlant(plant_model, sensor_noise_std=noise[b], seed=seeds[b]))
        np.testing.assert_array_equal(batch.t, ref.t)
        np.testing.assert_array_equal(batch.t_control, ref.t_control)
        assert np.max(np.abs(batch.tip[b] - ref.tip)) <= 1e-9 * np.max(np.abs(ref.tip))
        np.testing.assert_allclose(batch.u_control[b], ref.u_control, rtol=0, atol=1e-7)


def test_built_in_laws_are_vectorised_and_a_plug_in_runs_per_member(model, ctrl_cfg):
    for name, changes in LAWS.items():
        assert is_vectorised(build_controller(model, ctrl_cfg.replace(**changes))), name
    plug = build_controller(model, ctrl_cfg.replace(law=PLUGIN))
    assert not is_vectorised(plug)
    b = batch_law(plug, 4)
    assert b.size == 4 and len({id(c) for c in b.copies}) == 4


def test_a_batch_refuses_plants_of_other_sizes(model_cfg, model):
    finer = build_beam_model(model_cfg.replace(elements=12))
    with pytest.raises(ValueError, match='same number of states'):
        BatchPlants([model, finer], 0.0025, 5e-4)
