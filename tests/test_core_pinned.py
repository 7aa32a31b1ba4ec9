"""Core (no ROS): behaviour the mutation run found unpinned, each against an expectation."""
import math

import numpy as np
import pytest
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.controllers import make_controller
from sea_adrc_ros.core.design import DesignError
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.plant import SeaPlant

P = SeaParameters()


def _settle(controller, steps=3000, load=0.3, setpoint=0.0):
    plant = SeaPlant(P, controller.dt, load_torque=load)
    for _ in range(steps):
        plant.step(controller.step(plant.measure(), setpoint))
    return plant


@pytest.mark.parametrize('mode,variant', [('force', 'model_eso'), ('force', 'split_eso'),
                                          ('position', 'gpio'), ('position', 'model_eso')])
def test_load_torque_estimate_converges_to_the_true_load_torque(mode, variant):
    controller = make_controller(ControllerConfig.default(mode, variant=variant))
    assert controller.load_torque_estimate() == 0.0          # before any step: zero states
    _settle(controller, load=0.3)
    # a constant load is an exact f2 = tau_L/I_L for an exact model: I_L f2_hat -> tau_L
    assert controller.load_torque_estimate() == pytest.approx(0.3, rel=1e-3)
    doubled = make_controller(ControllerConfig.default(mode, variant=variant,
                                                       model=P.replace(I_L=2 * P.I_L)))
    doubled.step((0.0, 0.0), 0.0)
    f2 = doubled.estimates()[doubled.estimate_names.index('f2')]
    assert doubled.load_torque_estimate() == pytest.approx(2 * P.I_L * f2)   # its own I_L


@pytest.mark.parametrize('mode,variant', [('force', 'ladrc'), ('force', 'dob'),
                                          ('position', 'eladrc')])
def test_load_torque_estimate_is_nan_without_an_f2_state(mode, variant):
    controller = make_controller(ControllerConfig.default(mode, variant=variant))
    controller.step((0.0, 0.0), 0.1)
    assert math.isnan(controller.load_torque_estimate())


def test_transfer_keeps_the_last_torque_for_the_rate_limit():
    old = make_controller(ControllerConfig.default('force', variant='model_eso'))
    plant = SeaPlant(P, old.dt)
    for _ in range(200):
        plant.step(old.step(plant.measure(), 0.5))
    assert abs(old.last_torque) > 1e-4
    limit = 0.01                                              # N m/s: 1e-5 N m per period
    new = make_controller(ControllerConfig.default('force', variant='split_eso',
                                                   torque_rate_limit=limit))
    new.transfer_state_from(old)
    assert new.last_torque == old.last_torque
    u = new.step(plant.measure(), 0.5)
    assert abs(u - old.last_torque) <= limit * new.dt * (1 + 1e-12)


@pytest.mark.parametrize('variant', ['ladrc', 'model_eso', 'split_eso', 'dob'])
def test_force_variants_share_the_reference_filter_states_by_name(variant):
    """A swap between force variants keeps P_F's state: its two states carry one name."""
    controller = make_controller(ControllerConfig.default('force', variant=variant))
    assert controller.state_names[-2:] == ('reference.pf_0', 'reference.pf_1')
    other = make_controller(ControllerConfig.default('force', variant='ladrc'))
    plant = SeaPlant(P, other.dt)
    for _ in range(50):
        plant.step(other.step(plant.measure(), 0.5))
    controller.transfer_state_from(other)
    np.testing.assert_array_equal(controller.state[-2:], other.state[-2:])
    assert np.any(other.state[-2:] != 0.0)


def test_observer_state_names_are_the_physical_quantities():
    names = {(m, v): make_controller(ControllerConfig.default(m, variant=v)).state_names
             for m, v in [('force', 'ladrc'), ('force', 'model_eso'), ('force', 'split_eso'),
                          ('position', 'eladrc'), ('position', 'gpio')]}
    assert names['force', 'ladrc'][:3] == ('theta_m', 'omega_m', 'f')
    assert names['force', 'model_eso'][:6] == ('theta_m', 'theta_l', 'omega_m', 'omega_l',
                                               'f1', 'f2')
    assert set(names['force', 'split_eso'][:6]) == set(names['force', 'model_eso'][:6])
    assert names['position', 'eladrc'] == ('theta_l', "theta_l'", "theta_l''", "theta_l'''",
                                           'f')
    assert names['position', 'gpio'][4:] == ('f1', 'f2', "f2'", "f2''")


