"""
Core (no ROS): ``ControllerConfig``'s defaults, settings mapping and validation, by hand values.

The ``{parameter: value}`` mapping a node publishes and a bag keeps (docs/ros.md's names), its
inverse, and ``validate``'s messages and Nyquist boundary, with the values written out
(that the defaults are the table's: ``test_core_settings_table.py``).
"""
import math

import pytest
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.design import DesignError
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.settings import CONTROLLER_SETTINGS


def _message(call):
    """Return the message of the :class:`DesignError` that ``call()`` raises."""
    with pytest.raises(DesignError) as error:
        call()
    return str(error.value)


def test_defaults_per_mode_are_the_papers():
    force, position = ControllerConfig.default(), ControllerConfig.default('position')
    assert (force.mode, force.variant, force.observer_bandwidth, force.control_bandwidth) == \
        ('force', 'ladrc', 40.0, 10.0)
    assert (position.mode, position.variant, position.observer_bandwidth,
            position.control_bandwidth) == ('position', 'eladrc', 40.0, 20.0)
    assert ControllerConfig.default('position', control_bandwidth=5.0,
                                    variant='gpio').control_bandwidth == 5.0
    assert _message(lambda: ControllerConfig.default('torque')) == \
        "mode must be one of ['force', 'position'], got 'torque'"
    assert ControllerConfig(rate=250.0).dt == 0.004


def _gpio():
    model = SeaParameters(I_L=0.05, k=0.5, K_L=0.0)
    return ControllerConfig.default('position', variant='gpio', rate=2000.0,
                                    observer_bandwidth=30.0, torque_limit=1.5,
                                    eso_form='predictor', model=model)


def test_as_settings_uses_the_parameter_names_of_the_table():
    values = _gpio().as_settings()
    expected = {'mode': 'position', 'controller': 'gpio', 'rate': 2000.0,
                'observer_bandwidth': 30.0, 'control_bandwidth': 20.0,
                'feedforward_cutoff': 200.0, 'q_filter_cutoff': 40.0,
                'tdc_inertia': 5.25e-6, 'torque_limit': 1.5, 'torque_rate_limit': math.inf,
                'eso_form': 'predictor',
                'model.I_M': 5.25e-6, 'model.I_L': 0.05, 'model.C_M': 4.5356e-6,
                'model.C_L': 0.4697, 'model.K_L': 0.0, 'model.k': 0.5, 'model.N': 20.0}
    for name, value in expected.items():
        assert values[name] == value, name
    # every entry of the table, and nothing else (a setting added later is mapped too)
    assert list(values) == [s.name for s in CONTROLLER_SETTINGS]


def test_from_settings_inverts_as_settings_and_starts_from_the_modes_defaults():
    config = _gpio()
    assert ControllerConfig.from_settings(config.as_settings()) == config
    assert ControllerConfig.from_settings({}) == ControllerConfig.default('force')
    partial = ControllerConfig.from_settings({'mode': 'position', 'model.k': 0.6,
                                              'rate': 500.0})
    assert partial == ControllerConfig.default('position', rate=500.0,
                                               model=SeaParameters(k=0.6))
    assert partial.variant == 'eladrc' and partial.control_bandwidth == 20.0
    assert partial.model.I_L == 0.0225                         # Table 1 for the rest
    assert ControllerConfig.from_settings({'controller': 'dob'}).variant == 'dob'
    unknown = {'bogus': 1, 'alpha': 2, 'rate': 10.0}
    assert _message(lambda: ControllerConfig.from_settings(unknown)) == \
        "unknown controller setting(s) ['alpha', 'bogus']"
    assert _message(lambda: ControllerConfig.from_settings({'variant': 'dob'})) == \
        "unknown controller setting(s) ['variant']"            # field names are not names


def test_replace_names_the_unknown_fields():
    assert ControllerConfig().replace(rate=500.0).rate == 500.0
    assert _message(lambda: ControllerConfig().replace(rate=1.0, zeta=1, beta=2)) == \
        "unknown controller setting(s) ['beta', 'zeta']"


def test_validate_names_mode_variant_and_model():
    assert _message(ControllerConfig(mode='torque').validate) == \
        "mode must be one of ['force', 'position'], got 'torque'"
    assert _message(ControllerConfig(variant='gpio').validate) == \
        "controller 'gpio' is not a force controller; choose one of " \
        "['ladrc', 'model_eso', 'split_eso', 'dob', 'tdc']"
    assert _message(ControllerConfig.default('position', variant='dob').validate) == \
        "controller 'dob' is not a position controller; choose one of " \
        "['eladrc', 'gpio', 'gpio_steady', 'model_eso']"
    assert _message(ControllerConfig(model={'k': 0.48}).validate) == \
        'model must be SeaParameters'


def test_validate_reports_the_table_checks_as_design_errors():
    assert _message(ControllerConfig(rate=0.5).validate) == \
        'rate must be a number in [1, 100000], got 0.5'
    assert _message(ControllerConfig(torque_limit=0.0).validate) == \
        'torque_limit must be a number > 0, got 0.0'
    assert _message(ControllerConfig(eso_form='fused').validate) == \
        "eso_form must be one of ['current', 'predictor'], got 'fused'"
    assert _message(ControllerConfig(observer_bandwidth=math.inf).validate) == \
        'observer_bandwidth must be finite'
    ControllerConfig(torque_limit=math.inf, torque_rate_limit=math.inf).validate()
    # the checks run in table order: rate before the bandwidths
    assert _message(ControllerConfig(rate=0.0, control_bandwidth=-1.0).validate).startswith(
        'rate ')


@pytest.mark.parametrize('name', ['observer_bandwidth', 'control_bandwidth',
                                  'feedforward_cutoff'])
def test_the_nyquist_boundary_is_exclusive(name):
    rate = 100.0
    nyquist = math.pi * rate                                    # 314.159... rad/s
    below = math.nextafter(nyquist, 0.0)
    base = {'rate': rate, 'observer_bandwidth': 40.0, 'control_bandwidth': 10.0,
            'feedforward_cutoff': 40.0}
    ControllerConfig.default('force', **dict(base, **{name: below})).validate()
    assert _message(ControllerConfig.default('force', **dict(base, **{name: nyquist})).validate) \
        == f'{name} 314.159 rad/s is at or beyond the Nyquist frequency 314.2 rad/s of the ' \
           '100 Hz rate'


def test_nyquist_applies_only_where_the_variant_uses_the_setting():
    high = 1e9
    ControllerConfig.default('force', variant='ladrc', q_filter_cutoff=high).validate()
    ControllerConfig.default('position', variant='gpio', feedforward_cutoff=high,
                             q_filter_cutoff=high).validate()
    assert _message(ControllerConfig.default('force', variant='dob',
                                             q_filter_cutoff=high).validate) == \
        'q_filter_cutoff 1e+09 rad/s is at or beyond the Nyquist frequency 3141.6 rad/s ' \
        'of the 1000 Hz rate'
    # tdc_inertia is not a bandwidth: any positive inertia passes the Nyquist check
    ControllerConfig.default('force', variant='tdc', tdc_inertia=high).validate()
