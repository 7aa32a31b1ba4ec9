"""
Core (no ROS): soft engage and stop of every variant (issue 8, item 1).

The target: engaging against the ``force_nominal`` sine load that has already run 2 s (the
plant moving, the controller started only then), the peak ``|tau|`` in the first 0.25 s is
at most 3x the RMS torque of the same controller in its last second. A controller started
from zero states, as before :meth:`SeaController.engage` existed, peaks at 91x (TDC 2800x).

Then engage on a real plant state, checked against the plant's own numbers and Table 1's
equilibria worked out by hand (the section's comment lists the cases).
"""
from dataclasses import replace
import math
from pathlib import Path

from closed_loop import discrete_plant, probe
import numpy as np
import pytest
from sea_adrc_ros.core import variants
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.controllers import make_controller
from sea_adrc_ros.core.design import DesignError
from sea_adrc_ros.core.engage import constrained_least_squares, TorqueRamp
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.pieces import Design
from sea_adrc_ros.core.plant import SeaPlant
from sea_adrc_ros.core.profiles import profile_from_spec
from sea_adrc_ros.core.scenario import load_scenario
from sea_adrc_ros.core.settings import VARIANTS

SCENARIOS = Path(__file__).resolve().parents[1] / 'config' / 'scenarios'
FORCE_RAMP = 0.1
"""Engage ramp [s] that meets the target for every force variant (TDC needs one: 6.6x at 0)."""
POSITION_RAMP = 0.75
"""Engage ramp [s] that meets it in the position case at every engage phase tried."""


def engage_ratio(scenario, variant, ramp_time, t_engage, duration, soft=True,
                 velocities=False):
    """
    Run ``scenario``'s plant alone until ``t_engage`` [s], then engage ``variant``.

    Returns the peak ``|tau|`` over the first 0.25 s after the engage divided by the RMS
    torque of the last second of ``duration`` [s]. ``soft=False`` starts the controller
    from zero states at full torque instead (the behaviour before soft engage).
    """
    controller = make_controller(scenario.controller_config(variant))
    plant = SeaPlant(scenario.plant, controller.dt, load_torque=scenario.load_torque)
    setpoint = profile_from_spec(scenario.setpoint)
    rate = scenario.rate
    start, steps = int(round(t_engage * rate)), int(round(duration * rate))
    torques = np.zeros(steps)
    for k in range(steps):
        y, r = plant.measure(), setpoint.value(plant.t)
        if k == start and soft:
            controller.engage(y, plant.x[2:4] if velocities else None, ramp_time=ramp_time,
                              setpoint=r)
        if k >= start:
            torques[k] = controller.step(y, r)
        plant.step(torques[k])
    peak = np.max(np.abs(torques[start:start + int(0.25 * rate)]))
    return peak / np.sqrt(np.mean(torques[-int(rate):] ** 2))


@pytest.mark.parametrize('variant', VARIANTS['force'])
def test_soft_engage_against_the_moving_force_nominal_load(variant):
    scenario = load_scenario(SCENARIOS / 'force_nominal.yaml')
    ratio = engage_ratio(scenario, variant, FORCE_RAMP, 2.0, scenario.duration)
    assert ratio <= 3.0                                   # 0.06 (ESOs) .. 0.13 (TDC) seen
    hard = engage_ratio(scenario, variant, 0.0, 2.0, scenario.duration, soft=False)
    assert hard > 30.0                                    # zero states: 91x, TDC 2800x


def test_tdc_needs_the_ramp_and_measured_velocities_help():
    scenario = load_scenario(SCENARIOS / 'force_nominal.yaml')
    assert engage_ratio(scenario, 'tdc', 0.0, 2.0, scenario.duration) > 3.0     # 6.6x
    assert engage_ratio(scenario, 'tdc', FORCE_RAMP, 2.0, scenario.duration,
                        velocities=True) <= 0.1                                 # 0.03x