def test_config_replace_rejects_unknown_settings_by_name():
    config = ControllerConfig.default('force')
    with pytest.raises(DesignError, match=r"^unknown controller setting\(s\) \['bandwidth', "
                                          r"'gain'\]$"):
        config.replace(gain=1.0, bandwidth=2.0)
    assert config.replace(rate=500.0).rate == 500.0 and config.rate == 1000.0
    with pytest.raises(DesignError, match=r"^mode must be one of \['force', 'position'\], "
                                          r"got 'torque'$"):
        ControllerConfig.default('torque')


def test_design_dob_checks_its_cutoff_itself():
    from sea_adrc_ros.core.laws import design_dob
    assert design_dob(P, 0.5, 1e-3).omega_q == 0.5            # a slow Q-filter is fine
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(DesignError, match=r'^Q-filter cutoff must be > 0 rad/s, got '):
            design_dob(P, bad, 1e-3)
    with pytest.raises(DesignError, match=r'^Q-filter cutoff 3141.6 rad/s is beyond the Nyquist '
                                          r'frequency 3141.6 rad/s of the 1000 Hz rate$'):
        design_dob(P, 3141.6, 1e-3)
    with pytest.raises(DesignError, match='beyond the Nyquist'):
        design_dob(P, math.pi / 2e-3, 2e-3)                    # exactly at Nyquist
    design_dob(P, 0.999 * math.pi / 2e-3, 2e-3)


def test_make_controller_applies_changes_to_the_given_config():
    position = ControllerConfig.default('position', variant='gpio_steady')
    controller = make_controller(position, rate=500.0)
    assert (controller.config.mode, controller.config.variant) == ('position', 'gpio_steady')
    assert controller.config.rate == 500.0 and controller.dt == 2e-3
    assert make_controller(position).config is position
    assert make_controller().config == ControllerConfig()            # force ladrc, 1 kHz
    assert make_controller(variant='dob').config.variant == 'dob'


def test_a_full_compensation_without_the_derivative_states_is_rejected():
    """u_d of eq 36 needs f2' and f2'': an observer with f2 alone cannot give them."""
    from sea_adrc_ros.core import variants
    cfg = ControllerConfig.default('position', variant='gpio')
    with pytest.raises(DesignError, match=r'^u_d needs disturbance derivatives \[\(1, 1\), '
                                          r'\(1, 2\)\] that this observer does not estimate$'):
        variants._design_position_generalized(cfg, (1, 1), False)
    design = variants._design_position_generalized(cfg, (1, 1), True)   # steady: fine
    assert set(design.info['u_d']) == {'f1', 'f2'}


def test_u_d_needs_the_input_relative_degree_to_be_the_order():
    """Eq 36 holds only if C A^i B_u = 0 for i < n - 1 (relative degree n)."""
    from sea_adrc_ros.core.laws import disturbance_compensation
    A = np.eye(3, k=1)                                       # triple integrator, y = x1
    C = np.array([[1.0, 0.0, 0.0]])
    B_f = np.array([[0.0], [0.0], [1.0]])
    for B_u in ([0.0, 1e6, 0.0], [1.0, 0.0, 0.0]):          # relative degree 2, then 1
        with pytest.raises(DesignError, match=r'^u_d of eq 36 needs the input relative degree '
                                              r'to equal the order 3; Markov parameters'):
            disturbance_compensation(A, np.array(B_u), B_f, C, np.zeros(3))
    # a Markov parameter below 1e-12 of the largest counts as zero: relative degree 2 here
    A2 = np.eye(2, k=1)
    D = disturbance_compensation(A2, np.array([1e-12, 1e3]), np.array([[0.0], [1.0]]),
                                 np.array([[1.0, 0.0]]), np.zeros(2))
    # y'' = x2' = 1e3 u + f: u_d = -f/1e3 cancels f
    np.testing.assert_allclose(D, [[-1e-3, 0.0]], atol=1e-15)
    with pytest.raises(DesignError, match='relative degree'):
        disturbance_compensation(A2, np.array([1e-8, 1e3]), np.array([[0.0], [1.0]]),
                                 np.array([[1.0, 0.0]]), np.zeros(2))


