"""
Hostile parameter changes and params files (issue 23, cases 6, 8 and 16), as a user makes them.

* ``ros2 param delete`` (``~/set_parameters`` with ``PARAMETER_NOT_SET``) is refused by every
  node of the package, naming the parameter, and the node keeps working (later sets, cleanup
  -> configure);
* stamp and time tolerances that contradict each other are refused with the rule they break,
  at start (one line, exit 1) and on a parameter set, in both topic bindings;
* a params file with no section for the node is a WARN naming its sections and the names
  looked for.
"""
import os
import selectors
import signal
import subprocess
import sys
import time

from _bad_input_helpers import assert_one_line_error, run_console, write_float64_bag
from node_helpers import make_executor, spin_until
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.node import Node
from rclpy.parameter import Parameter
from sea_adrc_ros.nodes.controller_node import ControllerNode
from sea_adrc_ros.nodes.plant_node import PlantNode
from sea_adrc_ros.nodes.recorder_node import make_recorder
from sea_adrc_ros.nodes.replay_node import make_replay
from sea_adrc_ros.nodes.setpoint_node import SetpointNode

BIN = os.path.dirname(sys.executable)
K_FORM = {'actuators': ['hip', 'knee'], 'measurement_timeout': 30.0}
SUCCESS = TransitionCallbackReturn.SUCCESS


def _overrides(params):
    return [Parameter(k, value=v) for k, v in params.items()]


def _make(kind, ctx, tmp_path):
    """Create the node ``kind`` of the package in-process on ``ctx``."""
    if kind == 'controller':
        return ControllerNode(context=ctx, parameter_overrides=_overrides(
            {'measurement_timeout': 30.0}))
    if kind == 'controller K':
        return ControllerNode(context=ctx, parameter_overrides=_overrides(K_FORM))
    if kind == 'plant':
        return PlantNode(context=ctx)
    if kind == 'setpoint':
        return SetpointNode(context=ctx)
    if kind == 'recorder':
        return make_recorder(ctx, str(tmp_path / 'run.mcap'))
    return make_replay(ctx, write_float64_bag(tmp_path / 'in.mcap'))


class ParameterClient:
    """A user's ``ros2 param set/delete``: the node's real ``~/set_parameters`` service."""

    def __init__(self, ctx, node):
        self.node = node
        self.user = Node('param_user', context=ctx)
        self.ex = make_executor(ctx)
        self.ex.add_node(node)
        self.ex.add_node(self.user)
        self.client = self.user.create_client(
            SetParameters, f'{node.get_fully_qualified_name()}/set_parameters')
        assert spin_until(self.ex, self.client.service_is_ready, timeout=10.0)

    def change(self, name, value=None):
        """Set ``name`` to ``value`` (None: PARAMETER_NOT_SET, a delete); return the result."""
        message = ParameterMsg(name=name, value=ParameterValue()) if value is None else \
            Parameter(name, value=value).to_parameter_msg()
        future = self.client.call_async(SetParameters.Request(parameters=[message]))
        assert spin_until(self.ex, future.done, timeout=10.0)
        return future.result().results[0]

    def close(self):
        self.ex.shutdown()
        self.user.destroy_node()
        self.node.destroy_node()


@pytest.fixture
def parameter_client(ros_context, tmp_path):
    """Return a factory of :class:`ParameterClient` s of a node kind; closes them."""
    made = []

    def make(kind):
        made.append(ParameterClient(ros_context, _make(kind, ros_context, tmp_path)))
        return made[-1]
    yield make
    for client in made:
        client.close()


# -- case 6: no parameter can be deleted ------------------------------------------------------
# (node kind, its settable dynamically typed parameter (None: it has none; rclpy refuses to
# undeclare a statically typed or read-only one itself), a settable parameter and a value)
NODES = [('controller', 'torque_excitation', 'torque_excitation', '0.01'),
         ('controller K', 'hip.controller', 'hip.controller', 'model_eso'),
         ('plant', None, 'lockstep_timeout', 5.0),
         ('setpoint', 'profile', 'profile', 0.25),
         ('recorder', None, 'use_sim_time', False),
         ('replay', None, 'use_sim_time', False)]