def position_moving_load():
    """``position_nominal``'s plant under a 0.5 N m, 3 rad/s load sine, held at 0 rad."""
    scenario = load_scenario(SCENARIOS / 'position_nominal.yaml')
    return replace(scenario, setpoint=0.0,
                   load_torque=[{'type': 'sine', 'amplitude': 0.5, 'frequency': 3.0}])


@pytest.mark.parametrize('variant', VARIANTS['position'])
def test_soft_engage_against_a_moving_load_in_position_mode(variant):
    """
    The load swings +-0.3 rad before the engage; arresting it is most of the peak.

    Four phases of the swing (2, 2.25, 2.5, 2.75 s): the worst ratio with the 0.75 s ramp is
    2.6 (gpio); 0.5 s gives up to 3.7, no ramp 9.2.
    """
    scenario = position_moving_load()
    worst = max(engage_ratio(scenario, variant, POSITION_RAMP, t, t + 3.0)
                for t in (2.0, 2.25, 2.5, 2.75))
    assert worst <= 3.0


def _engaged_pair(mode, variant, ramp_time, **changes):
    """Engage a controller with ``ramp_time`` and a twin at full torque (fed its output)."""
    config = ControllerConfig.default(mode, variant=variant, **changes)
    ramped, full = make_controller(config), make_controller(config)
    y0, v0 = (1.2, 0.05), (30.0, 1.5)
    ramped.engage(y0, v0, ramp_time=ramp_time, setpoint=0.2)
    full.engage(y0, v0, ramp_time=0.0, setpoint=0.2)
    return ramped, full


@pytest.mark.parametrize('mode, variant', [('force', v) for v in VARIANTS['force']]
                         + [('position', v) for v in VARIANTS['position']])
def test_the_ramp_is_linear_in_periods_and_the_observers_see_the_applied_torque(mode, variant):
    """
    Ramping over 10 periods scales the law's torque by 1/10, 2/10, ... 10/10, then 1.

    The twin runs at full scale but is fed the ramped torque (``applied=``): the law's
    torque of both is then the same, and so are the observer states, which shows that the
    ramped controller's observers saw the ramped torque.
    """
    ramped, full = _engaged_pair(mode, variant, 0.01)
    assert ramped.ramping and ramped.ramp_scale == 0.0
    for k in range(1, 15):
        y = (1.2 + 0.03 * k, 0.05 + 0.0015 * k)
        u = ramped.step(y, 0.2)
        law = full.step(y, 0.2, applied=u)
        assert u == pytest.approx(min(1.0, k / 10) * law, rel=1e-12, abs=1e-15), k
        np.testing.assert_allclose(ramped.state, full.state, rtol=1e-12, atol=1e-12)
    assert not ramped.ramping and ramped.ramp_scale == 1.0 and ramped.engaged


def test_disengage_ramps_out_then_answers_exactly_zero_and_keeps_observing():
    ramped, full = _engaged_pair('force', 'model_eso', 0.0)
    for k in range(50):
        y = (1.2 + 0.03 * k, 0.05 + 0.0015 * k)
        ramped.step(y, 0.2)
        full.step(y, 0.2)
    ramped.disengage(0.004)                                # 4 periods
    scales = []
    for k in range(50, 60):
        y = (1.2 + 0.03 * k, 0.05 + 0.0015 * k)
        u = ramped.step(y, 0.2)
        law = full.step(y, 0.2, applied=u)
        scales.append(u / law)
        np.testing.assert_allclose(ramped.state, full.state, rtol=1e-12, atol=1e-12)
        if k >= 53:
            assert u == 0.0 and math.copysign(1.0, u) == 1.0   # exactly +0.0
    np.testing.assert_allclose(scales[:4], [0.75, 0.5, 0.25, 0.0], atol=1e-12)
    assert not ramped.engaged and ramped.ramp_scale == 0.0
    ramped.disengage(1.0)                                  # already stopped: nothing moves
    assert ramped.step((3.0, 0.13), 0.2) == 0.0
    ramped.engage((3.0, 0.13), ramp_time=0.0)
    assert ramped.engaged and ramped.step((3.0, 0.13), 0.2) != 0.0