def test_plant_takes_profile_objects_for_both_torques_and_a_column_initial_state():
    from sea_adrc_ros.core.profiles import Constant, Step
    plant = SeaPlant(P, 1e-3, load_torque=Step(0.0, 0.0, 0.2), motor_torque=Constant(1e-4),
                     x0=np.array([[0.1], [0.0], [0.0], [0.0]]))
    assert plant.x.shape == (4,) and plant.x[0] == 0.1
    assert plant.external_motor_torque() == 1e-4 and plant.external_load_torque() == 0.2
    assert type(Constant(3).level) is float                # stored converted


def test_measurement_noise_is_the_seeded_generators_draw_added_per_channel():
    std_deg = (1.0, 3.0)
    plant = SeaPlant(P, 1e-3, noise_std_deg=std_deg, seed=11, x0=[0.5, -0.2, 0.0, 0.0])
    draws = np.random.default_rng(11).standard_normal((3, 2)) * np.deg2rad(std_deg)
    for draw in draws:
        np.testing.assert_allclose(np.subtract(plant.measure(), [0.5, -0.2]), draw,
                                   rtol=1e-12, atol=1e-15)


def test_split_channel_refuses_channels_coupled_through_unmeasured_states():
    from sea_adrc_ros.core.observers import extend, split_channel
    A = np.zeros((4, 4))
    A[0, 2] = A[1, 3] = 1.0
    A[2, 3] = -0.5                                   # motor acceleration from load velocity
    model = extend(A, [[0.0], [0.0], [1.0], [0.0]], [[0, 0], [0, 0], [1, 0], [0, 1]],
                   [[1, 0, 0, 0], [0, 1, 0, 0]], (1, 1), ('a', 'b', 'c', 'd'), ('u',),
                   ('a', 'b'), ('f1', 'f2'), (0, 1, 0, 1))
    with pytest.raises(DesignError, match=r'^channels are coupled through unmeasured states; '
                                          r'they cannot be split$'):
        split_channel(model, 0)


def test_channel_outputs_must_measure_one_state_with_unit_gain():
    from sea_adrc_ros.core.observers import extend, split_channel
    A = np.zeros((4, 4))
    A[0, 2] = A[1, 3] = 1.0
    for C in ([[2, 0, 0, 0], [0, 1, 0, 0]], [[1, 1, 0, 0], [0, 1, 0, 0]]):
        model = extend(A, [[0.0], [0.0], [1.0], [0.0]], [[0, 0], [0, 0], [1, 0], [0, 1]],
                       C, (1, 1), ('a', 'b', 'c', 'd'), ('u',), ('a', 'b'), ('f1', 'f2'),
                       (0, 1, 0, 1))
        with pytest.raises(DesignError, match=r'^output a must measure one state directly for '
                                              r'the channel structure, got C row'):
            split_channel(model, 1)


def test_rate_limit_passes_small_changes_and_clips_large_ones_to_the_bound():
    """A rate limit of R N m/s allows exactly R dt per period, in either direction."""
    R = 2.0
    controller = make_controller(ControllerConfig.default('force', variant='model_eso',
                                                          torque_rate_limit=R))
    du = R * controller.dt                                  # 2e-3 N m per period
    free = make_controller(ControllerConfig.default('force', variant='model_eso'))
    y = (0.0, 0.0)
    small = free.step(y, 1e-4)                              # unlimited command, |u| < du
    assert abs(small) < du
    assert controller.step(y, 1e-4) == small and not controller.saturated
    big = free.step(y, 10.0)                                # a large positive command
    assert big > small + du
    assert controller.step(y, 10.0) == pytest.approx(small + du, abs=1e-15)
    assert controller.saturated and controller.unsaturated_torque == pytest.approx(big)
    last = controller.last_torque
    assert controller.step(y, -10.0) == pytest.approx(last - du, abs=1e-15)
    assert controller.steps == 3


