"""Core (no ROS): parameter validation and the state-space entries of eqs 1-3, 13-15 by hand."""
import math
import re

import numpy as np
import pytest
from sea_adrc_ros.core.model import (load_torque_input, motor_torque_input, spring_torque,
                                     STATE_NAMES, state_space)
from sea_adrc_ros.core.params import SEA_FIELDS, SEA_UNITS, SeaParameters, TABLE_1


def test_zero_is_allowed_where_the_range_is_nonnegative():
    p = SeaParameters(C_M=0, C_L=0.0, K_L=0)
    assert (p.C_M, p.C_L, p.K_L) == (0.0, 0.0, 0.0)
    assert p.damping_ratio == math.inf                 # no motor damping to compare with


@pytest.mark.parametrize('name', ['I_M', 'I_L', 'k', 'N'])
def test_positive_fields_reject_zero_and_negative_values(name):
    for value in (0.0, -1.0):
        with pytest.raises(ValueError, match=f'SEA parameter {name} must be > 0, got '
                                             f'{value!r}'):
            SeaParameters(**{name: value})


@pytest.mark.parametrize('name', ['C_M', 'C_L', 'K_L'])
def test_nonnegative_fields_reject_negative_values(name):
    with pytest.raises(ValueError, match=f'SEA parameter {name} must be >= 0, got -0.5'):
        SeaParameters(**{name: -0.5})


@pytest.mark.parametrize('value', [True, None, '1.0', [1.0]])
def test_non_numbers_are_rejected_naming_the_field(value):
    with pytest.raises(ValueError, match=f'SEA parameter k must be a number, got '
                                         f'{re.escape(repr(value))}'):
        SeaParameters(k=value)


@pytest.mark.parametrize('value', [math.inf, -math.inf, math.nan])
def test_non_finite_values_are_rejected(value):
    with pytest.raises(ValueError, match=f'SEA parameter C_L must be finite, got {value!r}'):
        SeaParameters(C_L=value)


def test_integers_are_stored_as_floats():
    p = SeaParameters(N=50, k=2)
    assert p.N == 50.0 and type(p.N) is float and type(p.k) is float
    assert all(type(v) is float for v in p.as_dict().values())


def test_from_mapping_starts_from_its_base_and_names_unknown_keys():
    base = SeaParameters(I_L=2.25)
    p = SeaParameters.from_mapping({'k': 1.0}, base=base)
    assert (p.I_L, p.k, p.N) == (2.25, 1.0, 20.0)
    assert SeaParameters.from_mapping({'k': 1.0}).I_L == 0.0225         # default base: Table 1
    assert SeaParameters.from_mapping(None) == TABLE_1
    assert SeaParameters.from_mapping({}, base=base) == base
    with pytest.raises(ValueError, match=r"unknown SEA parameter\(s\) \['J_M', 'kk'\]; known: "
                                         r"\['I_M', 'I_L', 'C_M', 'C_L', 'K_L', 'k', 'N'\]"):
        SeaParameters.from_mapping({'kk': 1.0, 'J_M': 2.0, 'k': 3.0})
    with pytest.raises(ValueError, match='must be > 0'):
        SeaParameters.from_mapping({'N': 0.0})           # the result is validated too


def test_replace_validates_and_as_dict_round_trips():
    p = TABLE_1.replace(K_L=0.5)
    assert p.K_L == 0.5 and TABLE_1.K_L == 0.16
    with pytest.raises(ValueError, match='K_L must be >= 0'):
        TABLE_1.replace(K_L=-1.0)
    d = p.as_dict()
    assert d == {'I_M': 5.25e-6, 'I_L': 0.0225, 'C_M': 4.5356e-6, 'C_L': 0.4697, 'K_L': 0.5,
                 'k': 0.48, 'N': 20.0}
    assert SeaParameters(**d) == p
    assert SEA_FIELDS == ('I_M', 'I_L', 'C_M', 'C_L', 'K_L', 'k', 'N')
    assert set(SEA_UNITS) == set(SEA_FIELDS)


def test_ratios_by_hand_on_round_numbers():
    p = SeaParameters(I_M=1.0, I_L=8.0, C_M=0.5, C_L=6.0, N=2.0)
    assert p.inertia_ratio == 2.0            # 8/(4*1)
    assert p.damping_ratio == 3.0            # 6/(4*0.5)


def test_state_space_entries_by_hand_on_round_numbers():
    # I_M=2, I_L=4, C_M=1, C_L=3, K_L=5, k=8, N=2: eqs 1-2 divided by the inertias
    p = SeaParameters(I_M=2.0, I_L=4.0, C_M=1.0, C_L=3.0, K_L=5.0, k=8.0, N=2.0)
    m = state_space(p)
    np.testing.assert_array_equal(m.A, [[0, 0, 1, 0],
                                        [0, 0, 0, 1],
                                        [-8 / (4 * 2), 8 / (2 * 2), -1 / 2, 0],
                                        [8 / (2 * 4), -(5 + 8) / 4, 0, -3 / 4]])
    np.testing.assert_array_equal(m.B_u, [[0], [0], [0.5], [0]])
    np.testing.assert_array_equal(m.B_f, [[0, 0], [0, 0], [1, 0], [0, 1]])
    np.testing.assert_array_equal(m.C, [[1, 0, 0, 0], [0, 1, 0, 0]])
    np.testing.assert_array_equal(load_torque_input(p), [[0], [0], [0], [0.25]])
    np.testing.assert_array_equal(motor_torque_input(p), [[0], [0], [0.5], [0]])
    assert STATE_NAMES == ('theta_m', 'theta_l', 'omega_m', 'omega_l')


def test_spring_torque_is_k_times_the_deflection():
    p = SeaParameters(k=8.0, N=2.0)
    assert spring_torque(p, 1.0, 0.25) == pytest.approx(8.0 * (0.5 - 0.25))
    np.testing.assert_allclose(spring_torque(p, [0.0, 2.0], [0.5, 0.0]), [-4.0, 8.0])
