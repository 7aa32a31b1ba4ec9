"""
Core (no ROS): time-delay control's own argument check, its summary and design record.

Written against the mutation run's survivors in ``core/tdc.py`` and ``core/summary.py``
(docs/testing.md). ``ControllerConfig.validate`` rejects a bad ``tdc_inertia`` first, so the
design's own check is reached by calling ``design_force_tdc`` directly, as a caller that
builds a ``Design`` without the config's validation would.
"""
import math

import pytest
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.controllers import make_controller
from sea_adrc_ros.core.design import DesignError
from sea_adrc_ros.core.summary import design_summary
from sea_adrc_ros.core.tdc import design_force_tdc

I_M = 5.25e-6
"""Table 1's motor inertia [kg m^2], TDC's default ``Mbar``."""


@pytest.mark.parametrize('mbar', [0.0, -I_M, math.inf, math.nan, True, '5e-6', None])
def test_design_refuses_an_inertia_that_is_not_a_finite_positive_number(mbar):
    config = ControllerConfig.default('force', variant='tdc', tdc_inertia=mbar)
    with pytest.raises(DesignError) as error:
        design_force_tdc(config)
    assert str(error.value) == f'tdc_inertia must be a finite number > 0 [kg m^2], got {mbar!r}'


@pytest.mark.parametrize('mbar', [I_M, 1, 1e-300])
def test_design_takes_any_finite_positive_inertia(mbar):
    design = design_force_tdc(ControllerConfig.default('force', variant='tdc', tdc_inertia=mbar))
    assert design.info['tdc_inertia'] == float(mbar)
    assert isinstance(design.info['tdc_inertia'], float)


def test_summary_and_design_record_of_tdc():
    controller = make_controller(ControllerConfig.default('force', variant='tdc', rate=2000.0,
                                                          tdc_inertia=1.5 * I_M))
    # Mbar = 1.5 I_M: inside TDC's stable range m < 2 - 4 omega_c dt (core/tdc.py)
    # k1 = omega_c^2 = 100 and k2 = 2 omega_c = 20 at omega_c = 10 rad/s (eq 12); L = 1/rate
    lines = design_summary(controller).split('\n')
    assert lines[:4] == [
        'force tdc at 2000 Hz: omega_o 40, omega_c 10 rad/s, ESO form current',
        '  tdc: time-delay control, Mbar 7.875e-06 kg m^2, L = 0.0005 s',
        '  k1 = [100]',
        '  k2 = [20]']
    assert lines[4].startswith('  nominal closed-loop spectral radius ') and len(lines) == 5
    assert [block.name for block in controller.design.observers] == ['tdc']
    assert controller.design.info == {'k1': 100.0, 'k2': 20.0, 'tdc_inertia': 1.5 * I_M,
                                      'L': 0.0005}
