"""
Core (no ROS): bumpless switches between every ordered pair of variants of a mode.

Issue 8, item 5, in closed loop with the core plant.

A switch at step ``k``: the old controller answered up to ``k - 1``, the new one takes over
with :meth:`SeaController.transfer_state_from` and answers ``k``. The target: the torque
change at the switch is at most the largest step-to-step change of the 100 steps before it,
plus 1e-3 N m. On the code before this test, model_eso -> eladrc stepped by 0.158 N m.
"""
import copy
from dataclasses import replace
import functools
import itertools
from pathlib import Path

import numpy as np
import pytest
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.controllers import make_controller
from sea_adrc_ros.core.plant import SeaPlant
from sea_adrc_ros.core.profiles import profile_from_spec
from sea_adrc_ros.core.scenario import load_scenario
from sea_adrc_ros.core.settings import VARIANTS

SCENARIOS = Path(__file__).resolve().parents[1] / 'config' / 'scenarios'
TOLERANCE = 1e-3
"""N m on top of the largest step change before the switch (the issue's target)."""
AFTER_STEPS = 500
"""Steps after the switch in which the torque must keep changing smoothly."""


def _case(name):
    """Return ``(scenario, switch time [s])`` of a named switching case."""
    if name == 'force_nominal':                  # 0.5 s after the 1 N m tau_d step
        return load_scenario(SCENARIOS / 'force_nominal.yaml'), 3.5
    if name == 'position_nominal':               # 0.5 s after the 1 N m load step
        return load_scenario(SCENARIOS / 'position_nominal.yaml'), 5.5
    # a moving load in position mode: 0.5 N m at 3 rad/s, f2' and f2'' never zero
    scenario = load_scenario(SCENARIOS / 'position_nominal.yaml')
    return replace(scenario, name='position_sine_load',
                   load_torque=[{'type': 'sine', 'amplitude': 0.5, 'frequency': 3.0}]), 2.5


CASES = {'force': ('force_nominal',), 'position': ('position_nominal', 'position_sine_load')}
PAIRS = [(case, a, b) for mode, cases in CASES.items() for case in cases
         for a, b in itertools.permutations(VARIANTS[mode], 2)]


@functools.lru_cache(maxsize=None)
def _until_switch(case, variant):
    """Run ``variant`` up to the switch: ``(plant, controller, torques)``, to be copied."""
    scenario, t_switch = _case(case)
    controller = make_controller(scenario.controller_config(variant))
    plant = SeaPlant(scenario.plant, controller.dt, load_torque=scenario.load_torque)
    setpoint = profile_from_spec(scenario.setpoint)
    torques = []
    for _ in range(int(round(t_switch * scenario.rate))):
        torques.append(controller.step(plant.measure(), setpoint.value(plant.t)))
        plant.step(torques[-1])
    return plant, controller, np.array(torques)


def switch(case, old, new, **transfer):
    """
    Switch from ``old`` to ``new`` in ``case``.

    Returns
    -------
    jump : float
        ``|tau[k] - tau[k-1]|`` at the switch [N m].
    before : float
        Largest step change over the 100 steps before it [N m].
    after : float
        Largest step change over the :data:`AFTER_STEPS` steps after it [N m].

    """
    scenario, _ = _case(case)
    plant, controller, torques = _until_switch(case, old)
    plant, controller = copy.deepcopy(plant), copy.deepcopy(controller)
    successor = make_controller(scenario.controller_config(new))
    successor.transfer_state_from(controller, **transfer)
    setpoint = profile_from_spec(scenario.setpoint)
    after = []
    for _ in range(AFTER_STEPS + 1):
        after.append(successor.step(plant.measure(), setpoint.value(plant.t)))
        plant.step(after[-1])
    before = np.max(np.abs(np.diff(torques[-101:])))
    return abs(after[0] - torques[-1]), before, np.max(np.abs(np.diff(after)))


@pytest.mark.parametrize('case, old, new', PAIRS)
def test_every_switch_is_bumpless(case, old, new):
    jump, before, after = switch(case, old, new)
    assert jump <= before + TOLERANCE, (jump, before)
    # and the new law takes over smoothly: its estimates fade in at the observer's speed
    # (worst seen 3.7e-3 N m per step: model_eso -> gpio under the sine load, whose f2' and
    # f2'' the 6-state observer never had; TDC corrects an old estimate within a period)
    assert after <= before + 5 * TOLERANCE, (after, before)


