"""
Nodes (one node per test, private context): declared parameters against the one table.

Also: every ``config/*.yaml`` holds only parameters its node declares, with values it accepts.
"""
import math
from pathlib import Path

import pytest
from rclpy.parameter import Parameter
from sea_adrc_ros.core.settings import (CONTROLLER_SETTINGS, NODE_SETTINGS, REALTIME_SETTINGS,
                                        setting)
import yaml

CONFIG = Path(__file__).resolve().parents[1] / 'config'


def _flatten(mapping, prefix=''):
    out = {}
    for key, value in mapping.items():
        if isinstance(value, dict):
            out.update(_flatten(value, f'{prefix}{key}.'))
        else:
            out[prefix + key] = value
    return out


def _yaml_parameters(path):
    data = yaml.safe_load(path.read_text())
    assert list(data) == ['/**'] and list(data['/**']) == ['ros__parameters'], path
    return _flatten(data['/**']['ros__parameters'])


def _node_class(path):
    from sea_adrc_ros.nodes.controller_node import ControllerNode
    from sea_adrc_ros.nodes.plant_node import PlantNode
    from sea_adrc_ros.nodes.recorder_node import RecorderNode
    from sea_adrc_ros.nodes.setpoint_node import SetpointNode
    return {'controller': ControllerNode, 'plant': PlantNode, 'setpoint': SetpointNode,
            'recorder': RecorderNode}[path.stem.split('_')[0]]


@pytest.mark.parametrize('mode', ['force', 'position'])
def test_controller_node_declares_the_table_with_its_ranges(ros_context, mode):
    from sea_adrc_ros.nodes.controller_node import ControllerNode
    node = ControllerNode(context=ros_context,
                          parameter_overrides=[Parameter('mode', value=mode)])
    try:
        for s in CONTROLLER_SETTINGS + NODE_SETTINGS + REALTIME_SETTINGS:
            assert node.has_parameter(s.name), s.name
            descriptor = node.describe_parameter(s.name)
            assert descriptor.read_only == s.read_only, s.name
            value = node.get_parameter(s.name).value
            expected = s.node_default_for(mode)   # finite torque limits on a node
            assert value == expected or (s.name == 'mode' and value == mode), s.name
            if s.kind == 'float':
                rng = descriptor.floating_point_range[0]
                assert (rng.from_value, rng.to_value) == s.descriptor_range, s.name
            assert s.unit == '' or f'[{s.unit}]' in descriptor.description, s.name
        # a runtime change outside the table's range is refused (by rclpy, from the range)
        result = node.set_parameters([Parameter('measurement_timeout', value=120.0)])[0]
        assert not result.successful and 'measurement_timeout out of range' in result.reason
        result = node.set_parameters([Parameter('observer_bandwidth', value=-1.0)])[0]
        assert not result.successful and 'observer_bandwidth' in result.reason
    finally:
        node.destroy_node()


@pytest.mark.parametrize('path', sorted(CONFIG.glob('*.yaml')), ids=lambda p: p.name)
def test_each_config_file_holds_only_declared_parameters_with_valid_values(ros_context,
                                                                           path, tmp_path):
    values = _yaml_parameters(path)
    if path.stem == 'recorder' and not values.get('output'):
        values['output'] = str(tmp_path / 'bag.mcap')   # '' would write into the cwd
    node_class = _node_class(path)
    node = node_class(context=ros_context, parameter_overrides=[
        Parameter(name, value=value) for name, value in values.items()])
    try:
        for name, value in values.items():
            assert node.has_parameter(name), f'{path.name}: {name} is not declared'
            got = node.get_parameter(name).value
            if isinstance(value, float) and math.isinf(value):
                assert got == value, name
            elif isinstance(value, list):
                assert list(got) == value, name
            else:
                assert got == value, name
        if node_class.__name__ == 'ControllerNode':
            for name, value in values.items():
                setting(name).check(value, values['mode'])
    finally:
        if hasattr(node, 'close'):
            node.close()
        node.destroy_node()


def test_a_node_limits_the_torque_by_default_and_the_paper_scenarios_do_not(ros_context):
    """Issue 8 item 3: finite node defaults; the scenario files set their own (none)."""
    from sea_adrc_ros.core.scenario import load_scenario
    from sea_adrc_ros.nodes.controller_node import ControllerNode
    import glob
    node = ControllerNode(context=ros_context)
    try:
        config = node.controller.config
        assert (config.torque_limit, config.torque_rate_limit) == (1.0, 100.0)
    finally:
        node.destroy_node()
    # the paper's scenarios (force_*, position_*); an identification scenario limits itself
    for path in glob.glob('config/scenarios/force_*.yaml') + \
            glob.glob('config/scenarios/position_*.yaml'):
        scenario = load_scenario(path)
        for variant in scenario.controllers:
            config = scenario.controller_config(variant)
            assert config.torque_limit == config.torque_rate_limit == float('inf'), path