def test_rate_limit_follows_the_applied_torque_in_open_loop_reevaluation():
    R = 1.0
    controller = make_controller(ControllerConfig.default('force', variant='ladrc',
                                                          torque_rate_limit=R))
    du = R * controller.dt
    controller.step((0.0, 0.0), 5.0, applied=0.3)           # the plant really got 0.3 N m
    assert controller.last_torque == 0.3
    u = controller.step((0.0, 0.0), 5.0, applied=0.3)
    assert u == pytest.approx(0.3 + du, abs=1e-15)          # limited around 0.3, not 0 + du


def test_design_eso_checks_its_own_arguments():
    from sea_adrc_ros.core.observers import design_eso, extend
    model = extend([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[0.0], [1.0]], [[1.0, 0.0]],
                   (1,), ('x', 'v'), ('u',), ('x',), ('f',))
    with pytest.raises(DesignError, match=r"^ESO form must be one of \('current', "
                                          r"'predictor'\), got 'future'$"):
        design_eso(model, 40.0, 1e-3, 'future')
    for bad in (0.0, -1.0, math.nan):
        with pytest.raises(DesignError, match=r'^observer bandwidth must be > 0 rad/s, got '):
            design_eso(model, bad, 1e-3)
        with pytest.raises(DesignError, match=r'^sample period must be > 0 s, got '):
            design_eso(model, 40.0, bad)
    with pytest.raises(DesignError, match=r'^observer bandwidth 4000.0 rad/s is beyond the '
                                          r'Nyquist frequency 3141.6 rad/s of the 1000 Hz '
                                          r'rate$'):
        design_eso(model, 4000.0, 1e-3)
    eso = design_eso(model, 40.0, 1e-3, 'predictor')
    np.testing.assert_allclose(np.abs(np.linalg.eigvals(eso.Phi - eso.L_pred @ model.C)),
                               math.exp(-0.04), rtol=1e-4)


@pytest.mark.parametrize('mode,variant', [('force', 'split_eso'), ('position', 'eladrc'),
                                          ('position', 'gpio'), ('position', 'model_eso')])
def test_predictor_estimates_do_not_see_this_steps_sample(mode, variant):
    """x[k|k-1] (predictor) is fixed before y_k arrives; x[k|k] (current) moves with it."""
    estimates = {}
    for form in ('predictor', 'current'):
        for y in ((0.0, 0.0), (0.01, 0.002)):
            c = make_controller(ControllerConfig.default(mode, variant=variant, eso_form=form))
            c.step(y, 0.0)
            estimates[form, y] = c.estimates()
    np.testing.assert_array_equal(estimates['predictor', (0.0, 0.0)],
                                  estimates['predictor', (0.01, 0.002)])
    assert np.any(estimates['current', (0.0, 0.0)] != estimates['current', (0.01, 0.002)])


def test_scenario_record_carries_the_run_configuration():
    from sea_adrc_ros.core.runner import run_scenario
    from sea_adrc_ros.core.scenario import scenario_from_dict
    sc = scenario_from_dict({'name': 'rec', 'mode': 'force', 'duration': 0.02,
                             'controllers': ['ladrc'], 'controller_model': {'I_L': 0.03},
                             'load_torque': {'type': 'step', 'time': 0.01, 'final': 0.1},
                             'motor_torque': {'type': 'step', 'time': 0.015, 'final': 1e-4}})
    record = run_scenario(sc, 'ladrc', rate=500.0)
    assert (record.label, record.variant, record.mode, record.scenario) == ('ladrc', 'ladrc',
                                                                            'force', 'rec')
    assert record.rate == 500.0 and record.model.I_L == 0.03
    assert record.source == 'offline' and record.has_truth is True
    assert record.estimate_names == ('theta_m', 'omega_m', 'f')
    assert record.estimates.shape == (10, 3) and np.all(np.isfinite(record.estimates))
    assert tuple(record.events) == (0.01, 0.015)             # load and motor events
    assert record.configuration['controller'].rate == 500.0
    assert record.configuration['controller'].variant == 'ladrc'
    assert record.configuration['plant'] == sc.plant
    assert sc.disturbance_events() == (0.01, 0.015)