def test_a_stop_at_once_and_limits_after_a_stop():
    config = ControllerConfig.default('force', variant='tdc', torque_rate_limit=1.0)
    controller = make_controller(config)
    controller.engage((2.0, 0.1), (40.0, 2.0), setpoint=0.5)
    u = controller.step((2.04, 0.102), 0.5)
    assert abs(u) <= 1.0 * controller.dt * (1 + 1e-12)     # the torque history starts at 0
    controller.disengage(0.0)
    assert not controller.engaged
    assert controller.step((2.08, 0.104), 0.5) == 0.0      # zero despite the rate limit


@pytest.mark.parametrize('mode, variant', [('force', v) for v in VARIANTS['force']]
                         + [('position', v) for v in VARIANTS['position']])
def test_engage_initialises_every_variant_from_the_measurement(mode, variant):
    """The physical estimate after an engage is the measurement, disturbances zero."""
    controller = make_controller(ControllerConfig.default(mode, variant=variant))
    for k in range(100):                                   # some history to forget
        controller.step((0.3 * k, -0.01 * k), 0.7)
    controller.engage((1.2, 0.05), (30.0, 1.5), setpoint=0.2)
    estimate = controller.physical_estimate()
    # the DOB's motor angle comes out of its d_hat (filter states), the others' directly
    assert estimate['theta_m'] == pytest.approx(1.2, abs=1e-5 if variant == 'dob' else 1e-9)
    assert estimate['omega_m'] == pytest.approx(30.0, abs=1e-6)
    assert estimate['tau_m[k-1]'] == 0.0 and controller.last_torque == 0.0
    if variant not in ('ladrc', 'dob', 'tdc'):
        # these three do not estimate the load: their theta_L is the last one, 1 period old,
        # and f1 takes the spring torque of the difference (the sum is what they estimate)
        assert estimate['f1'] == pytest.approx(0.0, abs=1e-3)
        assert estimate['theta_l'] == pytest.approx(0.05, abs=1e-9)
        assert estimate['omega_l'] == pytest.approx(1.5, abs=1e-6)
        assert estimate['f2'] == pytest.approx(0.0, abs=1e-3)


def test_eladrc_canonical_states_are_the_spring_driven_load_derivatives():
    """theta_L'' and theta_L''' of eq 13 with no load torque, computed here by hand."""
    controller = make_controller(ControllerConfig.default('position', variant='eladrc'))
    controller.engage((1.2, 0.05), (30.0, 1.5))
    p = controller.config.model
    accel_l = (p.k / p.N * 1.2 - (p.K_L + p.k) * 0.05 - p.C_L * 1.5) / p.I_L
    jerk_l = (p.k / p.N * 30.0 - (p.K_L + p.k) * 1.5 - p.C_L * accel_l) / p.I_L
    states = dict(zip(controller.state_names, controller.state))
    assert states['theta_l'] == pytest.approx(0.05, rel=1e-12)
    assert states["theta_l'"] == pytest.approx(1.5, rel=1e-12)
    assert states["theta_l''"] == pytest.approx(accel_l, rel=1e-9)
    assert states["theta_l'''"] == pytest.approx(jerk_l, rel=1e-9)


def test_engage_starts_the_reference_filter_where_the_measurement_is():
    """
    P_F starts at its steady state for the load's ramp: no kick through its gain of 400.

    For a ramp ``q = theta_L + tau_d/k`` with slope ``omega_L`` the continuous filter of eq
    46, ``(s^2 + k2 s + k1)/k1 * Butterworth(omega_f)``, outputs
    ``q + (k2/k1 - sqrt(2)/omega_f) q'`` (first order in ``s``); ``r`` is ``N`` times that.
    """
    controller = make_controller(ControllerConfig.default('force', variant='model_eso'))
    controller.engage((1.2, 0.05), (30.0, 1.5), setpoint=0.2)
    ref = controller.design.reference
    p, cfg = controller.config.model, controller.config
    q = 0.05 + 0.2 / p.k
    r = float(ref.C[0] @ controller.state[-ref.n:] + ref.D[0, 0] * q)
    k1, k2 = cfg.control_bandwidth ** 2, 2.0 * cfg.control_bandwidth
    lead = k2 / k1 - math.sqrt(2.0) / cfg.feedforward_cutoff
    assert r == pytest.approx(p.N * (q + lead * 1.5), rel=1e-3)
    assert abs(r - p.N * q) > 5.0                          # the lead is there (6 rad)


