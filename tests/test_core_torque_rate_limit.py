"""
Core (no ROS): the torque rate limit: exactly ``R dt`` per period, from the applied torque.

A small change passes unchanged and a large one is clipped to the bound in either direction
(saturated, with the unsaturated torque kept); in an open-loop re-evaluation the limit acts
around the torque the plant really got, not around the controller's own last command.
"""
import pytest
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.controllers import make_controller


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