def test_format_metric_for_tables():
    from sea_adrc_ros.core.metrics import format_metric
    assert (format_metric(True), format_metric(False)) == ('yes', 'no')
    assert format_metric(None) == '-' and format_metric(math.nan) == '-'
    assert format_metric(math.inf) == '-' and format_metric(-math.inf) == '-'
    assert format_metric(0.123456) == '0.1235' and format_metric(3) == '3'
    assert format_metric(12345.0) == '1.234e+04'


@pytest.mark.parametrize('variant', ['ladrc', 'model_eso', 'split_eso', 'dob'])
def test_every_force_summary_prints_the_pd_gains_of_eq_12(variant):
    from sea_adrc_ros.core.summary import design_summary
    text = design_summary(make_controller(ControllerConfig.default('force', variant=variant)))
    assert '\n  k1 = [100]\n  k2 = [20]\n' in text                    # (s + 10)^2
    if variant in ('ladrc', 'model_eso'):
        assert '\n  eso: states theta_m, ' in text


def test_position_summary_u_d_line_format():
    from sea_adrc_ros.core.summary import design_summary
    text = design_summary(make_controller(ControllerConfig.default('position',
                                                                   variant='model_eso')))
    line = [x for x in text.splitlines() if x.startswith('  u_d = ')][0]
    assert line == f'  u_d = ({-P.I_M:.6g}) f1_hat + ({line.split("(")[2].split(")")[0]}) f2_hat'


def test_scenario_messages_and_low_rates():
    from sea_adrc_ros.core.scenario import scenario_from_dict
    with pytest.raises(ValueError, match=r'^a scenario must be a mapping$'):
        scenario_from_dict([1, 2])
    with pytest.raises(ValueError, match=r'^noise_std_deg needs 2 values, initial_state 4$'):
        scenario_from_dict({'name': 'x', 'mode': 'force', 'duration': 1,
                            'noise_std_deg': [1.0]})
    # 0.5 Hz passes the scenario's own check (> 0); the controller's range then refuses it
    with pytest.raises(ValueError, match=r'^scenario x, controller ladrc: rate must be'):
        scenario_from_dict({'name': 'x', 'mode': 'force', 'duration': 1, 'rate': 0.5,
                            'controllers': ['ladrc']})


def test_design_eso_bandwidth_edges_and_extend_orders():
    from sea_adrc_ros.core.observers import design_eso, extend
    model = extend([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[0.0], [1.0]], [[1.0, 0.0]],
                   (1,), ('x', 'v'), ('u',), ('x',), ('f',))
    eso = design_eso(model, 0.5, 1e-3)                        # a slow observer is fine
    np.testing.assert_allclose(np.abs(np.linalg.eigvals(eso.Phi - eso.L_pred @ model.C)),
                               math.exp(-0.5e-3), rtol=1e-6)
    with pytest.raises(DesignError, match='beyond the Nyquist'):
        design_eso(model, 2 * math.pi, 0.5)                  # omega dt = pi exactly
    with pytest.raises(ValueError, match=r'^need one extension order >= 1 per disturbance '
                                         r'column, got \(0,\)$'):
        extend([[0.0]], [[1.0]], [[1.0]], [[1.0]], (0,), ('x',), ('u',), ('x',), ('f',))


def test_a_mildly_unstable_sampled_loop_is_rejected_too():
    """ELADRC at 25 Hz: spectral radius about 1.5 (at 20 Hz it is 2.4), at 30 Hz stable."""
    with pytest.raises(DesignError, match=r'the nominal closed loop is unstable \(spectral '
                                          r'radius 1\.5'):
        make_controller(ControllerConfig.default('position', variant='eladrc', rate=25.0))
    assert make_controller(ControllerConfig.default('position', variant='eladrc',
                                                    rate=30.0)).nominal_spectral_radius < 1.0