@pytest.mark.parametrize('bad', [{'measurement': (math.nan, 0.0)},
                                 {'velocities': (0.0, math.inf)},
                                 {'setpoint': math.nan}, {'ramp_time': -0.1},
                                 {'ramp_time': math.inf}])
def test_engage_rejects_bad_input_and_changes_nothing(bad):
    controller = make_controller(ControllerConfig.default('force', variant='ladrc'))
    controller.step((0.1, 0.01), 0.5)
    before = controller.state
    arguments = {'measurement': (0.2, 0.01), 'velocities': None, 'ramp_time': 0.1,
                 'setpoint': 0.5}
    arguments.update(bad)
    with pytest.raises(ValueError):
        controller.engage(**arguments)
    np.testing.assert_array_equal(controller.state, before)
    with pytest.raises(ValueError, match='ramp time'):
        controller.disengage(-1.0)


@pytest.mark.parametrize('mode, variant', [('force', v) for v in VARIANTS['force']]
                         + [('position', v) for v in VARIANTS['position']])
def test_every_frozen_ramp_scale_closes_a_stable_loop(mode, variant):
    """
    The ramp scales the command the observers see too: ``u = s (c_z z + c_g g)``.

    Frozen at any scale ``s`` in [0, 1], the loop with the plant (discretized here by
    ``scipy.signal.cont2discrete``) and the controller's probed maps is stable: a gain
    reduction does not destabilize any variant. 0.99966 is the load's slow pole.
    """
    controller = make_controller(ControllerConfig.default(mode, variant=variant))
    maps = probe(controller)
    Phi, Gamma = discrete_plant(controller.config.model, controller.dt)
    g_u = Gamma[:, [0]]
    C_y = np.zeros((3, 4))
    C_y[0, 0] = C_y[1, 1] = 1.0
    for s in np.linspace(0.0, 1.0, 21):
        u_x, c_z = s * maps.c_g @ C_y, s * maps.c_z
        M = np.block([[Phi + g_u @ u_x[None, :], g_u @ c_z[None, :]],
                      [maps.B_g @ C_y + maps.B_u @ u_x[None, :],
                       maps.A_z + maps.B_u @ c_z[None, :]]])
        assert np.max(np.abs(np.linalg.eigvals(M))) < 0.9997, s


def test_engage_takes_the_velocities_a_message_has():
    """``pick_joint`` gives None for a joint without velocity: that one starts at 0."""
    controller = make_controller(ControllerConfig.default('force', variant='model_eso'))
    controller.engage((1.0, 0.05), (None, 2.0))
    estimate = controller.physical_estimate()
    assert estimate['omega_m'] == pytest.approx(0.0, abs=1e-9)
    assert estimate['omega_l'] == pytest.approx(2.0, abs=1e-9)


# -- engage on a real plant state, by the plant's numbers ---------------------------------------
# The expected values are the plant's own (core/plant.py, an exact zero-order-hold simulation)
# and Table 1's equilibria and derivatives worked out by hand here:
# * engaged at a static equilibrium of the plant, the first torque of every variant is the one
#   that holds it (TDC's by hand: its torque history starts at 0), also when the setpoint is
#   left to its default, the last one the controller saw;
# * engaged on a moving load with the plant's velocities, each variant's physical estimate is
#   the prediction for the pair being engaged: the measured angles and velocities where the
#   variant estimates them, and for every variant a load angle that, taken one period back
#   by eq 2, is the plant's previous sample (ladrc, dob and tdc estimate no load side: their
#   load angle comes from that prior alone);
# * after an engage no torque and no saturation are reported, a bad input is refused with a
#   message that says what was wrong, open_loop records that it is one, and a design whose
#   observers share a state name is refused.