@pytest.mark.parametrize('kind, dynamic, name, value', NODES, ids=[n[0] for n in NODES])
def test_deleting_a_parameter_is_refused_by_every_node_and_later_sets_work(
        parameter_client, kind, dynamic, name, value):
    c = parameter_client(kind)
    if dynamic is not None:              # rclpy alone would undeclare it
        result = c.change(dynamic)                          # ros2 param delete
        assert not result.successful, kind
        assert result.reason == f'{dynamic}: a parameter cannot be unset or deleted (set a ' \
            'value instead)'
        assert c.node.has_parameter(dynamic)
    for static in ('use_sim_time', name):
        assert not c.change(static).successful
        assert c.node.has_parameter(static)
    result = c.change(name, value)                          # a later set still works
    assert result.successful, result.reason
    assert c.node.get_parameter(name).value == value


@pytest.mark.parametrize('kind, name', [('controller', 'torque_excitation'),
                                        ('controller K', 'hip.controller')])
def test_after_a_refused_delete_cleanup_and_configure_still_work(parameter_client, kind, name):
    c = parameter_client(kind)
    assert c.node.lifecycle_state == 'active'
    assert not c.change(name).successful
    assert c.change('torque_limit', 0.5).successful
    assert c.node.trigger_deactivate() == SUCCESS
    assert c.node.trigger_cleanup() == SUCCESS
    assert c.node.trigger_configure() == SUCCESS, c.node._transition_error
    assert c.node.trigger_activate() == SUCCESS
    assert c.node.lifecycle_state == 'active'


# -- case 8: contradictory tolerances ---------------------------------------------------------
RULE_TJT = 'must be smaller than time_jump_threshold'
RULE_MT = 'must be smaller than measurement_timeout'


@pytest.mark.parametrize('tolerance, threshold, timeout, rule', [
    (1.0, 0.001, 0.05, 'stamp_tolerance (1 s) must be smaller than time_jump_threshold '
                       '(0.001 s): a sample that pairs within the tolerance would be taken '
                       'for a time reset'),
    (0.1, 0.1, 0.5, RULE_TJT),                       # equal: refused too
    (0.06, 0.1, 0.05, 'stamp_tolerance (0.06 s) must be smaller than measurement_timeout '
                      '(0.05 s): a pair would join samples further apart than a measurement '
                      'may age'),
    (0.0, 0.1, 0.0, 'measurement timeout must be finite and > 0 s'),
    (float('nan'), 0.1, 0.05, RULE_TJT),
])
def test_contradictory_tolerances_are_refused_with_the_rule_they_break(tolerance, threshold,
                                                                       timeout, rule):
    from sea_adrc_ros.core.safety import check_tolerances
    with pytest.raises(ValueError) as error:
        check_tolerances(tolerance, threshold, timeout)
    assert rule in str(error.value)


@pytest.mark.parametrize('tolerance, threshold, timeout', [
    (0.0, 0.1, 0.05), (0.0, 0.001, 0.001), (0.04, 0.05, 0.045)])
def test_consistent_tolerances_pass(tolerance, threshold, timeout):
    from sea_adrc_ros.core.safety import check_tolerances
    assert check_tolerances(tolerance, threshold, timeout) is None


@pytest.mark.parametrize('extra', [(), ('-p', 'actuators:=[hip, knee]')],
                         ids=['single', 'K form'])
def test_the_controller_refuses_to_start_with_contradictory_tolerances(ros_env, extra):
    done = run_console('controller_node', '--ros-args', '-p', 'stamp_tolerance:=1.0',
                       '-p', 'time_jump_threshold:=0.001', *extra, env=ros_env, timeout=60)
    assert done.returncode == 1
    assert_one_line_error(done.returncode, done.stderr, 'controller_node: error:',
                          'stamp_tolerance (1 s)', RULE_TJT)


