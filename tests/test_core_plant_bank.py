"""Core (no ROS): SeaPlantBank steps K plants as one batch, each bit for bit its own SeaPlant."""
import dataclasses

import numpy as np
import pytest
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.plant import SeaPlant, SeaPlantBank

DT = 1e-3                   # control period [s]


def _plant_kwargs():
    """Return seven different plants' keyword arguments: inertias, profiles, noise, options."""
    p = SeaParameters()
    heavy = dataclasses.replace(p, I_L=3.0 * p.I_L)
    return [
        {'params': p, 'dt': DT},
        {'params': heavy, 'dt': DT, 'noise_std_deg': (1.14, 0.5), 'seed': 7,
         'x0': [0.1, 0.0, 0.0, 0.0]},
        # a step inside a period (split) and one on a sample instant; noise, another seed
        {'params': p, 'dt': DT, 'noise_std_deg': (0.2, 0.2), 'seed': 8,
         'load_torque': [{'type': 'step', 'time': 0.0123, 'final': 0.4},
                         {'type': 'step', 'time': 0.02, 'final': -0.1}]},
        # sines: a larger augmented state (another group), one starting inside a period
        {'params': heavy, 'dt': DT, 'seed': 9, 'noise_std_deg': (0.1, 0.0),
         'load_torque': {'type': 'sine', 'amplitude': 0.3, 'frequency': 40.0, 'start': 0.0071},
         'motor_torque': {'type': 'sine', 'amplitude': 1e-3, 'frequency': 90.0}},
        {'params': p, 'dt': DT, 'coulomb_friction': 0.01},        # never batched
        {'params': p, 'dt': DT, 'command_delay': 1.5e-3},         # never batched
        {'params': p, 'dt': 2e-3, 't0': 0.5, 'load_torque': 0.05},  # its own period and time
    ]


def test_every_plant_of_a_bank_follows_its_own_seaplant_bit_for_bit():
    kwargs = _plant_kwargs()
    alone = [SeaPlant(**k) for k in kwargs]
    bank = SeaPlantBank([SeaPlant(**k) for k in kwargs])
    assert len(bank) == len(kwargs)
    torques = 0.05 * np.sin(np.arange(60)[:, None] * 0.3 + np.arange(len(kwargs))[None, :])
    for row in torques:
        expected = []
        for plant, tau in zip(alone, row):
            plant.step(tau)
            expected.append(plant.measure())
        bank.step(row)
        assert bank.measure() == expected          # states and noise draws, exactly
        for own, twin in zip(alone, bank.plants):
            assert twin.x.tolist() == own.x.tolist() and twin.t == own.t
    moved = [plant.x[0] for plant in bank.plants]
    assert len(set(moved)) == len(moved)           # the plants differ: not one plant K times


def test_the_batched_path_is_taken_for_plain_periods():
    plants = [SeaPlant(SeaParameters(), DT) for _ in range(3)]
    bank = SeaPlantBank(plants)
    calls = []
    for plant in plants:                           # count the per-plant fallbacks
        plant.step = lambda tau, plant=plant, step=plant.step: calls.append(tau) or step(tau)
    for _ in range(5):
        bank.step([0.1, 0.2, 0.3])
    assert calls == [] and all(plant.t == pytest.approx(5 * DT) for plant in plants)


def test_bad_torques_step_no_plant_and_bad_banks_are_refused():
    bank = SeaPlantBank([SeaPlant(SeaParameters(), DT), SeaPlant(SeaParameters(), DT)])
    for torques in ([0.1], [0.1, float('nan')], [0.1, 0.2, 0.3]):
        with pytest.raises(ValueError):
            bank.step(torques)
    assert [plant.t for plant in bank.plants] == [0.0, 0.0]
    plant = SeaPlant(SeaParameters(), DT)
    for plants in ([], [plant, plant], ['not a plant']):
        with pytest.raises(ValueError):
            SeaPlantBank(plants)


# -- its messages and its group loop --------------------------------------------------------------
# a plant of round numbers (eigenvalues of order 1 to 10 rad/s: no stiffness for solve_ivp)
P = SeaParameters(I_M=0.5, I_L=2.0, C_M=0.1, C_L=0.3, K_L=0.4, k=3.0, N=2.0)


X0 = np.array([0.3, -0.2, 0.7, 0.9])


# -- SeaPlantBank ---------------------------------------------------------------------------
def test_bank_errors_say_what_is_wrong_word_for_word():
    plant = SeaPlant(P, 0.01)
    with pytest.raises(ValueError, match=r'^SeaPlantBank needs one or more SeaPlant objects$'):
        SeaPlantBank([])
    with pytest.raises(ValueError, match=r'^SeaPlantBank: a plant is given more than once$'):
        SeaPlantBank([plant, plant])
    bank = SeaPlantBank([plant, SeaPlant(P, 0.01)])
    with pytest.raises(ValueError, match=r'^SeaPlantBank\.step needs 2 torques, got 1$'):
        bank.step([0.0])
    with pytest.raises(ValueError, match=r'^motor torques must be finite, got \[0\.0, nan\]$'):
        bank.step([0.0, float('nan')])
    assert plant.t == 0.0                      # no plant stepped


def test_a_group_with_nothing_to_batch_does_not_stop_the_later_groups():
    # the friction plant (4 + 3 columns, no sine) is the first group and never batched; the
    # sine plant (4 + 2 + 3 columns) is the second group: it must be stepped all the same
    sine = {'type': 'sine', 'amplitude': 0.5, 'frequency': 3.0}
    bank = SeaPlantBank([SeaPlant(P, 0.01, coulomb_friction=0.01),
                         SeaPlant(P, 0.01, load_torque=sine, x0=X0)])
    twin = SeaPlant(P, 0.01, load_torque=sine, x0=X0)
    bank.step([0.1, 0.2])
    twin.step(0.2)
    assert [p.t for p in bank.plants] == [0.01, 0.01]
    assert np.array_equal(bank.plants[1].x, twin.x)