I_M, I_L, C_L, K_L, K, N = 5.25e-6, 0.0225, 0.4697, 0.16, 0.48, 20.0
"""Table 1 (SI): the model of every controller below and of the plant."""
DT = 1e-3
ALL = [('force', v) for v in VARIANTS['force']] + [('position', v) for v in VARIANTS['position']]
NO_LOAD_ESTIMATE = ('ladrc', 'dob', 'tdc')
"""The force variants whose observers see the motor side only."""


def test_the_model_is_table_1():
    assert SeaParameters() == SeaParameters(I_M=I_M, I_L=I_L, C_M=4.5356e-6, C_L=C_L, K_L=K_L,
                                            k=K, N=N)


# -- engaged at a static equilibrium ------------------------------------------------------------
def _equilibrium(mode):
    """
    Return ``(x, load torque, setpoint, holding torque)`` of a static equilibrium (eq 13).

    Force: spring torque ``tau_s = k (theta_M/N - theta_L) = 0.2`` N m against a load torque
    0.3 N m, so the load spring holds ``K_L theta_L = tau_s + tau_L`` and the motor needs
    ``tau_s/N``. Position: no load torque, ``theta_L = 0.5`` rad, the spring holds the load
    spring, ``k (theta_M/N - theta_L) = K_L theta_L``, and the motor needs
    ``K_L theta_L/N``.
    """
    if mode == 'force':
        tau_s, tau_l = 0.2, 0.3
        theta_l = (tau_s + tau_l) / K_L
        return [N * (theta_l + tau_s / K), theta_l, 0.0, 0.0], tau_l, tau_s, tau_s / N
    theta_l = 0.5
    return [N * theta_l * (K + K_L) / K, theta_l, 0.0, 0.0], 0.0, theta_l, K_L * theta_l / N


@pytest.mark.parametrize('mode, variant', ALL)
def test_engaged_at_an_equilibrium_the_first_torque_holds_it(mode, variant):
    """
    Stopped and engaged again at rest, the first step commands the holding torque.

    The engage is given no setpoint: it takes the last one the controller saw (force mode:
    ``P_F`` starts at its steady state for ``theta_L + tau_d/k``, so ``r = theta_M`` and
    every law is left with the torque that cancels the spring). The controller had other
    states before (a history to forget) and its last torque was 0 (stopped), so a default
    taken from anything but the setpoint is seen. TDC's torque history starts at 0
    (engage's Notes): its memory then predicts the acceleration ``-u0/I_M`` the spring
    alone would give, its backward-difference velocity is ``dt/2 u0/I_M`` and its law
    ``u0 - Mbar k2 dt/2 u0/I_M = u0 (1 - k2 dt/2)``, 1 % low at ``omega_c = 10`` rad/s.
    """
    x, tau_l, setpoint, holding = _equilibrium(mode)
    controller = make_controller(ControllerConfig.default(mode, variant=variant))
    plant = SeaPlant(SeaParameters(), controller.dt, load_torque=tau_l, x0=x)
    for _ in range(3):                                      # the plant agrees it is held
        plant.step(holding)
    np.testing.assert_allclose(plant.x, x, rtol=0, atol=1e-12)
    for k in range(20):
        controller.step((0.1 * k, 0.01 * k), setpoint)
    controller.disengage()
    assert controller.step((2.0, 0.1), setpoint) == 0.0
    controller.engage(plant.measure())
    u = controller.step(plant.measure(), setpoint)
    if variant == 'tdc':
        k2 = 2.0 * controller.config.control_bandwidth
        assert u == pytest.approx(holding * (1.0 - k2 * DT / 2.0), rel=1e-9)
    else:
        assert u == pytest.approx(holding, rel=1e-9)


def test_after_an_engage_no_torque_and_no_saturation_are_reported():
    """Saturated before, the engaged controller reports what a reset one does (torque 0)."""
    controller = make_controller(ControllerConfig.default('force', variant='model_eso',
                                                          torque_limit=0.01))
    plant = SeaPlant(SeaParameters(), controller.dt)
    for _ in range(20):
        plant.step(controller.step(plant.measure(), 1.0))  # 1 N m: far beyond the limit
    assert controller.saturated is True and abs(controller.unsaturated_torque) > 0.01
    controller.engage(plant.measure(), plant.x[2:4], ramp_time=0.1)
    assert controller.last_torque == 0.0
    assert controller.unsaturated_torque == 0.0
    assert controller.saturated is False


