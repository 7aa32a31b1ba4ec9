"""Core (no ROS): the design summary prints what was designed, checked against closed forms."""
import math
import re

import control
import numpy as np
import pytest
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.controllers import make_controller
from sea_adrc_ros.core.model import canonical_form, state_space
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.summary import design_summary

P = SeaParameters()


def _vector(text, key):
    """Return the numbers printed as ``key = [a, b, ...]`` in ``text``."""
    found = re.search(rf'^\s*{re.escape(key)} = \[([^\]]*)\]$', text, re.MULTILINE)
    assert found, f'{key} not in\n{text}'
    return np.array([float(v) for v in found.group(1).split(', ')])


def _summary(mode, variant, **changes):
    return design_summary(make_controller(ControllerConfig.default(mode, variant=variant,
                                                                   **changes)))


def test_ladrc_summary_header_gains_and_observer_poles():
    text = _summary('force', 'ladrc', rate=500.0, observer_bandwidth=30.0)
    lines = text.splitlines()
    assert lines[0] == 'force ladrc at 500 Hz: omega_o 30, omega_c 10 rad/s, ESO form current'
    assert lines[1] == '  eso: states theta_m, omega_m, f; outputs theta_m'
    assert _vector(text, 'b') == pytest.approx([1 / P.I_M], rel=1e-5)        # 190476
    assert _vector(text, 'k1') == pytest.approx([100.0]) and \
        _vector(text, 'k2') == pytest.approx([20.0])                          # (s + 10)^2
    # the observer gain from an independent Ackermann on the exact ZOH of the chain
    # [theta, omega, f]: Phi = [[1, T, b T^2/2 ...]] has b only in Gamma, so Phi is the
    # triple integrator's and eig(Phi - L C) = exp(-30 T) three times
    T = 1 / 500.0
    Phi = np.array([[1.0, T, T ** 2 / 2], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
    z0 = math.exp(-30.0 * T)
    L = np.asarray(control.acker(Phi.T, np.array([[1.0], [0.0], [0.0]]), [z0] * 3)).ravel()
    assert _vector(text, 'L_pred[:, theta_m]') == pytest.approx(L, rel=1e-5)
    poles_line = [line for line in lines if 'eig(Phi - L C)' in line][0]
    assert poles_line.endswith(f'of exp(-omega_o dt) = {z0:.6f}')
    assert float(poles_line.split('within ')[1].split(' ')[0]) < 1e-3       # a triple pole
    radius = float(lines[-1].split()[-1])
    assert lines[-1].startswith('  nominal closed-loop spectral radius ')
    assert 0.99 < radius < 1.0
    assert 'u_d' not in text and 'K_x' not in text


def test_dob_summary_names_its_q_filter_and_split_eso_both_channels():
    text = _summary('force', 'dob', q_filter_cutoff=60.0)
    assert '  dob: DOB, Q-filter 60 rad/s' in text.splitlines()
    assert 'L_pred' not in text and 'b = ' not in text
    assert _vector(text, 'k1') == pytest.approx([100.0])
    text = _summary('force', 'split_eso', eso_form='predictor')
    assert text.splitlines()[0].endswith('ESO form predictor')
    assert '  motor_eso: states theta_m, omega_m, f1; outputs theta_m' in text
    assert '  load_eso: states theta_l, omega_l, f2; outputs theta_l' in text
    assert len(_vector(text, 'L_pred[:, theta_m]')) == 3
    assert len(_vector(text, 'L_pred[:, theta_l]')) == 3


def test_gpio_summary_reference_scaling_and_disturbance_terms_by_hand():
    text = _summary('position', 'gpio')
    assert text.splitlines()[0] == ('position gpio at 1000 Hz: omega_o 40, omega_c 20 rad/s, '
                                    'ESO form current')
    # at rest with theta_L = 1: spring torque K_L = k (theta_M/N - 1), torque u = K_L/N
    n_x = _vector(text, 'N_x')
    assert n_x[:2] == pytest.approx([P.N * (1 + P.K_L / P.k), 1.0], rel=1e-5)
    assert n_x[2:] == pytest.approx([0.0, 0.0], abs=1e-12)
    assert _vector(text, 'N_u') == pytest.approx([P.K_L / P.N], rel=1e-5)
    # K_x puts all four poles of A + B_u K_x at -20: (s + 20)^4
    m = state_space(P)
    k_x = _vector(text, 'K_x')
    closed = np.poly(m.A + m.B_u @ k_x[None, :])
    assert closed == pytest.approx(np.poly([-20.0] * 4), rel=1e-4)
    u_d = re.search(r'^  u_d = (.*)$', text, re.MULTILINE).group(1)
    terms = {name: float(v) for v, name in re.findall(r'\(([-0-9.e+]+)\) (\S+)_hat', u_d)}
    assert list(terms) == ['f1', 'f2', "f2'", "f2''"]
    assert terms['f1'] == pytest.approx(-P.I_M, rel=1e-5)        # f1 enters as u/I_M does
    # f2'' reaches theta_L'''' directly: u_d must cancel it through b = k/(N I_L I_M)
    assert terms["f2''"] == pytest.approx(-1.0 / canonical_form(P)[1], rel=1e-5)
    assert len(_vector(text, 'L_pred[:, theta_m]')) == 8


def test_steady_summaries_list_only_the_disturbances_they_compensate():
    text = _summary('position', 'gpio_steady')
    u_d = re.search(r'^  u_d = (.*)$', text, re.MULTILINE).group(1)
    assert 'f1_hat' in u_d and 'f2_hat' in u_d and "f2'_hat" not in u_d
    text = _summary('position', 'model_eso')
    assert '  eso: states theta_m, theta_l, omega_m, omega_l, f1, f2; outputs theta_m, ' \
           'theta_l' in text


def test_eladrc_summary_canonical_coefficients_and_binomial_gains():
    text = _summary('position', 'eladrc', control_bandwidth=10.0)
    a, b = canonical_form(P)
    assert _vector(text, 'b') == pytest.approx([b], rel=1e-5)
    assert _vector(text, 'a') == pytest.approx(a, rel=1e-5)
    assert _vector(text, 'k') == pytest.approx([1e4, 4e3, 600.0, 40.0])   # (s + 10)^4
    assert '  eso: states theta_l, ' in text and len(_vector(text, 'L_pred[:, theta_l]')) == 5


@pytest.mark.parametrize('mode', ['force', 'position'])
def test_an_open_loop_summary_says_there_is_no_loop_to_check(mode):
    # open_loop has no observer, no gains and no nominal loop (SeaController does not check
    # one): the summary says so instead of failing on the missing spectral radius
    text = _summary(mode, 'open_loop')
    assert text.splitlines()[1:] == [
        '  open loop: the setpoint is the motor torque, no closed loop to check']


# -- the lines of the gains and of u_d ------------------------------------------------------------
@pytest.mark.parametrize('variant', ['ladrc', 'model_eso', 'split_eso', 'dob'])
def test_every_force_summary_prints_the_pd_gains_of_eq_12(variant):
    from sea_adrc_ros.core.summary import design_summary
    text = design_summary(make_controller(ControllerConfig.default('force', variant=variant)))
    assert '\n  k1 = [100]\n  k2 = [20]\n' in text                    # (s + 10)^2
    if variant in ('ladrc', 'model_eso'):
        assert '\n  eso: states theta_m, ' in text


def test_the_position_summary_writes_u_d_with_its_two_coefficients():
    from sea_adrc_ros.core.summary import design_summary
    text = design_summary(make_controller(ControllerConfig.default('position',
                                                                   variant='model_eso')))
    line = [x for x in text.splitlines() if x.startswith('  u_d = ')][0]
    assert line == f'  u_d = ({-P.I_M:.6g}) f1_hat + ({line.split("(")[2].split(")")[0]}) f2_hat'
