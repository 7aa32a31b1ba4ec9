"""
A parameter change is committed whole or not at all (issue 21 item 4, as control_toolbox's PidROS).

``nodes.parameters.CandidateSettings`` maps one change (``set_parameters_atomically``, or each
parameter of ``set_parameters``) onto a candidate controller of every affected actuator; the
node swaps them in only if every one is built.
"""
import math

import pytest
from rclpy.parameter import Parameter
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.controllers import make_controller
from sea_adrc_ros.nodes.controller_node import ControllerNode

LEG = {'actuators': ['hip', 'knee'], 'mode': 'position', 'knee.mode': 'force',
       'torque_limit': math.inf}


@pytest.fixture
def leg(ros_context):
    node = ControllerNode(context=ros_context, parameter_overrides=[
        Parameter(k, value=v) for k, v in LEG.items()])
    yield node
    node.destroy_node()


def test_one_bad_actuator_refuses_the_whole_change_and_keeps_every_controller(leg):
    before = list(leg.bank.controllers)
    result = leg.set_parameters_atomically([Parameter('hip.observer_bandwidth', value=40.0),
                                            Parameter('knee.observer_bandwidth', value=1e9)])
    assert not result.successful and result.reason.startswith('knee: ')
    assert leg.bank.controllers == before          # the same objects: nothing swapped
    assert leg.get_parameter('hip.observer_bandwidth').value is None
    # a later change of knee alone builds knee only; hip keeps its controller
    assert leg.set_parameters([Parameter('knee.observer_bandwidth', value=40.0)])[0].successful
    assert leg.bank.controllers[0] is before[0]
    assert leg.bank.controllers[1].config.observer_bandwidth == 40.0


def test_a_refused_reason_is_the_cores_design_error_unchanged(ros_context):
    """The single form names no actuator: the reason is the core's own text."""
    node = ControllerNode(context=ros_context)
    try:
        config = ControllerConfig.default('force', observer_bandwidth=1e9)
        with pytest.raises(ValueError) as core:
            make_controller(config)
        result = node.set_parameters([Parameter('observer_bandwidth', value=1e9)])[0]
        assert not result.successful and result.reason == str(core.value)
    finally:
        node.destroy_node()


def test_a_node_level_change_builds_only_the_actuators_that_follow_it(leg):
    assert leg.set_parameters([Parameter('knee.control_bandwidth', value=12.0)])[0].successful
    knee = leg.bank.controllers[1]
    assert leg.set_parameters([Parameter('control_bandwidth', value=9.0)])[0].successful
    assert leg.bank.controllers[1] is knee          # knee has its own: not rebuilt
    assert leg.bank.controllers[0].config.control_bandwidth == 9.0