def test_a_non_finite_engage_input_is_named_in_the_message():
    controller = make_controller(ControllerConfig.default('force', variant='ladrc'))
    with pytest.raises(ValueError) as error:
        controller.engage((math.nan, 0.01), (None, 2.0), setpoint=0.5)
    assert str(error.value) == ('engage needs finite measurements, velocities and setpoint, '
                                'got (nan, 0.01, 0.0, 2.0, 0.5)')


# -- engaged on a moving load -------------------------------------------------------------------
@pytest.fixture(scope='module')
def moving():
    """
    Run the plant from rest 0.3 s into a motor torque of 4 mN m + 10 mN m at 2 Hz.

    Returns the state at the engage and the state one period before. No external torque
    acts, so the disturbances the engage assumes (zero) are the plant's: the load angle
    moves at 0.72 rad/s, the motor at -220 rad/s.
    """
    plant = SeaPlant(SeaParameters(), DT)
    previous = None
    for k in range(300):
        previous = plant.x.copy()
        plant.step(0.004 + 0.01 * math.sin(2.0 * math.pi * 2.0 * k * DT))
    return plant.x.copy(), previous


def _load_acceleration(theta_m, theta_l, omega_l, f2=0.0):
    """Eq 2: ``I_L theta_L'' = k (theta_M/N - theta_L) - K_L theta_L - C_L omega_L + I_L f2``."""
    return (K * (theta_m / N - theta_l) - K_L * theta_l - C_L * omega_l) / I_L + f2


@pytest.mark.parametrize('mode, variant', ALL)
def test_engaged_on_a_moving_load_the_estimate_is_the_plants_state(moving, mode, variant):
    """
    The physical estimate after an engage with measured velocities, against the plant.

    Every variant: ``theta_M`` and ``omega_M`` as measured; the estimated load angle taken
    one period back by a second-order Taylor step (eq 2's acceleration of the estimate) is
    the plant's previous sample, to the third-order remainder ``dt^3/6 |theta_L'''|``
    (2.2e-8 rad here, with ``theta_L''' = -133`` rad/s^3 from eq 2 differentiated), far
    inside the 1e-7 allowed. The variants that estimate the load side also have the plant's
    ``theta_L`` and ``omega_L``, and no load disturbance.
    """
    x, previous = moving
    controller = make_controller(ControllerConfig.default(mode, variant=variant))
    assert controller.dt == DT
    controller.engage(x[:2], x[2:4], setpoint=0.1)
    estimate = controller.physical_estimate()
    # DOB: the motor angle comes out of its filter states, ELADRC: through load derivatives
    assert estimate['theta_m'] == pytest.approx(x[0], abs=1e-5 if variant == 'dob' else 1e-8)
    assert estimate['omega_m'] == pytest.approx(x[2], abs=1e-5)
    theta_l, omega_l = estimate['theta_l'], estimate['omega_l']
    accel = _load_acceleration(estimate['theta_m'], theta_l, omega_l, estimate['f2'])
    back = theta_l - DT * omega_l + 0.5 * DT ** 2 * accel
    assert back == pytest.approx(previous[1], abs=1e-7)
    if variant not in NO_LOAD_ESTIMATE:
        assert theta_l == pytest.approx(x[1], abs=1e-9)
        assert omega_l == pytest.approx(x[3], abs=1e-6)
        assert estimate['f2'] == pytest.approx(0.0, abs=1e-5)