@pytest.mark.parametrize('kind', ['controller', 'controller K'])
def test_a_parameter_set_that_contradicts_the_tolerances_is_refused(parameter_client, kind):
    c = parameter_client(kind)
    result = c.change('stamp_tolerance', 1.0)                   # against the default 0.1 s jump
    assert not result.successful and RULE_TJT in result.reason, result.reason
    assert c.node.get_parameter('stamp_tolerance').value == 0.0
    assert c.change('time_jump_threshold', 0.01).successful     # consistent with tolerance 0
    result = c.change('stamp_tolerance', 0.02)
    assert not result.successful and RULE_TJT in result.reason, result.reason
    assert c.change('stamp_tolerance', 0.005).successful
    result = c.change('measurement_timeout', 0.004)
    assert not result.successful and RULE_MT in result.reason, result.reason
    assert c.node.actuators[-1].safety.timeout == 30.0
    assert c.node.safety.tolerance_ns == 5_000_000 and c.node.safety.jump_threshold == 0.01


# -- case 16: a params file with no section for the node --------------------------------------
def _stderr_until(args, env, words, timeout=60.0):
    """Start ``args``; return its stderr once a line holds ``words`` (or at exit/timeout)."""
    process = subprocess.Popen(args, env=env, stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE)
    selector = selectors.DefaultSelector()
    selector.register(process.stderr, selectors.EVENT_READ)
    data = b''
    deadline = time.monotonic() + timeout
    try:
        while words.encode() not in data and time.monotonic() < deadline:
            if selector.select(timeout=0.1):
                chunk = os.read(process.stderr.fileno(), 65536)
                if not chunk:
                    break                                    # it exited
                data += chunk
    finally:
        selector.close()
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
        _, rest = process.communicate(timeout=30)
    return (data + rest).decode(errors='replace')


@pytest.mark.parametrize('node, section, value', [
    ('controller_node', 'controler_node', 'controller: model_eso'),
    ('controller_node', '/robot/controller_node', 'torque_limit: 0.2'),
    ('plant_node', 'plantnode', 'lockstep_timeout: 5.0')])
def test_a_params_file_without_a_section_for_the_node_is_warned(tmp_path, ros_env, node,
                                                                section, value):
    params = tmp_path / 'params.yaml'
    params.write_text(f'{section}:\n  ros__parameters:\n    {value}\n'
                      'recorder_node:\n  ros__parameters:\n    flush_period: 0.5\n')
    err = _stderr_until([f'{BIN}/{node}', '--ros-args', '--params-file', str(params)],
                        ros_env, 'has no section for this node')
    lines = [line for line in err.splitlines() if 'has no section for this node' in line]
    assert len(lines) == 1, err
    assert '[WARN]' in lines[0] and f'[{node}]' in lines[0] and str(params) in lines[0]
    assert f'it has {section}, recorder_node' in lines[0]
    assert f'looked for {node}, /{node}, /**' in lines[0]


@pytest.mark.parametrize('key, applies', [
    ('controller_node', True), ('/controller_node', True), ('/**', True), ('**', True),
    ('/**/controller_node', True), ('/*', True), ('controler_node', False),
    ('/robot/controller_node', False), ('/robot/*', False), ('/**/plant_node', False)])
def test_which_params_file_section_applies_to_a_node(key, applies):
    from sea_adrc_ros.nodes.ros_args import section_applies
    assert section_applies(key, 'controller_node', '/controller_node') is applies


def test_a_wildcard_section_applies_in_a_namespace():
    from sea_adrc_ros.nodes.ros_args import section_applies
    full = '/robot/leg/controller_node'
    assert section_applies('/robot/**', 'controller_node', full)
    assert section_applies('/**/leg/controller_node', 'controller_node', full)
    assert section_applies('/robot/*/controller_node', 'controller_node', full)
    assert not section_applies('/robot/*', 'controller_node', full)
    assert not section_applies('/controller_node', 'controller_node', full)