PHYSICAL_ALONE = [(case, a, b) for case, a, b in PAIRS if case != 'position_sine_load'
                  and (a, b) not in (('ladrc', 'tdc'), ('dob', 'tdc'))]


@pytest.mark.parametrize('case, old, new', PHYSICAL_ALONE)
def test_the_physical_estimate_alone_carries_the_torque_over(case, old, new):
    """
    Without the torque match, the physical initialisation is bumpless by itself.

    Where both laws weigh the same physical quantities: every force law is eq 24 on
    (theta_M, theta_L, omega_M, f1), and the position laws agree while f2', f2'' are ~0.
    Not into TDC from LADRC or the DOB (their velocity errors of 0.4 and 7 rad/s meet TDC's
    second difference: 0.05 and 0.16 N m), nor under the sine load (gpio's f2', f2'' terms).
    """
    jump, before, _ = switch(case, old, new, match_torque=False)
    assert jump <= before + TOLERANCE, (jump, before)


def test_the_switches_the_issue_measured():
    """model_eso -> eladrc stepped 0.158 N m and, in force mode, the step was 0.0086 N m."""
    for case, old, new in [('position_nominal', 'model_eso', 'eladrc'),
                           ('position_sine_load', 'model_eso', 'eladrc'),
                           ('force_nominal', 'model_eso', 'ladrc')]:
        jump, before, _ = switch(case, old, new)
        assert jump <= before + 1e-4, (case, jump, before)


def test_same_design_is_copied_exactly_and_the_ramp_carries_over():
    config = ControllerConfig.default('position', variant='gpio')
    old, new = make_controller(config), make_controller(config)
    for k in range(300):
        old.step((0.01 * k, 0.0004 * k), 0.5)
    old.disengage(0.1)
    old.step((3.0, 0.12), 0.5)
    new.transfer_state_from(old)
    np.testing.assert_array_equal(new.state, old.state)
    assert new.ramp_scale == old.ramp_scale and new.ramping
    assert new.step((3.01, 0.1204), 0.5) == old.step((3.01, 0.1204), 0.5)


def _true_state(case, variant):
    plant, controller, _ = _until_switch(case, variant)
    return plant.truth(), controller.physical_estimate(), controller


@pytest.mark.parametrize('variant', ['eladrc', 'gpio', 'model_eso'])
def test_physical_estimate_is_the_plants_state(variant):
    """
    At 5.5 s of position_nominal, 0.5 s after the load step, the observers have converged.

    The oracle is the plant's true state (SeaPlant.truth, exact ZOH): ELADRC knows only the
    load side and its disturbance, yet the motor velocity comes out of its canonical states.
    """
    truth, estimate, controller = _true_state('position_nominal', variant)
    for name in ('theta_m', 'theta_l', 'omega_l'):
        assert estimate[name] == pytest.approx(truth[name], abs=1e-3), name
    # ELADRC: its f2' is still settling 0.5 s after the load step (0.36 rad/s^3), the
    # velocity it implies is 1 % off (0.4 of 38.7 rad/s); gpio, model_eso: 1e-5
    assert estimate['omega_m'] == pytest.approx(truth['omega_m'], rel=0.02)
    assert estimate['tau_load'] == pytest.approx(truth['tau_load'], rel=2e-4)
    assert estimate['tau_load'] == pytest.approx(controller.config.model.I_L * estimate['f2'])
    assert estimate['tau_m[k-1]'] == controller.last_torque
    p = controller.config.model                       # eq 13 with f2: theta_L''
    accel = (p.k / p.N * truth['theta_m'] - (p.K_L + p.k) * truth['theta_l']
             - p.C_L * truth['omega_l'] + truth['tau_load']) / p.I_L
    assert estimate["theta_l''"] == pytest.approx(accel, abs=5e-3)   # f2 settles: 2.7e-3


@pytest.mark.parametrize('variant', ['model_eso', 'split_eso', 'tdc'])
def test_force_estimates_carry_the_motor_state(variant):
    """
    0.5 s after the tau_d step of force_nominal, against the plant's true motor state.

    TDC's memory is made of measured angles, the model-based ESOs have converged; LADRC and
    the DOB are left out: their own estimates lag (10 % and 28 % of omega_M here), which is
    what their laws use, and the switch tests cover them.
    """
    truth, estimate, _ = _true_state('force_nominal', variant)
    assert estimate['omega_m'] == pytest.approx(truth['omega_m'], rel=1e-3)
    assert estimate['theta_m'] == pytest.approx(truth['theta_m'], abs=1e-3)