def test_the_moving_load_is_moving_and_the_taylor_remainder_is_small(moving):
    """The numbers the test above relies on, from the plant and eq 2 by hand."""
    x, previous = moving
    assert abs(x[3]) > 0.5 and abs(x[2]) > 100.0
    accel = _load_acceleration(x[0], x[1], x[3])
    jerk = (K * (x[2] / N - x[3]) - K_L * x[3] - C_L * accel) / I_L
    assert 100.0 < abs(jerk) < 200.0
    # the plant's previous sample against the second-order step back from x
    back = x[1] - DT * x[3] + 0.5 * DT ** 2 * accel
    assert abs(back - previous[1]) < 1.2 * DT ** 3 / 6 * abs(jerk)
    # what a wrong step back would be off by is far above the 1e-7 allowed
    assert 0.5 * DT ** 2 * abs(accel) > 2e-6


# -- design records ------------------------------------------------------------------------------
@pytest.mark.parametrize('mode', sorted(VARIANTS))
def test_open_loop_records_that_it_is_one(mode):
    """``open_loop``'s design has no observer and no law: its ``info`` says so, nothing else."""
    controller = make_controller(ControllerConfig.default(mode, variant='open_loop'))
    assert controller.design.info == {'open_loop': True}
    assert controller.design.observers == [] and controller.state_names == ()


def test_a_design_whose_observers_share_a_state_name_is_refused(monkeypatch):
    """
    States are matched by name in a bumpless switch: two blocks naming one state are refused.

    A made-up design with LADRC's ESO twice (the same states ``theta_m``, ``omega_m``,
    ``f``), registered in place of ``ladrc``.
    """
    ladrc = make_controller(ControllerConfig.default('force', variant='ladrc')).design
    (block,) = ladrc.observers

    def twice(cfg):
        return Design(observers=[block, block], K_est=np.concatenate([ladrc.K_est] * 2),
                      K_g=ladrc.K_g, k_r=ladrc.k_r, reference=ladrc.reference)
    monkeypatch.setitem(variants.DESIGNS, ('force', 'ladrc'), twice)
    with pytest.raises(DesignError) as error:
        make_controller(ControllerConfig.default('force', variant='ladrc'))
    assert str(error.value) == ("duplicate state names in ('theta_m', 'omega_m', 'f', "
                                "'theta_m', 'omega_m', 'f', 'reference.pf_0', "
                                "'reference.pf_1')")


UNIT = np.ones(2)          # no scaling: the hand solutions below are in the plain variables


# -- constrained_least_squares -----------------------------------------------------------------
def test_a_hard_row_is_met_and_the_soft_rows_decide_the_rest():
    # min x0^2 + x1^2 + (x2 - 5)^2 subject to x0 + x1 = 2: x0 = x1 = 1, x2 = 5
    p = constrained_least_squares([[1.0, 1.0, 0.0]], [2.0], np.eye(3), [0.0, 0.0, 5.0],
                                  np.ones(3), scale=np.ones(3))
    np.testing.assert_allclose(p, [1.0, 1.0, 5.0], rtol=0, atol=1e-12)


def test_a_zero_hard_row_carries_no_constraint():
    # an all-zero hard row (an estimate that says nothing about p) is left out of the rank,
    # not divided by its zero norm: the answer is that of the other row alone
    p = constrained_least_squares([[1.0, 1.0, 0.0], [0.0, 0.0, 0.0]], [2.0, 0.0], np.eye(3),
                                  [0.0, 0.0, 5.0], np.ones(3), scale=np.ones(3))
    np.testing.assert_allclose(p, [1.0, 1.0, 5.0], rtol=0, atol=1e-12)


def test_rcond_zero_still_cuts_an_exactly_zero_singular_value():
    # H = [[1, 0], [0, 0]] has singular values [1, 0]: with rcond = 0 only the strict
    # "above the cut-off" keeps the 0 out (no division by it); x0 = 2 hard, x1 from the
    # soft row x0 + x1 = 5
    p = constrained_least_squares([[1.0, 0.0], [0.0, 0.0]], [2.0, 0.0], [[1.0, 1.0]], [5.0],
                                  [1.0], scale=UNIT, rcond=0.0)
    np.testing.assert_array_equal(np.isfinite(p), True)
    np.testing.assert_allclose(p, [2.0, 3.0], rtol=0, atol=1e-12)


