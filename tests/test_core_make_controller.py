"""
Core (no ROS): building a controller from a configuration and changes to it.

``ControllerConfig.replace`` names unknown settings and leaves the original alone, an unknown
mode is refused by name, and ``make_controller`` applies its changes to the configuration it
is given (or to the default one: force ladrc at 1 kHz).
"""
import pytest
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.controllers import make_controller
from sea_adrc_ros.core.design import DesignError


def test_config_replace_rejects_unknown_settings_by_name():
    config = ControllerConfig.default('force')
    with pytest.raises(DesignError, match=r"^unknown controller setting\(s\) \['bandwidth', "
                                          r"'gain'\]$"):
        config.replace(gain=1.0, bandwidth=2.0)
    assert config.replace(rate=500.0).rate == 500.0 and config.rate == 1000.0
    with pytest.raises(DesignError, match=r"^mode must be one of \['force', 'position'\], "
                                          r"got 'torque'$"):
        ControllerConfig.default('torque')


def test_make_controller_applies_changes_to_the_given_config():
    position = ControllerConfig.default('position', variant='gpio_steady')
    controller = make_controller(position, rate=500.0)
    assert (controller.config.mode, controller.config.variant) == ('position', 'gpio_steady')
    assert controller.config.rate == 500.0 and controller.dt == 2e-3
    assert make_controller(position).config is position
    assert make_controller().config == ControllerConfig()            # force ladrc, 1 kHz
    assert make_controller(variant='dob').config.variant == 'dob'