def test_the_rank_cut_off_is_relative_to_the_largest_singular_value():
    # unit rows [1, 0] three times and [0, 1] once: singular values sqrt(3) and 1. With
    # rcond = 0.7 the cut-off is 0.7 sqrt(3) = 1.21 > 1, so only the x0 direction is hard
    # (x0 = 1, the mean of the three rows' values) and x1 comes from its soft row (0), not
    # from the hard row x1 = 2 (which an absolute cut-off 0.7, or one relative to the second
    # singular value, would keep)
    H = [[1.0, 0.0], [1.0, 0.0], [1.0, 0.0], [0.0, 1.0]]
    p = constrained_least_squares(H, [1.0, 1.0, 1.0, 2.0], np.eye(2), [0.0, 0.0], [1.0, 1.0],
                                  scale=UNIT, rcond=0.7)
    np.testing.assert_allclose(p, [1.0, 0.0], rtol=0, atol=1e-12)
    # below the cut-off both rows are hard
    p = constrained_least_squares(H, [1.0, 1.0, 1.0, 2.0], np.eye(2), [0.0, 0.0], [1.0, 1.0],
                                  scale=UNIT, rcond=0.5)
    np.testing.assert_allclose(p, [1.0, 2.0], rtol=0, atol=1e-12)


def test_a_single_hard_row_and_no_hard_rows():
    # one hard row: one singular value (nothing to compare it with)
    p = constrained_least_squares([[0.0, 2.0]], [4.0], [[1.0, 0.0]], [7.0], [1.0], scale=UNIT)
    np.testing.assert_allclose(p, [7.0, 2.0], rtol=0, atol=1e-12)
    # no hard rows (open_loop estimates nothing): weighted least squares on the soft rows,
    # x0 = (1^2 * 3 + 2^2 * 6) / (1^2 + 2^2) = 5.4, x1 = 4
    p = constrained_least_squares(np.zeros((0, 2)), np.zeros(0),
                                  [[1.0, 0.0], [1.0, 0.0], [0.0, 1.0]], [3.0, 6.0, 4.0],
                                  [1.0, 2.0, 1.0], scale=UNIT)
    np.testing.assert_allclose(p, [5.4, 4.0], rtol=0, atol=1e-12)


# -- TorqueRamp.advance ------------------------------------------------------------------------
def test_a_ramp_ends_exactly_at_its_last_period():
    ramp = TorqueRamp()
    ramp.start(0.2, 0.7, 4)
    assert ramp.active is True and ramp.scale == 0.2
    scales = []
    for _ in range(3):
        scales.append(ramp.advance())
        assert ramp.active is True
    # step n has the end value and the ramp is over (not one period later)
    scales.append(ramp.advance())
    assert ramp.active is False and ramp.remaining == 0
    np.testing.assert_allclose(scales[:3], [0.325, 0.45, 0.575], rtol=0, atol=1e-15)
    assert scales[3] == 0.7
    assert ramp.advance() == 0.7 and ramp.active is False      # idle: the end value stays


def test_a_one_period_ramp_is_over_after_one_step():
    ramp = TorqueRamp()
    ramp.start(1.0, 0.0, 1)
    assert ramp.advance() == 0.0
    assert ramp.active is False


def test_a_one_period_ramp_starts_at_its_start_value():
    ramp = TorqueRamp()
    ramp.start(0.25, 1.0, 1)
    assert ramp.active and ramp.scale == 0.25
    assert ramp.advance() == 1.0 and not ramp.active


def test_copy_from_counts_one_change():
    # TorqueRamp.changes counts the ramps started or copied (the bank watches it): a copy is
    # exactly one more, and it takes the other's scale, activity and remaining periods
    other, ramp = TorqueRamp(), TorqueRamp()
    other.start(1.0, 0.0, 5)
    other.advance()
    before = TorqueRamp.changes
    assert before >= 1
    ramp.copy_from(other)
    assert TorqueRamp.changes == before + 1
    assert ramp.scale == pytest.approx(0.8, abs=1e-15) and ramp.active is True
    assert ramp.remaining == 4
